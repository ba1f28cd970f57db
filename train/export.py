"""Export a checkpoint to a model folder: policy.onnx (opset 17, dynamo=False, one file, a
batch axis on every input and the output), model.json, parity.json (recorded inputs with the
PyTorch outputs).

`python -m train.export --reexport models/<env> ...` exports a model folder's policy again, with
the same weights (read back from its ONNX file), in the current form: a batch axis (the server's
batching queue runs concurrent requests in one ONNX Runtime call) and the attention packed by
substation (`PackedGraph`: on WCCI a third less time per call). `--batch-axis` is its older name.

`python -m train.export --ensemble SOURCE... --margin M --env ENV --out models/<env>` exports
the rounds of one imitation run (checkpoints or model folders) as one policy that votes."""
import argparse
import json
import os
import pathlib
import shutil
import tempfile

import gridagent_py
import numpy as np
import torch

from .data import ROOT, split_of, to_state
from .loop import git_commit
from .model import Actor, Encoder, GoalPolicy, PackedGraph
from .sac import SMAAC

INPUTS = ["features", "adjacency", "topology"]
# axis 0 of every tensor is the batch: one ONNX Runtime call for many observations
BATCH_AXES = {name: {0: "batch"} for name in INPUTS + ["goal"]}


def parity_inputs(env_dir, meta, split, count=4):
    """States met on the validation episodes (do-nothing goals), for the parity check."""
    sim = gridagent_py.SmaacSim(env_dir, json.dumps(meta))
    n, f, g = sim.shapes
    out = []
    ep = {"seed": 0, "stress": 1.0} | split["valid"][0]
    s = to_state(sim.reset(ep["scenario"], seed=ep["seed"], start=ep["start"], max_steps=ep["max_steps"], stress=ep["stress"]), n, f)
    rng = np.random.default_rng(0)
    while len(out) < count:
        out.append(s)
        raw, *_rest = sim.advance(rng.uniform(-1, 1, g).astype(np.float32).tolist())
        done = _rest[1]
        if done or raw is None:
            break
        s = to_state(raw, n, f)
    return out


def export(checkpoint, env_dir, out_dir, extra_provenance=None):
    """A SAC checkpoint (python -m train) to a model folder."""
    ck = torch.load(checkpoint, map_location="cpu", weights_only=False)
    meta = ck["meta"]
    n, f, g = gridagent_py.SmaacSim(env_dir, json.dumps(meta)).shapes
    agent = SMAAC(n, f, g, ck["cfg"], torch.device("cpu"))
    agent.load_state_dict(ck["agent"])
    counters = ck.get("counters", {})
    provenance = {"trainer": "train/ (PyTorch SMAAC, python -m train)", "updates": int(ck.get("updates", agent.updates)),
                  "env_steps": int(ck.get("env_steps", counters.get("env_steps", 0))), "seed": int(ck.get("seed", 0)),
                  "notes": json.dumps({"cfg": ck["cfg"], "valid_score": ck.get("valid_score"), "valid_survival": ck.get("valid_survival")})}
    # best.pt carries its counts; a resumable checkpoint.pt keeps them in the agent and counters
    return export_policy(agent.policy(), meta, env_dir, out_dir, provenance | (extra_provenance or {}))


def export_policy(policy, meta, env_dir, out_dir, provenance):
    """Any module (features, adjacency, topology) -> goal to policy.onnx, with parity.json and
    model.json (`meta` with `provenance`, the commit added)."""
    policy = policy.eval()
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    states = parity_inputs(env_dir, meta, split_of(env_dir))
    x, a, t = (torch.from_numpy(v).unsqueeze(0) for v in states[0])
    write_onnx(policy, (x, a, t), out / "policy.onnx", packing_of(env_dir, meta))
    cases = []
    with torch.no_grad():
        for s in states:
            xi, ai, ti = (torch.from_numpy(v).unsqueeze(0) for v in s)
            goal = policy(xi, ai, ti).squeeze(0).numpy()
            cases.append({"features": s[0].ravel().tolist(), "adjacency": s[1].ravel().tolist(), "topology": s[2].ravel().tolist(),
                          "goal": goal.tolist()})
    (out / "parity.json").write_text(json.dumps({"tolerance": 1e-4, "cases": cases}))
    meta = dict(meta)
    meta["provenance"] = {"trainer": provenance.get("trainer"), "commit": git_commit()} | provenance
    (out / "model.json").write_text(json.dumps(meta, indent=2))
    return out


