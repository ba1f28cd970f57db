"""The export (train/export.py): the dense and the packed forms of the attention compute what the
trained edge list computes, policy.onnx takes a batch, and a model folder exported in an older
form is exported again with its own weights (python -m train.export --reexport).

    .venv/bin/python -m unittest train.tests.test_export
"""
import json
import pathlib
import shutil
import tempfile
import unittest

import gridagent_py
import numpy as np
import onnxruntime as ort
import torch
from onnxruntime.capi.onnxruntime_pybind11_state import Fail, InvalidArgument

from train.clone import ConfigEnsemble, ConfigHead, ConfigPolicy
from train.data import ROOT
from train.export import INPUTS, batch_inputs, export_ensemble, export_policy, parity_feeds, policy_from_folder, reexport
from train.model import Actor, Encoder, GoalPolicy, PackedGraph

CASE5 = ROOT / "data" / "rte_case5_example"
CASE5_MODEL = ROOT / "models" / "rte_case5_example"


def random_graphs(b, n, seed=0):
    """Symmetric 0/1 adjacencies with self-loops, and features and topologies to go with them."""
    g = torch.Generator().manual_seed(seed)
    adj = (torch.rand(b, n, n, generator=g) < 0.15).float()
    adj = ((adj + adj.transpose(1, 2) + torch.eye(n)) > 0).float()
    return torch.randn(b, n, 30, generator=g), adj, (torch.rand(b, n, generator=g) < 0.3).float()


def trained_like(module):
    """Every parameter moved off its initial value, as training does: the ONNX export merges
    identical tensors (the fresh layer norms' ones and zeros) into one initializer."""
    with torch.no_grad():
        for p in module.parameters():
            p.add_(0.05 * torch.randn_like(p))
    return module.eval()


def small_goal_policy(n, goal_dim, gate="gru"):
    torch.manual_seed(1)
    return trained_like(GoalPolicy(Encoder(30, 16, 2, 2, gate), Actor(16, 2, 1, n, goal_dim, gate)))


def run_onnx(path, x, a, t):
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return sess.run(None, dict(zip(INPUTS, (x.numpy(), a.numpy(), t.numpy()), strict=False)))[0]


class DenseForm(unittest.TestCase):
    def test_the_dense_attention_equals_the_edge_list_on_a_batch(self):
        x, a, t = random_graphs(3, 21)
        for gate in ("gru", "residual"):
            p = small_goal_policy(21, 16, gate)
            with torch.no_grad():
                edges = p(x, a, t)
                p.form = "dense"
                dense = p(x, a, t)
            np.testing.assert_allclose(dense.numpy(), edges.numpy(), atol=1e-5)
            self.assertGreater(float(edges.std()), 0.01, "the goals are not constant")

    def test_the_configuration_policy_too(self):
        x, a, t = random_graphs(2, 21)
        torch.manual_seed(2)
        table = np.zeros((4, 5), np.float32)
        table[1, :2], table[2, 2:], table[3, 1:4] = 1, -1, 1
        p = trained_like(ConfigPolicy(Encoder(30, 16, 2, 1, "gru"), ConfigHead(16, 2, 1, 21, 4, "gru"), table, [0, 3, 5, 8, 13], 0.0))
        with torch.no_grad():
            edges = p.logits(x, a, t)
            p.form = "dense"
            np.testing.assert_allclose(p.logits(x, a, t).numpy(), edges.numpy(), atol=1e-5)


def layout_of(env):
    return json.loads(gridagent_py.Env(str(ROOT / "data" / env)).layout_json())


