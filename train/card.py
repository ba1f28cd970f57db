"""python -m train.card --run runs/<env> --model models/<env> --report <grid-eval compare report>

Writes the model card (README.md) and the training curve (training_curve.png) of a trained
model folder from its run folder (config.json, train_log.csv, valid_log.csv) and from the
held-out evaluation that `grid-eval compare --split test --report ...` wrote.
"""
import argparse
import csv
import json
import os
import pathlib
import platform

from .data import ROOT, split_of


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def plot(train_rows, valid_rows, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    u = [int(r["update"]) for r in valid_rows]
    a.plot(u, [float(r["score"]) for r in valid_rows], marker="o")
    a.set_xlabel("SAC updates")
    a.set_ylabel("validation L2RPN 2020 score")
    a.set_title("validation (deterministic goals)")
    a.grid(alpha=0.3)
    # survival of the training episodes, as a running mean over 50 episodes
    surv = [int(r["steps"]) / int(r["max_steps"]) for r in train_rows]
    upd = [int(r["update"]) for r in train_rows]
    k = 50
    run = [sum(surv[max(0, i - k + 1):i + 1]) / (i - max(0, i - k + 1) + 1) for i in range(len(surv))]
    b.plot(upd, run)
    b.set_xlabel("SAC updates")
    b.set_ylabel("fraction of the episode survived")
    b.set_title(f"training episodes (running mean of {k})")
    b.set_ylim(0, 1.05)
    b.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=90)


def extra_flags(a):
    """The run's options beyond the defaults, as they were given."""
    out = ""
    if a.get("recovery_rho") is not None:
        out += f" --recovery-rho {a['recovery_rho']}"
    if a.get("demo_prob"):
        out += f" --demo-prob {a['demo_prob']}"
    if a.get("reconnection", "any") != "any":
        out += f" --reconnection {a['reconnection']}"
    if a.get("save_replay"):
        out += " --save-replay"
    if a.get("config"):
        out += f" --config '{a['config']}'"
    return out


