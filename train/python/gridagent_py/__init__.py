"""gridagent's simulator and SMAAC rule layer for Python: `Env` (Grid2Op 1.12 rules on a Grid2Op
environment folder), `SmaacSim`, `FeatureExtractor`, the L2RPN 2020 score, and `gridagent_py.gym`,
a `gymnasium.Env` over `Env` (registered as "gridagent/GridEnv-v0" when gymnasium is installed)."""

from ._native import (
    Env,
    FeatureExtractor,
    SmaacSim,
    default_meta,
    eval_episodes,
    eval_report,
    l2rpn_score,
    play_episode,
    reports_document,
    score_reference,
    split,
)

__all__ = [
    "Env",
    "FeatureExtractor",
    "SmaacSim",
    "default_meta",
    "eval_episodes",
    "eval_report",
    "l2rpn_score",
    "play_episode",
    "reports_document",
    "score_reference",
    "split",
]

try:
    import gymnasium
except ImportError:  # gymnasium is optional: pip install gridagent-py[gym]
    gymnasium = None
if gymnasium is not None and "gridagent/GridEnv-v0" not in gymnasium.registry:
    gymnasium.register(id="gridagent/GridEnv-v0", entry_point="gridagent_py.gym:GridEnv")
