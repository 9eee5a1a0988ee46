import math
import os
from pathlib import Path
from types import SimpleNamespace

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sevnav.sim_env  # noqa: F401  (registers sevnav/Replay-v0)
from sevnav.costmap import CostModel, GridSpec, Sampling
from sevnav.perception import Frame
from sevnav.pipeline import plan_from_frame
from sevnav.planning import PlannerOptions, plan
from sevnav.planning.cost import path_cost
from sevnav.sim_env.episode import EpisodeOptions
from sevnav.sim_env.predictors import ModelPredictor
from sevnav.sim_env.replay_env import ReplayEnv

GRID = PlannerOptions("grid")

DATA = Path(
    os.environ.get("SEVNAV_DATA", Path(__file__).resolve().parents[2] / ".." / "shared" / "data")
)


@pytest.fixture
def env(small_frames, small_env_kwargs) -> ReplayEnv:
    return ReplayEnv(small_frames, **small_env_kwargs)


def test_check_env_passes(small_frames, small_env_kwargs):
    made = gymnasium.make("sevnav/Replay-v0", frames=small_frames, **small_env_kwargs)
    assert isinstance(made.unwrapped, ReplayEnv)
    check_env(made.unwrapped)


def test_same_seed_same_episode_and_score(small_frames, small_env_kwargs):
    a, b = ReplayEnv(small_frames, **small_env_kwargs), ReplayEnv(small_frames, **small_env_kwargs)
    episodes = []
    for env in (a, b, a):
        obs, info = env.reset(seed=7)
        path = plan(env.predicted_costmap, env.start, env.goal, options=GRID)
        _, reward, terminated, truncated, step_info = env.step(env.encode_path(path.waypoints))
        assert terminated and not truncated
        episodes.append((info["frame"], obs["goal"].tolist(), reward, step_info["gt_cost"]))
    assert episodes[0] == episodes[1] == episodes[2]
    goals = {tuple(a.reset(seed=s)[0]["goal"]) for s in range(6)}
    assert len(goals) > 1  # other seeds, other episodes


def test_oracle_grid_planner_has_regret_one(env):
    for seed in range(4):
        obs, info = env.reset(seed=seed)
        assert env.predicted_costmap is env.ground_truth_costmap  # oracle: what the scorer uses
        path = plan(env.predicted_costmap, env.start, env.goal, options=GRID)
        _, reward, _, _, step = env.step(env.encode_path(path.waypoints))
        assert step["success"] and step["solved"]
        assert step["regret"] == 1.0
        assert step["gt_cost"] == info["optimal_cost"] == -reward
        assert step["impossible_length"] == 0.0