def grid_graphs(layout, b, seed=0):
    """Adjacencies as the agent's features build them (agent::features::adjacency): elements of
    one substation on the same bus, the two ends of a connected line, self-loops; random buses
    (some elements off), random line status."""
    rng = np.random.default_rng(seed)
    n, sizes = layout["dim_topo"], layout["sub_info"]
    start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    adj = np.zeros((b, n, n), np.float32)
    for k in range(b):
        bus = rng.choice([-1, 1, 2], size=n, p=[0.1, 0.6, 0.3])
        adj[k][np.arange(n), np.arange(n)] = 1
        for s0, m in zip(start, sizes, strict=False):
            r = np.arange(s0, s0 + m)
            same = (bus[r, None] == bus[None, r]) & (bus[r, None] > 0)
            adj[k][np.ix_(r, r)] = np.maximum(adj[k][np.ix_(r, r)], same)
        for o, e in zip(layout["line_or_pos_topo_vect"], layout["line_ex_pos_topo_vect"], strict=False):
            if rng.random() < 0.9:
                adj[k, o, e] = adj[k, e, o] = 1
    g = torch.Generator().manual_seed(seed)
    return torch.randn(b, n, 30, generator=g), torch.from_numpy(adj), (torch.rand(b, n, generator=g) < 0.3).float()


class PackedForm(unittest.TestCase):
    def test_the_packed_attention_equals_the_edge_list_on_grid_graphs(self):
        for env in ("rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020"):
            layout = layout_of(env)
            packing = PackedGraph.of_layout(layout)
            # every node has a slot, and the slot holds that node
            self.assertEqual(packing.node_of_slot[packing.slot_of_node].tolist(), list(range(layout["dim_topo"])))
            x, a, t = grid_graphs(layout, 4)
            for gate in ("gru", "residual"):
                p = small_goal_policy(layout["dim_topo"], 16, gate)
                with torch.no_grad():
                    edges = p(x, a, t)
                    p.form = packing
                    packed = p(x, a, t)
                np.testing.assert_allclose(packed.numpy(), edges.numpy(), atol=1e-5, err_msg=env)
                self.assertGreater(float(edges.std()), 0.01, "the goals are not constant")

    def test_wcci_packs_into_eleven_blocks(self):
        packing = PackedGraph.of_layout(layout_of("l2rpn_wcci_2020"))
        # 17 nodes and up to 13 far line ends per block: 30 keys, padded to 32
        self.assertEqual((packing.blocks, packing.size, packing.keys, packing.n), (11, 17, 32, 177))
        # every edge the grid can have is read once: same-substation pairs and both line ends
        layout = layout_of("l2rpn_wcci_2020")
        pairs = sum(k * k for k in layout["sub_info"]) + 2 * len(layout["line_or_pos_topo_vect"])
        self.assertEqual(int(packing.valid.sum()), pairs)

    def test_a_line_inside_one_substation_is_counted_once(self):
        # two substations of 3 elements; line 0 joins positions 0 and 1 (both in substation 0),
        # line 1 joins 2 and 3
        packing = PackedGraph([3, 3], [(0, 1), (2, 3)])
        adj = torch.eye(6).unsqueeze(0)
        adj[0, 0, 1] = adj[0, 1, 0] = adj[0, 2, 3] = adj[0, 3, 2] = 1
        adj[0, 4, 5] = adj[0, 5, 4] = 1
        x = torch.randn(1, 6, 30)
        p = small_goal_policy(6, 4)
        with torch.no_grad():
            edges = p(x, adj, torch.zeros(1, 6))
            p.form = packing
            np.testing.assert_allclose(p(x, adj, torch.zeros(1, 6)).numpy(), edges.numpy(), atol=1e-6)


    def test_an_empty_substation_and_a_batch_of_grids(self):
        # substation 1 has no element; lines 0-3 and 1-4 link substations 0 and 2
        layout = {"dim_topo": 5, "sub_info": [3, 0, 2], "line_or_pos_topo_vect": [0, 1], "line_ex_pos_topo_vect": [3, 4]}
        x, a, t = grid_graphs(layout, 3, seed=4)
        p = small_goal_policy(5, 4)
        with torch.no_grad():
            edges = p(x, a, t)
            p.form = PackedGraph.of_layout(layout)
            np.testing.assert_allclose(p(x, a, t).numpy(), edges.numpy(), atol=1e-6)