def packing_of(env_dir, meta):
    """The packed attention's structure for the grid of `env_dir`, which must be the grid of
    model.json's `meta`."""
    layout = json.loads(gridagent_py.Env(str(env_dir)).layout_json())
    grid = meta["grid"]
    seen = {"dim_topo": layout["dim_topo"], "n_sub": len(layout["sub_info"]), "n_line": len(layout["line_or_pos_topo_vect"])}
    for key, value in seen.items():
        if key in grid and grid[key] != value:
            raise SystemExit(f"{env_dir}: {key} {value}, where the model's grid ({grid.get('env_name')}) has {grid[key]}")
    return PackedGraph.of_layout(layout)


def write_onnx(policy, example, path, packing):
    """policy.onnx with the batch axis and the attention packed by substation (same weights,
    same function: see MaskedAttention.packed)."""
    trained_form, policy.form = policy.form, packing
    try:
        torch.onnx.export(policy, example, str(path), input_names=INPUTS, output_names=["goal"], opset_version=17,
                          dynamo=False, dynamic_axes=BATCH_AXES, do_constant_folding=False)
    finally:
        policy.form = trained_form


def parity_feeds(cases, n):
    """The recorded parity inputs as one batch of ONNX feeds (axis 0: the case)."""
    return {"features": np.stack([np.asarray(c["features"], np.float32).reshape(n, -1) for c in cases]),
            "adjacency": np.stack([np.asarray(c["adjacency"], np.float32).reshape(n, n) for c in cases]),
            "topology": np.stack([np.asarray(c["topology"], np.float32).reshape(n) for c in cases])}