def test_goals_are_reachable_driveable_and_in_range(env):
    gt, _ = env.costmaps(0)
    goals = env.goal_candidates(0)
    assert len(goals) > 10
    dist = np.hypot(goals[:, 0] - env.start[0], goals[:, 1] - env.start[1])
    assert dist.min() >= 4.0 and dist.max() <= 10.0
    assert not gt.lethal_at(goals).any() and np.isfinite(gt.cost_at(goals)).all()
    for goal in goals[:: max(len(goals) // 5, 1)]:  # the grid planner reaches them
        assert math.isfinite(plan(gt, env.start, tuple(goal), options=GRID).cost)
    obs, _ = env.reset(seed=3, options={"frame": 0})
    assert any(np.allclose(obs["goal"], g) for g in goals)


def test_goal_behind_a_wall_is_never_sampled(small_env_kwargs):
    # Levels: road (3) up to a wall of impossible (1) across the image, road (3) beyond it. The
    # grid (|y| < 2 m) is narrower than the view at the wall, so no unknown cell leads around it.
    cam = small_env_kwargs["camera"]
    levels = np.full((60, 120), 3, np.uint8)
    v_wall = int(round(cam.project([[7.0, 0.0, 0.0]])[0][0, 1]))
    levels[v_wall - 2 : v_wall + 2] = 1
    levels[:20] = 1  # sky
    frame = Frame(np.zeros((60, 120, 3), np.uint8), levels, "wall")
    narrow = GridSpec.from_ranges(0.2, (0.0, 12.0), (-2.0, 2.0))
    env = ReplayEnv([frame], **{**small_env_kwargs, "grid": narrow})
    gt, _ = env.costmaps(0)
    assert (gt.cost_at([[9.0, 0.0]]) == 0.0).all()  # road seen beyond the wall
    goals = env.goal_candidates(0)
    assert len(goals) > 0 and goals[:, 0].max() < 7.0  # but no goal there


def test_observation_encodes_the_predicted_costmap(env):
    obs, _ = env.reset(seed=1)
    cm = env.predicted_costmap
    assert obs["cost"].shape == (60, 60) and obs["cost"].dtype == np.float32
    assert np.array_equal(obs["known"].astype(bool), cm.known)
    assert np.array_equal(obs["lethal"].astype(bool), cm.lethal)
    assert (obs["cost"][~cm.known] == env.cost_model.unknown_cost).all()
    assert np.array_equal(obs["cost"][cm.known], cm.cost[cm.known])
    assert obs["start"].tolist() == [0.0, 0.0]
    assert env.observation_space.contains(obs)


def test_no_path_and_failed_paths_get_the_penalty(env):
    _, info = env.reset(seed=2)
    _, reward, terminated, _, step = env.step(env.no_path_action())
    assert terminated and not step["solved"] and not step["success"]
    assert reward == pytest.approx(-10.0 * info["optimal_cost"])
    env.reset(seed=2)
    short = np.array([env.start, (1.0, 0.0)])  # stops far from the goal
    _, reward, _, _, step = env.step(env.encode_path(short))
    assert step["solved"] and not step["reached_goal"] and not step["success"]
    assert reward == pytest.approx(-10.0 * info["optimal_cost"])


@pytest.mark.parametrize("shape", ["goal_goal", "near_goal", "late_start"])
def test_a_path_that_does_not_start_at_the_start_fails_without_raising(env, shape):
    _, info = env.reset(seed=3)
    goal, start = np.asarray(env.goal), np.asarray(env.start)
    path = {
        "goal_goal": [goal, goal],  # no length, no cost: it used to score perfectly
        "near_goal": [goal - (0.5, 0.0), goal],
        "late_start": [start + (env.start_tolerance + 0.05, 0.0), goal],
    }[shape]
    _, reward, terminated, _, step = env.step(env.encode_path(np.array(path)))
    assert terminated and step["solved"] and not step["started_at_start"]
    assert not step["success"] and step["start_error"] > env.start_tolerance
    assert reward == pytest.approx(-10.0 * info["optimal_cost"])


def test_a_path_within_the_start_tolerance_is_scored_from_the_start(env):
    _, info = env.reset(seed=3)
    optimum = plan(env.ground_truth_costmap, env.start, env.goal, options=GRID)
    nudged = optimum.waypoints.copy()
    nudged[0] += (0.0, 0.5 * env.start_tolerance)
    _, reward, _, _, step = env.step(env.encode_path(nudged))
    assert step["started_at_start"] and step["success"]
    assert step["start_error"] == pytest.approx(0.5 * env.start_tolerance)
    # the piece from the start to the first waypoint is driven and scored too
    joined = np.vstack([env.start, nudged])
    assert step["length"] == pytest.approx(np.linalg.norm(np.diff(joined, axis=0), axis=1).sum())
    assert reward == pytest.approx(-step["gt_cost"])


def test_path_through_impossible_ground_fails(env):
    env.reset(seed=0, options={"frame": 1})
    gt = env.ground_truth_costmap
    iy, ix = np.argwhere(gt.lethal & gt.known)[0]
    through = gt.map_to_world([[ix, iy]])[0]
    path = [env.start, through, env.goal]
    _, _, _, _, step = env.step(env.encode_path(path))
    assert step["reached_goal"] and not step["success"]
    assert step["impossible_length"] > 0 and math.isinf(step["regret"])


def test_step_before_reset_and_twice_raises(env):
    with pytest.raises(RuntimeError, match="reset"):
        env.step(env.no_path_action())
    env.reset(seed=0)
    env.step(env.no_path_action())
    with pytest.raises(RuntimeError, match="reset"):
        env.step(env.no_path_action())


def test_frame_without_goal_is_reported(small_env_kwargs):
    blocked = Frame(np.zeros((60, 120, 3), np.uint8), np.ones((60, 120), np.uint8), "blocked")
    env = ReplayEnv([blocked], **small_env_kwargs)
    assert env.goal_candidates(0).shape == (0, 2)
    with pytest.raises(ValueError, match="no goal can be sampled in frame 'blocked'"):
        env.reset(seed=0, options={"frame": 0})


def test_reset_skips_frames_without_goal(small_frames, small_env_kwargs):
    blocked = Frame(np.zeros((60, 120, 3), np.uint8), np.ones((60, 120), np.uint8), "blocked")
    env = ReplayEnv([blocked, small_frames[0]], **small_env_kwargs)
    for seed in range(4):
        assert env.reset(seed=seed)[1]["frame"] == small_frames[0].name


def test_model_mode_uses_the_segmenter_prediction(small_frames, small_env_kwargs):
    class AllRoad:  # a stand-in Segmenter: everything preferable
        calls = 0

        def predict(self, image):
            AllRoad.calls += 1
            h, w = image.shape[:2]
            probs = np.zeros((3, h, w), np.float32)
            probs[2] = 1.0
            return SimpleNamespace(probs=probs)

    env = ReplayEnv(small_frames, ModelPredictor(AllRoad()), **small_env_kwargs)
    env.reset(seed=0)
    cm = env.predicted_costmap
    assert AllRoad.calls == 1 and not cm.lethal.any()
    assert np.nanmax(cm.cost) < 1e-6
    assert env.ground_truth_costmap.lethal.any()  # the scorer still uses the ground truth


class _Spread:
    """MC dropout without randomness: a real model's probabilities with a fixed spread."""

    def __init__(self, segmenter):
        self.segmenter = segmenter

    def predict(self, image, samples=0):
        d = self.segmenter.predict(image)
        if samples == 0:
            return d
        std = np.empty_like(d.probs)
        std[:] = np.linspace(0.0, 0.12, d.probs.shape[2], dtype=np.float32)  # grows to the right
        return SimpleNamespace(probs=d.probs, levels=d.levels, expected=d.expected, std=std)


@pytest.mark.parametrize("mc", [False, True], ids=["one-pass", "mc-caution"])
def test_model_mode_costmap_is_the_pipelines_costmap(small_frames, tiny_segmenter, mc):
    # the same frame, camera, model and cost model through the env's model predictor and
    # through plan_from_frame: one conversion, so the costmaps agree bit for bit
    camera = small_frames.camera.scaled_to((90, 180))  # not the frames' size: both scale it
    model = CostModel(level_costs=(1.0, 0.7, 0.1), lethal_probability=0.45, lethal_share=0.4)
    segmenter = _Spread(tiny_segmenter) if mc else tiny_segmenter
    sampling = Sampling(4, caution=1.5) if mc else Sampling()
    env = ReplayEnv(
        small_frames, ModelPredictor(segmenter, sampling), camera=camera, cost_model=model
    )
    for index in (0, 3):
        frame = small_frames[index]
        ours = env.costmaps(index)[1]
        theirs = plan_from_frame(
            frame.image, camera, segmenter, options=GRID, cost_model=model, sampling=sampling
        ).costmap
        assert 0 < ours.lethal.sum() < ours.known.sum()  # not trivially all or nothing
        np.testing.assert_array_equal(ours.cost, theirs.cost)  # NaN where unknown, on both
        np.testing.assert_array_equal(ours.lethal, theirs.lethal)
        assert (ours.resolution, ours.origin, ours.frame_id) == (
            theirs.resolution,
            theirs.origin,
            theirs.frame_id,
        )
        if mc:  # the caution took part: the mean of the samples has fewer lethal cells
            mean = plan_from_frame(
                frame.image,
                camera,
                segmenter,
                options=GRID,
                cost_model=model,
                sampling=Sampling(4, caution=None),
            ).costmap
            assert mean.lethal.sum() < ours.lethal.sum()


def test_bad_arguments_raise(small_frames, small_env_kwargs):
    with pytest.raises(ValueError, match="no frames"):
        ReplayEnv([], **small_env_kwargs)
    with pytest.raises(ValueError, match="give frames"):
        ReplayEnv(dataset="camvid")
    with pytest.raises(ValueError, match="perception"):
        ReplayEnv(small_frames, perception="psychic", **small_env_kwargs)
    with pytest.raises(KeyError, match="no camera assumption"):
        ReplayEnv(small_frames, dataset="moon")
    with pytest.raises(ValueError, match="goal_range"):
        EpisodeOptions(goal_range=(5.0, 2.0))
    with pytest.raises(ValueError, match="episode_options must be EpisodeOptions"):
        ReplayEnv(small_frames, **{**small_env_kwargs, "episode_options": {"start": (0, 0)}})


def test_optimal_cost_matches_path_cost_of_grid_optimum(env):
    _, info = env.reset(seed=5)
    gt = env.ground_truth_costmap
    optimum = plan(gt, env.start, env.goal, options=GRID)
    assert info["optimal_cost"] == path_cost(gt, optimum.waypoints)


@pytest.mark.skipif(not (DATA / "camvid" / "val").is_dir(), reason="shared CamVid data absent")
def test_camvid_oracle_episode_is_scored_against_its_own_ground_truth():
    env = ReplayEnv(dataset="camvid", root=DATA / "camvid", split="val")
    obs, info = env.reset(seed=0)
    assert env.projector((360, 480)).camera.height == pytest.approx(1.3)  # the documented camera
    path = plan(env.predicted_costmap, env.start, env.goal, options=GRID)
    _, _, _, _, step = env.step(env.encode_path(path.waypoints))
    assert step["success"] and step["regret"] == 1.0 and step["frame"] == info["frame"]


def test_cost_model_reaches_projection_ground_truth_and_score(small_frames, small_env_kwargs):
    from sevnav.costmap import CostModel

    model = CostModel(length_weight=0.3, level_costs=(1.0, 0.7, 0.1), lethal_share=0.5)
    env = ReplayEnv(small_frames, cost_model=model, **small_env_kwargs)
    assert (env.cost_model.length_weight, env.cost_model.unknown_cost) == (0.3, 1.0)
    assert env.projector(small_frames[0].levels.shape).cost_model == model
    gt, _ = env.costmaps(0)
    known = np.unique(gt.cost[gt.known & ~gt.lethal]).tolist()
    assert set(np.round(known, 6)) <= {0.7, 0.1}
    env.reset(seed=0)
    path = plan(env.predicted_costmap, env.start, env.goal, options=GRID, cost_model=model)
    _, _, _, _, info = env.step(env.encode_path(path.waypoints))
    truth = env.ground_truth_costmap
    assert info["gt_cost"] == pytest.approx(path_cost(truth, path.waypoints, cost_model=model))
    assert info["regret"] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="unknown_cost"):
        ReplayEnv(small_frames, cost_model=CostModel(unknown_cost=None), **small_env_kwargs)


def _open_ground_frames(level, pitches, size=(60, 120)):
    """Frames of grass to 300 m with a road, rendered at each pitch [deg] (labels exact)."""
    from sevnav.costmap.horizon import camera_with_pitch
    from sevnav.sim_env.scene import GroundScene, render_scene

    levels = np.full((600, 300), 2, np.uint8)
    levels[295:305, :] = 3
    scene = GroundScene(levels, 1.0, (0.0, -300.0), ())
    out = []
    for i, pitch in enumerate(pitches):
        r = render_scene(scene, camera_with_pitch(level, pitch), seed=i)
        out.append(Frame(r.image, r.levels, f"f{i}"))
    return out


def test_the_estimated_pitch_replaces_the_assumed_one_and_is_held():
    from sevnav.costmap.horizon import camera_with_pitch
    from sevnav.sim_env.cameras import DATASET_CAMERAS

    level = DATASET_CAMERAS["synthetic"].level_camera((60, 120))
    # five frames at 7 deg, then frames 10 deg higher: the hold must not follow them
    frames = _open_ground_frames(level, [7.0] * 5 + [-3.0] * 3)
    env = ReplayEnv(frames, dataset="synthetic", pitch="estimated")
    record = env.camera_record
    assert "estimated" in record["source"] and record["pitch_held"]
    assert record["pitch_frames"] == 5
    assert 7.0 <= record["pitch_deg"] <= 7.0 + 2.5  # the margin puts the horizon above
    used = env.projector((60, 120)).camera
    expected = camera_with_pitch(level, env.pitch_tracker.pitch_deg)
    np.testing.assert_allclose(used.base_from_camera, expected.base_from_camera, atol=1e-12)
    _, info = env.reset(seed=0, options={"frame": 6})
    assert info["camera"] == record
    path = plan(env.predicted_costmap, env.start, env.goal, options=GRID)
    assert env.step(env.encode_path(path.waypoints))[4]["camera"] == record


def test_the_assumed_or_given_camera_is_not_estimated():
    from sevnav.sim_env.cameras import DATASET_CAMERAS

    level = DATASET_CAMERAS["synthetic"].level_camera((60, 120))
    frames = _open_ground_frames(level, [7.0] * 2)
    assumed = ReplayEnv(frames, dataset="synthetic")
    assert assumed.camera_record == {"source": "synthetic assumption", "pitch_deg": 5.0}
    assert ReplayEnv(frames, camera=level).camera_record == {"source": "given", "height": 1.2}
    with pytest.raises(ValueError, match="give no camera"):
        ReplayEnv(frames, camera=level, pitch="estimated")
    with pytest.raises(ValueError, match="pitch must be None or 'estimated'"):
        ReplayEnv(frames, pitch="auto")
    # labels without ground: no evidence, the assumed pitch stays and the record says so
    sky = [Frame(f.image, np.ones_like(f.levels), f.name) for f in frames]
    record = ReplayEnv(sky, dataset="synthetic", pitch="estimated").camera_record
    assert record == {
        "source": "default pitch (no horizon evidence)",
        "pitch_deg": 5.0,
        "pitch_frames": 2,
    }
