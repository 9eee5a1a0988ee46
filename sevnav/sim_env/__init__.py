"""Replay environment, scoring and synthetic scenes: score planned paths against ground truth.

``gymnasium.make("sevnav.sim_env:sevnav/Replay-v0", ...)`` (the module form: gymnasium imports
this package, which registers the id) builds a :class:`ReplayEnv` from
frames and a predictor (:class:`OraclePredictor`, :class:`ModelPredictor`,
:class:`CachedPredictor`); :func:`score_path` scores a path on a ground-truth costmap;
:class:`GridMetrics` pools the grid metrics ``far_lethal`` and ``near_missed``;
:func:`run_benchmark` runs planners over replayed episodes; synthetic frames for tests,
examples and benchmarks come from :mod:`sevnav.sim_env.scene` and :class:`SyntheticFrames`.

Importing this package imports gymnasium, the costmap and planning packages and the dataset
readers, never torch (a ``Segmenter`` is loaded only in ``model`` perception mode).
"""

from __future__ import annotations

import gymnasium

from sevnav.sim_env.benchmark import run_benchmark
from sevnav.sim_env.cameras import DATASET_CAMERAS, CameraAssumption, default_camera
from sevnav.sim_env.episode import Episode, EpisodeOptions, ReplayFrame
from sevnav.sim_env.grid_metrics import GridMetrics, ProjectedGridMetrics
from sevnav.sim_env.ground import GroundScene, Obstacle
from sevnav.sim_env.predictors import (
    CachedPredictor,
    ModelPredictor,
    OraclePredictor,
    Predictor,
    make_predictor,
)
from sevnav.sim_env.replay_env import ReplayEnv
from sevnav.sim_env.scene import RenderedScene, demo_scene, random_scene, render_scene
from sevnav.sim_env.scoring import PathScore, ground_truth_costmap, score_path
from sevnav.sim_env.synthetic import SyntheticFrames

__all__ = [
    "DATASET_CAMERAS",
    "CachedPredictor",
    "CameraAssumption",
    "Episode",
    "EpisodeOptions",
    "GridMetrics",
    "GroundScene",
    "ModelPredictor",
    "Obstacle",
    "OraclePredictor",
    "PathScore",
    "Predictor",
    "ProjectedGridMetrics",
    "RenderedScene",
    "ReplayEnv",
    "ReplayFrame",
    "SyntheticFrames",
    "default_camera",
    "demo_scene",
    "ground_truth_costmap",
    "make_predictor",
    "random_scene",
    "render_scene",
    "run_benchmark",
    "score_path",
]

if "sevnav/Replay-v0" not in gymnasium.registry:
    gymnasium.register(id="sevnav/Replay-v0", entry_point="sevnav.sim_env.replay_env:ReplayEnv")