class BatchAxis(unittest.TestCase):
    def test_an_exported_policy_takes_a_batch_and_reads_back_its_own_weights(self):
        meta = json.loads((CASE5_MODEL / "model.json").read_text())
        n, g = meta["onnx"]["inputs"][0]["shape"][1], meta["goal"]["dim"]
        p = small_goal_policy(n, g)
        meta["provenance"]["notes"] = json.dumps({"cfg": {"width": 16, "heads": 2, "enc_blocks": 2, "actor_blocks": 1, "gate": "gru"}})
        with tempfile.TemporaryDirectory() as d:
            out = export_policy(p, meta, str(CASE5), d, {"trainer": "test", "notes": meta["provenance"]["notes"]})
            # graphs the grid can have: the packed form reads the adjacency only there
            x, a, t = grid_graphs(layout_of("rte_case5_example"), 5)
            with torch.no_grad():
                want = p(x, a, t).numpy()
            np.testing.assert_allclose(run_onnx(out / "policy.onnx", x, a, t), want, atol=1e-5)
            self.assertIsNone(p.form, "the export leaves the module in its trained form")
            back, _ = policy_from_folder(out)
            with torch.no_grad():
                np.testing.assert_allclose(back(x, a, t).numpy(), want, atol=1e-6)

    def test_a_folder_exported_without_the_batch_axis_gets_one_with_the_same_goals(self):
        with tempfile.TemporaryDirectory() as d:
            folder = pathlib.Path(shutil.copytree(CASE5_MODEL, f"{d}/model"))
            parity = json.loads((folder / "parity.json").read_text())
            n = len(parity["cases"][0]["topology"])
            # the file as the export wrote it before: the edge list, one observation per call
            old, _ = policy_from_folder(folder)
            feeds = parity_feeds(parity["cases"][:1], n)
            torch.onnx.export(old, tuple(torch.from_numpy(v) for v in feeds.values()), str(folder / "policy.onnx"), input_names=INPUTS,
                              output_names=["goal"], opset_version=17, dynamo=False)
            batch = tuple(torch.from_numpy(v) for v in batch_inputs(parity).values())
            self.assertGreater(len(batch[0]), 4)
            with self.assertRaises((InvalidArgument, Fail), msg="the old file takes one observation"):
                run_onnx(folder / "policy.onnx", *batch)
            worst = reexport(folder)
            self.assertLessEqual(worst, parity["tolerance"])
            with torch.no_grad():
                want = old(*batch).numpy()
            np.testing.assert_allclose(run_onnx(folder / "policy.onnx", *batch), want, atol=parity["tolerance"])
            self.assertFalse((folder / "policy.onnx.tmp").exists())


def small_config_policy(n, f, table, seed, margin=0.0):
    torch.manual_seed(seed)
    nodes = list(range(table.shape[1]))
    return trained_like(ConfigPolicy(Encoder(f, 16, 2, 1, "residual"), ConfigHead(16, 2, 1, n, len(table), "residual"), table, nodes, margin))


def case5_table(rows):
    """A configuration table over case5's goal entries (row 0 keeps the topology)."""
    meta = json.loads((CASE5_MODEL / "model.json").read_text())
    table = np.zeros((rows, meta["goal"]["dim"]), np.float32)
    for r in range(1, rows):
        table[r, (r - 1) % table.shape[1]] = 1 if r % 2 else -1
    return meta, table


