"""score.py's episode order: Grid2Op's runner plays episode i on scenario i mod n (scenarios in
name order), so a split that holds each scenario out several times is played round by round."""
import pathlib
import sys
import unittest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
import score  # noqa: E402


class EpisodeOrder(unittest.TestCase):
    def test_rounds_follow_the_runner(self):
        split = [{"scenario": "b", "seed": 1}, {"scenario": "a", "seed": 0}, {"scenario": "a", "seed": 2}, {"scenario": "b", "seed": 3}]
        got = [(e["scenario"], e["seed"]) for e in score.episode_order(split)]
        self.assertEqual(got, [("a", 0), ("b", 1), ("a", 2), ("b", 3)])
        n = 2
        self.assertTrue(all(got[i][0] == sorted({"a", "b"})[i % n] for i in range(len(got))), "episode i is scenario i mod n")

    def test_once_each_keeps_name_order(self):
        split = [{"scenario": "c", "seed": 5}, {"scenario": "a", "seed": 7}]
        self.assertEqual([e["seed"] for e in score.episode_order(split)], [7, 5])

    def test_uneven_repeats_are_refused(self):
        with self.assertRaises(SystemExit):
            score.episode_order([{"scenario": "a", "seed": 0}, {"scenario": "a", "seed": 1}, {"scenario": "b", "seed": 2}])


if __name__ == "__main__":
    unittest.main()