def batch_inputs(parity, count=7, seed=0):
    """A batch that mixes different graphs: the recorded parity inputs and noisy copies of them
    (features moved, a fifth of the edges dropped symmetrically, self-loops kept)."""
    n = len(parity["cases"][0]["topology"])
    feeds = parity_feeds(parity["cases"], n)
    rng = np.random.default_rng(seed)
    out = {k: list(v) for k, v in feeds.items()}
    for j in range(count):
        c = j % len(parity["cases"])
        a = feeds["adjacency"][c].copy()
        rows, cols = np.nonzero(np.triu(a, 1))
        drop = rng.choice(len(rows), size=len(rows) // 5, replace=False)
        a[rows[drop], cols[drop]] = a[cols[drop], rows[drop]] = 0
        out["adjacency"].append(a)
        out["features"].append(feeds["features"][c] + rng.normal(0, 0.3, feeds["features"][c].shape).astype(np.float32))
        out["topology"].append(feeds["topology"][c])
    return {k: np.stack(v) for k, v in out.items()}


def check_batched(onnx_path, parity, policy=None):
    """ONNX Runtime against parity.json (each recorded input alone, within its tolerance), and one
    batched call against one call per input on a batch that mixes graphs (and against `policy`,
    the module in its trained form, when given). Returns the worst difference."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    cases = parity["cases"]
    n = len(cases[0]["topology"])
    want = np.asarray([c["goal"] for c in cases], np.float32)
    recorded = np.concatenate([sess.run(None, parity_feeds([c], n))[0] for c in cases])
    feeds = batch_inputs(parity)
    batch = sess.run(None, feeds)[0]
    single = np.concatenate([sess.run(None, {k: v[i:i + 1] for k, v in feeds.items()})[0] for i in range(len(batch))])
    worst = float(max(np.abs(recorded - want).max(), np.abs(batch - single).max()))
    if policy is not None:
        with torch.no_grad():
            torch_goals = policy(*(torch.from_numpy(feeds[k]) for k in INPUTS)).numpy()
        worst = max(worst, float(np.abs(batch - torch_goals).max()))
    if batch.shape != (len(feeds["topology"]), want.shape[1]) or worst > parity["tolerance"]:
        raise SystemExit(f"{onnx_path}: batched goals differ by {worst:.2e} (tolerance {parity['tolerance']})")
    return worst


def weights_from_onnx(onnx_path):
    """The module's state dict read back from an exported ONNX file: most initializers keep their
    parameter's name; a Linear applied to a 3-D input is exported as MatMul with its weight
    transposed and renamed (`onnx::MatMul_N`), and the node's name gives the module."""
    import onnx
    from onnx import numpy_helper

    m = onnx.load(str(onnx_path))
    inits = {i.name: numpy_helper.to_array(i) for i in m.graph.initializer}
    state = {k: v for k, v in inits.items() if not k.startswith("onnx::")}
    for node in m.graph.node:
        for name in node.input:
            if name.startswith("onnx::") and name in inits:
                if node.op_type != "MatMul" or list(node.input).index(name) != 1:
                    raise SystemExit(f"{onnx_path}: initializer {name} feeds {node.op_type} {node.name} other than as a MatMul weight; only those are renamed")
                module = node.name.strip("/").rsplit("/", 1)[0].replace("/", ".")
                state[f"{module}.weight"] = inits[name].T
    return {k: torch.from_numpy(np.array(v)) for k, v in state.items()}


def policy_from_folder(model_dir):
    """The exported module of a model folder, rebuilt from model.json's configuration and the
    ONNX file's weights: SMAAC's goal policy, or the imitation learner's configuration policy
    (its table, nodes and margin are buffers in the file), or an ensemble of those."""
    from .config_policy import ConfigEnsemble, ConfigHead, ConfigPolicy

    model_dir = pathlib.Path(model_dir)
    meta = json.loads((model_dir / "model.json").read_text())
    cfg = json.loads(meta["provenance"]["notes"])["cfg"]
    state = weights_from_onnx(model_dir / "policy.onnx")
    _, n, f = meta["onnx"]["inputs"][0]["shape"]
    d, heads, gate = cfg["width"], cfg["heads"], cfg.get("gate", "gru")
    if "encoders.0.inp.weight" in state:
        members = []
        while f"heads.{len(members)}.out.weight" in state:
            i = len(members)
            head = ConfigHead(d, heads, cfg["actor_blocks"], n, state[f"heads.{i}.out.weight"].shape[0], gate)
            members.append(ConfigPolicy(Encoder(f, d, heads, cfg["enc_blocks"], gate), head, state["table"], state["nodes"]))
        policy = ConfigEnsemble(members, float(state["margin"]))
    elif "table" in state:
        head = ConfigHead(d, heads, cfg["actor_blocks"], n, state["table"].shape[0], gate)
        policy = ConfigPolicy(Encoder(f, d, heads, cfg["enc_blocks"], gate), head, state["table"], state["nodes"], float(state["margin"]))
    else:
        policy = GoalPolicy(Encoder(f, d, heads, cfg["enc_blocks"], gate), Actor(d, heads, cfg["actor_blocks"], n, meta["goal"]["dim"], gate))
    # a submodule called through a method (the actor's `mean`) names its nodes without its prefix
    expected = policy.state_dict().keys()
    for key in [k for k in state if k not in expected]:
        owner = [e for e in expected if e.endswith("." + key) and e not in state]
        if len(owner) == 1:
            state[owner[0]] = state.pop(key)
    missing, unexpected = policy.load_state_dict(state, strict=False)
    # the log-std head is not part of the deterministic policy, so it is not in the file
    missing = [k for k in missing if not k.startswith("actor.log_std.")]
    if missing or unexpected:
        # (missing ones can also be parameters the export merged with an identical one: an untrained layer)
        raise SystemExit(f"{model_dir}: the ONNX weights do not fit model.json's configuration (missing {missing}, unexpected {unexpected})")
    return policy.eval(), meta


def config_policy_of(source):
    """A configuration policy and its (meta, cfg, provenance notes) from a `python -m
    train.clone` checkpoint (.pt) or a model folder it was exported to."""
    from .config_policy import ConfigPolicy, load_policy

    source = pathlib.Path(source)
    if source.is_dir():
        policy, meta = policy_from_folder(source)
        notes = json.loads(meta["provenance"]["notes"])
        origin = {"model": str(source), "commit": meta["provenance"].get("commit"), "env_steps": int(meta["provenance"].get("env_steps", 0))} | {
            k: notes[k] for k in ("round", "margin", "valid_score") if k in notes}
        cfg = notes["cfg"]
    else:
        policy, ck = load_policy(source)
        meta, cfg = ck["meta"], ck["cfg"]
        origin = {"checkpoint": str(source), "env_steps": int(ck.get("env_steps", 0)), "round": ck.get("round"), "margin": ck.get("margin"), "valid_score": ck.get("valid_score")}
        if "sac_updates" in ck:  # python -m train.finetune's best.pt: SAC on top of the imitation
            origin |= {"sac_updates": ck["sac_updates"], "finetuned_from": ck["finetune"]["init"]}
    if not isinstance(policy, ConfigPolicy):
        raise SystemExit(f"{source}: not a configuration policy (python -m train.clone); only those can vote")
    return policy, meta, cfg, origin


def export_ensemble(sources, margin, env_dir, out_dir):
    """The configuration policies of `sources` (checkpoints or model folders of one imitation
    run) as one ConfigEnsemble in `out_dir`. They must read the same features and drive the same
    goal space. The rule settings (`thresholds`) are those of `out_dir`'s model.json when it
    has one (a re-export keeps the folder's chosen rules), else the first member's. Every source
    is read before anything is written, so a folder can be a member of its own ensemble."""
    from .config_policy import ConfigEnsemble

    if len({pathlib.Path(s).resolve() for s in sources}) < len(sources):
        raise SystemExit(f"--ensemble: a source given twice ({', '.join(map(str, sources))}); each network votes once")
    loaded = [config_policy_of(s) for s in sources]
    meta, cfg = dict(loaded[0][1]), loaded[0][2]
    for src, (_p, m, c, _o) in zip(sources[1:], loaded[1:], strict=False):
        for key in ("grid", "features", "goal"):
            if m[key] != meta[key]:
                raise SystemExit(f"{src}: model.json `{key}` differs from {sources[0]}'s; members must come from one run")
        if c != cfg:
            raise SystemExit(f"{src}: network settings {c} differ from {sources[0]}'s {cfg}")
    out = pathlib.Path(out_dir)
    current = out / "model.json"
    if current.exists():
        folder = json.loads(current.read_text())
        for key in ("grid", "features", "goal"):
            if folder.get(key) != meta[key]:
                raise SystemExit(f"{current}: `{key}` differs from the members'; this folder's rules are not theirs (export elsewhere)")
        meta["thresholds"] = folder["thresholds"]
    policy = ConfigEnsemble([p for p, *_ in loaded], margin)
    finetuned = any("sac_updates" in o for *_, o in loaded)
    trainer = ("train/finetune.py (SAC with the afterstate critic, fine-tuning train/clone.py's DAgger policy)" if finetuned
               else "train/clone.py (DAgger of the search expert), an ensemble of its rounds")
    provenance = {"trainer": trainer + " (python -m train.export --ensemble)",
                  # the run's env steps up to its latest member
                  "updates": 0, "env_steps": max(o["env_steps"] for *_, o in loaded), "seed": 0,
                  "notes": json.dumps({"cfg": cfg, "margin": margin, "configs": len(policy.table), "members": [o for *_, o in loaded]})}
    # written beside the folder and checked (ONNX Runtime against PyTorch, read back from the
    # file) before its three files replace the folder's: a served folder is never half-written
    out.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        export_policy(policy, meta, env_dir, tmp, provenance)
        parity = json.loads((tmp / "parity.json").read_text())
        check_batched(tmp / "policy.onnx", parity, policy)
        back, _ = policy_from_folder(tmp)
        feeds = batch_inputs(parity)
        with torch.no_grad():
            x = tuple(torch.from_numpy(feeds[k]) for k in INPUTS)
            if not torch.allclose(back.logits(*x), policy.logits(*x), atol=1e-5):
                raise SystemExit(f"{out}: the exported ensemble does not read back as the one written")
        for name in ("policy.onnx", "parity.json", "model.json"):
            os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def default_env(model_dir):
    """The bundled environment folder of a model folder's grid (data/<env_name>)."""
    meta = json.loads((pathlib.Path(model_dir) / "model.json").read_text())
    return ROOT / "data" / meta["grid"]["env_name"]


def reexport(model_dir, env_dir=None):
    """Export a model folder's policy again in the current form (batch axis, packed attention),
    same weights; checked against its parity.json (batched and one by one) and the module
    before policy.onnx is replaced. `env_dir`: the grid's environment folder (default: the
    bundled one of model.json's grid)."""
    model_dir = pathlib.Path(model_dir)
    parity = json.loads((model_dir / "parity.json").read_text())
    policy, meta = policy_from_folder(model_dir)
    packing = packing_of(env_dir or default_env(model_dir), meta)
    n = len(parity["cases"][0]["topology"])
    example = tuple(torch.from_numpy(v[:1]) for v in parity_feeds(parity["cases"], n).values())
    tmp = model_dir / "policy.onnx.tmp"
    try:
        write_onnx(policy, example, tmp, packing)
        worst = check_batched(tmp, parity, policy)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(model_dir / "policy.onnx")
    return worst


def apply_settings(model_json, settings):
    """`KEY=VALUE` settings written into a model.json file (`with_settings`)."""
    meta = with_settings(json.loads(model_json.read_text()), settings, model_json)
    model_json.write_text(json.dumps(meta, indent=2))


def with_settings(meta, settings, where="model.json"):
    """`KEY=VALUE` settings (dotted paths into model.json, values read as JSON) applied to a copy
    of `meta`; a path that names no existing section is refused, so a typo does not pass silently."""
    meta = json.loads(json.dumps(meta))
    for item in settings:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"--set {item!r}: expected KEY=VALUE")
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        *path, last = key.split(".")
        node = meta
        for part in path:
            if not isinstance(node.get(part), dict):
                raise SystemExit(f"--set {item!r}: {where} has no section `{part}`")
            node = node[part]
        node[last] = value
    return meta


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m train.export", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reexport", "--batch-axis", dest="reexport", nargs="+", metavar="MODEL_DIR",
                    help="model folders whose policy.onnx is exported again in the current form (batch axis, packed attention), same weights")
    ap.add_argument("--ensemble", nargs="+", metavar="SOURCE", help="checkpoints (.pt) or model folders of one python -m train.clone run, exported as one voting policy to --out")
    ap.add_argument("--margin", type=float, default=0.0, help="with --ensemble: the logit margin a change must win by (chosen on validation)")
    ap.add_argument("--env", help="with --ensemble: the Grid2Op environment folder (parity inputs); with --reexport: the grid's folder (default data/<env_name>)")
    ap.add_argument("--out", help="with --ensemble: the model folder written")
    ap.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE",
                    help="with --ensemble: a serving setting written into the model.json after the export, e.g. thresholds.undo_rho=1.0 "
                         "(a dotted path; the value is read as JSON, else kept as a string); repeatable")
    args = ap.parse_args(argv)
    if bool(args.reexport) == bool(args.ensemble):
        ap.error("give one of --reexport or --ensemble")
    if args.ensemble:
        if not (args.env and args.out):
            ap.error("--ensemble needs --env and --out")
        out = export_ensemble(args.ensemble, args.margin, str(pathlib.Path(args.env).resolve()), args.out)
        print(f"{out}: ensemble of {len(args.ensemble)} policies, margin {args.margin} (checked: ONNX Runtime against PyTorch, read back from the file)")
        if args.settings:
            apply_settings(pathlib.Path(args.out) / "model.json", args.settings)
            print(f"{args.out}/model.json: {', '.join(args.settings)}")
    for d in args.reexport or []:
        worst = reexport(d, args.env)
        print(f"{d}: policy.onnx exported again (batch axis, packed attention); parity.json, one call per input and the PyTorch module agree within {worst:.1e}")


if __name__ == "__main__":
    main()
