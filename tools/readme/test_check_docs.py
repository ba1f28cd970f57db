"""The docs checker catches what it is for: a flag a program does not take, a link to nothing, a
first table that is not what eval.sh printed.

    .venv/bin/python -m unittest tools/readme/test_check_docs.py    (needs target/debug/grid-eval)
"""

import sys
import tempfile
import unittest
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import check_docs  # noqa: E402


class Commands(unittest.TestCase):
    def test_blocks_split_into_simple_commands(self):
        block = "grid-agent serve --model m \\\n    --http 0:1 &   # background\nGRIDAGENT_API_KEY=$(cat k) python x.py --a 1 && curl y > out\n"
        self.assertEqual(
            list(check_docs.simple_commands(block)),
            [["grid-agent", "serve", "--model", "m", "--http", "0:1"], ["GRIDAGENT_API_KEY=1", "python", "x.py", "--a", "1"], ["curl", "y"]],
        )

    def test_programs_are_found_behind_cargo_and_the_scripts(self):
        argv, _ = check_docs.program_of(["cargo", "run", "--release", "-p", "grid-eval", "--", "--env", "e"])
        self.assertEqual(argv, [str(check_docs.DEBUG / "grid-eval"), "--env", "e"])
        argv, _ = check_docs.program_of(["cargo", "run", "-p", "gridagent-e2e", "--example", "load", "--", "--clients", "4"])
        self.assertEqual(argv, [str(check_docs.DEBUG / "examples" / "load"), "--clients", "4"])
        argv, flags = check_docs.program_of(["PYTHONPATH=.", ".venv/bin/python", "-m", "train.ray_eval", "--address", "local"])
        self.assertEqual(argv[1:], ["-m", "train.ray_eval", "--address", "local"])
        self.assertTrue(flags)
        self.assertIsNone(check_docs.program_of(["curl", "http://x"]))

    @unittest.skipUnless((check_docs.DEBUG / "grid-eval").exists(), "needs the debug build")
    def test_an_unknown_flag_or_a_bad_value_is_refused(self):
        grid_eval = str(check_docs.DEBUG / "grid-eval")
        self.assertEqual(check_docs.check_command([grid_eval, "compare", "--env", "data/rte_case5_example", "--jobs", "2"], False, "t"), [])
        self.assertEqual(len(check_docs.check_command([grid_eval, "--no-such-flag"], False, "t")), 1)
        self.assertEqual(len(check_docs.check_command([grid_eval, "--jobs", "two"], False, "t")), 1)


class Links(unittest.TestCase):
    def test_a_missing_file_or_heading_is_an_error(self):
        with tempfile.TemporaryDirectory() as d:
            doc = Path(d) / "x.md"
            (Path(d) / "there.md").write_text("")
            doc.write_text("# Top part\n[a](there.md) [b](missing.md) [c](#top-part) [d](#nowhere) [e](https://example.org/x)\n")
            old = check_docs.ROOT
            check_docs.ROOT = Path(d)
            try:
                errors = check_docs.check_links(doc)
            finally:
                check_docs.ROOT = old
        self.assertEqual(len(errors), 2, errors)
        self.assertIn("missing.md", errors[0])
        self.assertIn("#nowhere", errors[1])


class FirstRun(unittest.TestCase):
    OUTPUT = (
        "agent            mean score   survival %     wall s\n"
        "competition           62.96        100.0        9.2\n"
        "reconnect             48.01         93.1        7.2\n\n"
        "competition: kept the grid up for 100.0 % of the steps, score 62.96.\n"
        "reconnect: kept the grid up for 93.1 % of the steps, score 48.01.\n"
    )

    def check(self, readme):
        with tempfile.TemporaryDirectory() as d:
            (Path(d) / "README.md").write_text(readme)
            out = Path(d) / "out.txt"
            out.write_text(self.OUTPUT)
            old = check_docs.ROOT
            check_docs.ROOT = Path(d)
            try:
                return check_docs.check_first_run(out)
            finally:
                check_docs.ROOT = old

    def test_the_table_and_sentences_must_be_the_printed_ones(self):
        table = "| `competition` | 62.96 | 100.0 |\n| `reconnect` | 48.01 | 93.1 |\n"
        sentences = "competition: kept the grid up for 100.0 % of the steps, score 62.96.\nreconnect: kept the grid up for 93.1 % of the steps, score 48.01.\n"
        self.assertEqual(self.check(table + sentences), [])
        stale = self.check(table.replace("62.96", "62.95") + sentences)
        self.assertEqual(len(stale), 1)
        self.assertIn("competition", stale[0])
        self.assertEqual(len(self.check(table + sentences.splitlines()[0])), 1)


if __name__ == "__main__":
    unittest.main()