class Ensemble(unittest.TestCase):
    CFG = {"width": 16, "heads": 2, "enc_blocks": 1, "actor_blocks": 1, "gate": "residual"}

    def test_one_member_votes_as_it_alone(self):
        x, a, t = random_graphs(6, 21)
        table = np.zeros((5, 4), np.float32)
        table[1:, :] = np.eye(4)
        for margin in (0.0, 0.5, 2.0):
            p = small_config_policy(21, 30, table, 3, margin)
            with torch.no_grad():
                want, got = p(x, a, t), ConfigEnsemble([p, p], margin)(x, a, t)
            np.testing.assert_array_equal(got.numpy(), want.numpy())

    def test_members_vote_on_the_configurations_they_all_know(self):
        x, a, t = random_graphs(8, 21)
        table = np.zeros((6, 4), np.float32)
        table[1:5, :] = np.eye(4)
        table[5, :2] = -1
        p, q = small_config_policy(21, 30, table[:5], 4), small_config_policy(21, 30, table, 5)
        e = ConfigEnsemble([p, q])
        self.assertEqual(len(e.table), 5, "the later member's extra row is left out")
        with torch.no_grad():
            want = (torch.log_softmax(p.logits(x, a, t), -1) + torch.log_softmax(q.logits(x, a, t)[:, :5], -1)) / 2
            np.testing.assert_allclose(e.logits(x, a, t).numpy(), want.numpy(), atol=1e-6)
        other = table.copy()
        other[2] = -other[2]
        with self.assertRaisesRegex(ValueError, "member 1: its configuration table"):
            ConfigEnsemble([p, small_config_policy(21, 30, other, 6)])

    def test_export_reads_back_and_keeps_the_folder_rules(self):
        meta, table = case5_table(6)
        _, n, f = meta["onnx"]["inputs"][0]["shape"]
        with tempfile.TemporaryDirectory() as d:
            d = pathlib.Path(d)
            sources = []
            for i, rows in enumerate((5, 6, 6)):
                p = small_config_policy(n, f, table[:rows], 10 + i)
                torch.save({"encoder": p.encoder.state_dict(), "head": p.head.state_dict(), "table": table[:rows], "nodes": p.nodes.tolist(),
                            "meta": meta, "cfg": self.CFG, "round": i, "margin": 0.0, "env_steps": 100 * (i + 1), "valid_score": 1.0}, d / f"r{i}.pt")
                sources.append(d / f"r{i}.pt")
            out = d / "model"
            out.mkdir()
            rules = dict(meta["thresholds"], recovery_rho=0.7, recovery_check="observed")
            (out / "model.json").write_text(json.dumps(meta | {"thresholds": rules}))
            export_ensemble(sources[:2], 0.5, str(CASE5), out)
            written = json.loads((out / "model.json").read_text())
            self.assertEqual(written["thresholds"], rules, "a re-export keeps the folder's rule settings")
            self.assertEqual(written["provenance"]["env_steps"], 200)
            self.assertEqual(len(json.loads(written["provenance"]["notes"])["members"]), 2)
            back, _ = policy_from_folder(out)
            self.assertIsInstance(back, ConfigEnsemble)
            self.assertEqual(float(back.margin), 0.5)
            x, a, t = grid_graphs(layout_of("rte_case5_example"), 5)
            x = x[..., :f]
            with torch.no_grad():
                want = back(x, a, t).numpy()
            np.testing.assert_allclose(run_onnx(out / "policy.onnx", x, a, t), want, atol=1e-6)
            # the folder as a member of its own ensemble: read before it is written again, its
            # networks one vote each
            export_ensemble([out, sources[2]], 0.5, str(CASE5), out)
            again, _ = policy_from_folder(out)
            self.assertEqual(len(again.encoders), 3)
            # members must read the same features
            bad = torch.load(sources[1], weights_only=False)
            bad["meta"] = json.loads(json.dumps(meta))
            bad["meta"]["features"]["p_mean"][0] += 1.0
            torch.save(bad, d / "bad.pt")
            with self.assertRaisesRegex(SystemExit, "features"):
                export_ensemble([sources[0], d / "bad.pt"], 0.0, str(CASE5), d / "other")
            with self.assertRaisesRegex(SystemExit, "given twice"):
                export_ensemble([sources[0], sources[0]], 0.0, str(CASE5), d / "other")
            # a folder of another run keeps its files: nothing is written
            other = d / "other"
            other.mkdir()
            (other / "model.json").write_text(json.dumps(bad["meta"]))
            with self.assertRaisesRegex(SystemExit, "features"):
                export_ensemble(sources[:2], 0.0, str(CASE5), other)
            self.assertEqual(sorted(p.name for p in other.iterdir()), ["model.json"])
            self.assertEqual([p.name for p in d.iterdir() if p.name.startswith(".")], [], "no temporary folder left")


if __name__ == "__main__":
    unittest.main()