def episode_table(report):
    agents = report["agents"]
    names = [a["agent"] for a in agents]
    head = "| episode | " + " | ".join(f"{n} steps | {n} score" for n in names) + " |"
    sep = "|---|" + "---:|---:|" * len(names)
    rows = [head, sep]
    for i, ep in enumerate(agents[0]["episodes"]):
        label = f"{ep['scenario']} (start {ep['start']}, seed {ep['seed']}, stress {ep['stress']:g})"
        cells = []
        for a in agents:
            e = a["episodes"][i]
            cells.append(f"{e['steps_played']} / {e['max_steps']}")
            cells.append(f"{e['score']:.2f}")
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    rows.append("| **mean** | " + " | ".join(f"{100 * a['mean_survival']:.1f} % | **{a['mean_score']:.2f}**" for a in agents) + " |")
    return "\n".join(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m train.card", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", required=True)
    ap.add_argument("--model", required=True)
    ap.add_argument("--report", required=True, help="grid-eval compare --split test --report <this>")
    ap.add_argument("--eval-command", default="", help="the grid-eval command that wrote the report")
    ap.add_argument("--notes", default="", help="extra markdown paragraph (what limited the result)")
    args = ap.parse_args(argv)
    run, model = pathlib.Path(args.run), pathlib.Path(args.model)
    config = json.loads((run / "config.json").read_text())
    meta = json.loads((model / "model.json").read_text())
    report = json.loads(pathlib.Path(args.report).read_text())
    train_rows, valid_rows = read_csv(run / "train_log.csv"), read_csv(run / "valid_log.csv")
    plot(train_rows, valid_rows, model / "training_curve.png")
    env = config["env"]
    split = split_of(str(ROOT / "data" / env))
    last = train_rows[-1]
    best = max(valid_rows, key=lambda r: float(r["score"]))
    cfg = config["cfg"]
    a = config["args"]
    prov = meta.get("provenance", {})
    by_agent = {x["agent"]: x for x in report["agents"]}
    smaac = by_agent.get("smaac")
    lines = [
        f"# SMAAC policy for `{env}`",
        "",
        f"Goal-topology policy (SMAAC: Semi-Markov Afterstate Actor-Critic) for the Grid2Op environment `{env}`, trained",
        "from scratch on the bundled simulator (`grid` crate) and exported to ONNX for the `agent` crate.",
        "`policy.onnx` is the deterministic goal head over the graph-attention encoder; `model.json` holds the",
        "feature normalisation, goal space, thresholds and grid fingerprint; `parity.json` the PyTorch outputs",
        "that `cargo test -p agent --test models` checks ONNX Runtime against (≤ 1e-4).",
        "",
        "## Held-out evaluation",
        "",
        "Test split of `train/splits.json` (never trained on). Steps survived and L2RPN 2020 score per episode.",
        "",
        episode_table(report),
        "",
    ]
    if args.eval_command:
        lines += ["Produced by:", "", "```bash", args.eval_command, "```", ""]
    if smaac:
        others = {k: v["mean_score"] for k, v in by_agent.items() if k in ("do-nothing", "reconnect")}
        beats = all(smaac["mean_score"] > v for v in others.values())
        lines += [f"SMAAC mean score **{smaac['mean_score']:.2f}** ({100 * smaac['mean_survival']:.1f} % of the steps survived); "
                  + ", ".join(f"{k} {v:.2f}" for k, v in others.items())
                  + (" — beats both." if beats else " — does NOT beat both."), ""]
    if args.notes:
        lines += [args.notes, ""]
    lines += [
        "## Training",
        "",
        "![training curve](training_curve.png)",
        "",
        "```bash",
        f"python -m train --env data/{env} --updates {a['updates']} --threads {a['threads']} --seed {a['seed']} "
        f"--valid-every {a['valid_every']} --checkpoint-every {a['checkpoint_every']}" + extra_flags(a),
        "```",
        "",
        f"- {int(last['update'])} SAC updates (one per goal transition), {int(last['env_steps']):,} environment steps, "
        f"{int(last['episode']):,} training episodes.",
        f"- Wall time {float(last['wall_s']) / 60:.0f} min on {os.cpu_count()} CPU cores ({cpu_model()}), "
        f"torch {a['threads']} thread(s), no GPU.",
        f"- Best validation score {float(best['score']):.2f} at update {best['update']} (survival {float(best['survival']):.3f}); "
        "that checkpoint is the exported one.",
        f"- Code: commit `{prov.get('commit', 'unknown')}`.",
    ]
    demo = run / "demo.json"
    if demo.exists():
        d = json.loads(demo.read_text())
        lines.append(f"- Consistent demonstrator (`demo_fixed`, train/demo.py): {d['candidates']} candidate goals played on the "
                     f"{d['windows']} training windows (maintenance seed 0); mean training score rule alone {d['rule_alone']}, "
                     f"best {d['best']}" + (f", chosen: goal entries {d['bus2']} on bus 2." if d.get("goal") else ", none chosen."))
    lines += [
        "",
        "### Hyperparameters",
        "",
        "| setting | value | official SMAAC |",
        "|---|---|---|",
        f"| encoder / actor / critic graph-attention blocks | {cfg['enc_blocks']} / {cfg['actor_blocks']} / {cfg['critic_blocks']} | 6 / 3 / 1 |",
        f"| width, heads | {cfg['width']}, {cfg['heads']} | 128, 8 |",
        f"| gates | {cfg['gate']} | GRU |",
        f"| batch, replay | {cfg['batch']}, {cfg['replay']} | 128, 50 000 |",
        f"| Adam lr | {cfg['lr']} | 5e-5 |",
        f"| γ, τ | {cfg['gamma']}, {cfg['tau']} | 0.995, 1e-3 |",
        f"| target entropy | {cfg['target_entropy_scale']} × goal dim ({meta['goal']['dim']}) | −3 × goal dim |",
        f"| actor update every | {cfg['actor_delay']} critic updates | 2 |",
        f"| reward clip (summed per goal) | {cfg['reward_clip']} | — |",
        f"| history frames | {meta['features']['history']} | 6 |",
        f"| hazard threshold | {meta['thresholds']['hazard_rho']} | 0.9 |",
        f"| recovery rule (`recovery_rho`, `recovery_check`) | {meta['thresholds'].get('recovery_rho', 'off')}"
        f"{', ' + meta['thresholds'].get('recovery_check', 'simulate') if 'recovery_rho' in meta['thresholds'] else ''} | — (not in the paper) |",
        f"| controllable substations (more than `mask` elements) | mask {meta['goal']['mask']}: {len(meta['goal']['subs'])} substations | per grid |",
        "",
        "### Data split",
        "",
        f"- train: `{json.dumps(split['train'])}` (episodes drawn at random from these)",
        "- validation (best checkpoint): " + ", ".join(f"`{json.dumps(e)}`" for e in split["valid"]),
        "- test (the table above): " + ", ".join(f"`{json.dumps(e)}`" for e in split["test"]),
        "",
    ]
    (model / "README.md").write_text("\n".join(lines))
    print(f"wrote {model / 'README.md'} and {model / 'training_curve.png'}")


if __name__ == "__main__":
    main()
