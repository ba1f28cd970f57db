"""Training windows drawn by how early the policy loses them (train/priority.py)."""
import unittest

import numpy as np

from train.priority import WindowPriority


class WindowPriorityTest(unittest.TestCase):
    def test_windows_lost_early_come_back_more_often(self):
        wp = WindowPriority(["a", "b"], [0, 288], floor=0.05, uniform=0.2)
        wp.record("a", 0, 10, 100)     # lost at 10 %: priority 0.9
        wp.record("a", 288, 100, 100)  # finished: the floor
        wp.record("b", 0, 100, 100)
        wp.record("b", 288, 100, 100)
        rng = np.random.default_rng(0)
        draws = [wp.sample(rng) for _ in range(4000)]
        share = draws.count(("a", 0)) / len(draws)
        # 0.8 × 0.9 / 1.05 + 0.2 / 4 = 0.736
        self.assertAlmostEqual(share, 0.736, delta=0.03)
        self.assertGreater(min(draws.count(w) for w in wp.windows), 0, "every window still comes back")

    def test_unplayed_windows_first_and_state_round_trips(self):
        wp = WindowPriority(["a"], [0, 288, 576])
        wp.record("a", 288, 50, 100)
        self.assertEqual(wp.priority.tolist(), [1.0, 0.5, 1.0])
        again = WindowPriority(["a"], [0, 288, 576])
        again.load_state_dict(wp.state_dict())
        self.assertEqual(again.priority.tolist(), wp.priority.tolist())
        self.assertEqual(wp.summary(), (2.5 / 3, 2 / 3))


if __name__ == "__main__":
    unittest.main()
