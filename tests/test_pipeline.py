"""plan_from_frame: one frame → prediction, costmaps, goal, path; failures vs bad input."""

import json
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

import sevnav
from sevnav.costmap import (
    CameraModel,
    CostModel,
    GroundProjector,
    Sampling,
    cautious_probs,
    inflate,
)
from sevnav.pipeline import (
    FrameCostmap,
    FramePlan,
    costmap_from_frame,
    costmap_from_probabilities,
    plan_from_frame,
)
from sevnav.planning import PlannerOptions, default_goal, path_cost, plan

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


class OracleSegmenter:
    """Returns fixed one-hot probabilities of a level map, and records its calls."""

    def __init__(self, levels):
        self.levels = levels
        self.probs = np.stack([levels == k for k in (1, 2, 3)]).astype(np.float32)
        self.calls = []

    def predict(self, image, samples=0):
        self.calls.append((image.shape, samples))
        return SimpleNamespace(probs=self.probs, levels=self.levels, expected=None)


@pytest.fixture(scope="module")
def demo():
    """The README's demo frame with its exact levels as the 'prediction'."""
    levels = cv2.imread(str(EXAMPLES / "demo_levels.png"), cv2.IMREAD_UNCHANGED)
    camera = CameraModel.load(EXAMPLES / "demo_camera.yaml")
    image = np.zeros((*levels.shape, 3), np.uint8)
    return SimpleNamespace(
        image=image, camera=camera, levels=levels, projector=GroundProjector(camera)
    )


def _run(demo, seg=None, **kw):
    seg = seg or OracleSegmenter(demo.levels)
    kw.setdefault("projector", demo.projector)
    kw.setdefault("options", PlannerOptions("grid"))
    return plan_from_frame(demo.image, demo.camera, seg, **kw)


def test_lazy_export_from_the_package():
    assert sevnav.plan_from_frame is plan_from_frame and sevnav.FramePlan is FramePlan
    with pytest.raises(AttributeError):
        sevnav.no_such_name  # noqa: B018


@pytest.mark.parametrize("radius", [0.0, 0.5, 0.8, 1.2])
def test_goal_is_chosen_on_the_costmap_the_planner_uses(demo, radius):
    result = _run(demo, robot_radius=radius)
    assert result.solved and result.failure is None and result.status == "Exact solution"
    if radius == 0.0:
        assert result.planning_costmap is result.costmap
    else:
        expected = inflate(result.costmap, inscribed_radius=radius)
        np.testing.assert_array_equal(result.planning_costmap.lethal, expected.lethal)
        # the goal the un-inflated costmap would give lies inside the inflated obstacles here
        naive = default_goal(result.costmap)
        assert result.planning_costmap.lethal_at([naive])[0]
    assert result.goal == default_goal(result.planning_costmap)
    assert not result.planning_costmap.lethal_at([result.goal])[0]
    np.testing.assert_allclose(result.path.waypoints[[0, -1]], [(0.0, 0.0), result.goal])
    assert result.path.cost == pytest.approx(
        path_cost(result.planning_costmap, result.path.waypoints)
    )


def test_fields_and_timings(demo):
    seg = OracleSegmenter(demo.levels)
    result = _run(demo, seg)
    assert result.prediction.levels is demo.levels
    assert result.cost_model == CostModel() and result.projector is demo.projector
    assert list(result.timings) == ["perception_s", "projection_s", "goal_s", "planning_s"]
    assert all(v >= 0 for v in result.timings.values())
    assert seg.calls == [(demo.image.shape, 0)]  # samples=1: one deterministic pass


def test_samples_reach_the_segmenter_and_bad_options_fail_before_it(demo):
    seg = SpreadSegmenter(demo.levels)
    _run(demo, seg, sampling=Sampling(4))
    assert seg.calls[-1][1] == 4
    for kw, needle in [
        ({"options": "grid"}, "options must be PlannerOptions"),
        ({"robot_radius": -0.1}, "robot_radius"),
        ({"robot_radius": float("nan")}, "robot_radius"),
        ({"sampling": 4}, "sampling must be a Sampling"),
    ]:
        calls = len(seg.calls)
        with pytest.raises(ValueError, match=needle):
            _run(demo, seg, **kw)
        assert len(seg.calls) == calls
    for make, needle in [
        (lambda: PlannerOptions("astar"), "unknown planner"),
        (lambda: Sampling(0), "samples must be an int in \\[1, 64\\]"),
        (lambda: Sampling(65), "samples must be an int in \\[1, 64\\]"),
        (lambda: Sampling(2.0), "samples must be an int"),
    ]:
        with pytest.raises(ValueError, match=needle):
            make()


def test_plan_from_frame_plans_as_plan_does_on_its_costmap(demo):
    """One composer: the frame's plan is plan() on the frame's costmap, goal and all."""
    model = CostModel(length_weight=0.3)
    options = PlannerOptions("grid", smooth=True)
    result = _run(demo, options=options, cost_model=model, robot_radius=0.5)
    direct = plan(result.costmap, options=options, cost_model=model, robot_radius=0.5)
    np.testing.assert_array_equal(result.path.waypoints, direct.waypoints)
    assert result.path.cost == direct.cost and result.goal == tuple(direct.waypoints[-1])


def test_cost_model_flows_through_projection_goal_and_planning(demo):
    model = CostModel(length_weight=0.5, level_costs=(1.0, 0.9, 0.0), lethal_probability=0.9)
    result = _run(demo, cost_model=model)
    assert result.cost_model is model
    probs = OracleSegmenter(demo.levels).probs
    expected = demo.projector.costmap(probs, cost_model=model)
    np.testing.assert_array_equal(result.costmap.cost, expected.cost)
    assert result.path.cost == pytest.approx(
        path_cost(result.planning_costmap, result.path.waypoints, cost_model=model)
    )
    # a projector built with a cost model lends it when none is given
    proj = GroundProjector(demo.camera, cost_model=model)
    assert _run(demo, projector=proj).cost_model is model


def test_pipeline_builds_a_projector_scaled_to_the_image(demo):
    small = demo.camera.scaled_to((180, 320))
    levels = cv2.resize(demo.levels, (320, 180), interpolation=cv2.INTER_NEAREST)
    image = np.zeros((180, 320, 3), np.uint8)
    seg = OracleSegmenter(levels)
    result = plan_from_frame(image, demo.camera, seg, options=PlannerOptions("grid"))
    assert result.projector.image_size == (180, 320)
    np.testing.assert_allclose(result.projector.camera.K, small.K)
    assert result.solved
    with pytest.raises(ValueError, match="projector's camera expects"):
        plan_from_frame(image, demo.camera, OracleSegmenter(levels), projector=demo.projector)


def test_no_reachable_goal_is_a_failure_not_an_error(demo):
    blocked = np.ones_like(demo.levels)  # everything impossible
    result = _run(demo, OracleSegmenter(blocked))
    assert not result.solved and result.path is None and result.goal is None
    assert result.status == "No goal" and "no default goal" in result.failure


def test_start_inside_the_inflated_obstacles_is_a_failure(demo):
    result = _run(demo, robot_radius=25.0)  # every cell within 25 m of an obstacle
    assert not result.solved and result.status == "Start in obstacle"
    assert "robot radius" in result.failure


def test_given_goal_errors_name_the_reason(demo):
    obstacle = default_goal(inflate(demo.projector.costmap(OracleSegmenter(demo.levels).probs),
                                    inscribed_radius=0.8))  # fmt: skip
    assert _run(demo, goal=obstacle, robot_radius=0.8).goal == obstacle
    near = (17.85, 2.15)  # the un-inflated default goal: free, but near an obstacle
    assert _run(demo, goal=near).solved
    with pytest.raises(ValueError, match="within the robot radius \\(0.8 m\\)"):
        _run(demo, goal=near, robot_radius=0.8)
    with pytest.raises(ValueError, match="outside the map"):
        _run(demo, goal=(25.0, 0.0))
    lethal = demo.projector.costmap(OracleSegmenter(demo.levels).probs).lethal
    iy, ix = np.argwhere(lethal)[0]
    cell = (0.1 * ix + 0.05, -10.0 + 0.1 * iy + 0.05)
    with pytest.raises(ValueError, match="lethal cell"):
        _run(demo, goal=cell)


def test_a_prediction_made_ahead_skips_perception(demo):
    seg = OracleSegmenter(demo.levels)
    ahead = seg.predict(demo.image)
    result = _run(demo, seg, prediction=ahead)
    assert result.prediction is ahead and len(seg.calls) == 1  # no second call
    assert result.timings["perception_s"] < 0.01 and result.solved


class SpreadSegmenter(OracleSegmenter):
    """An oracle with an MC spread: σ = 0.6 on the left third of the image, 0 elsewhere."""

    def predict(self, image, samples=0):
        d = super().predict(image, samples)
        if samples == 0:
            return d
        std = np.zeros_like(self.probs)
        std[:, :, : self.probs.shape[2] // 3] = 0.6
        return SimpleNamespace(probs=d.probs, levels=d.levels, expected=None, std=std)


def test_costmap_from_frame_is_the_plan_costmap_before_inflation(demo):
    model = CostModel(level_costs=(1.0, 0.8, 0.05))
    frame = costmap_from_frame(
        demo.image, demo.camera, OracleSegmenter(demo.levels), cost_model=model
    )
    assert isinstance(frame, FrameCostmap) and frame.cost_model is model
    assert list(frame.timings) == ["perception_s", "projection_s"]
    assert frame.projector.image_size == demo.levels.shape
    np.testing.assert_array_equal(frame.probs, OracleSegmenter(demo.levels).probs)
    planned = plan_from_frame(
        demo.image, demo.camera, OracleSegmenter(demo.levels), cost_model=model,
        options=PlannerOptions("grid"), robot_radius=0.5,
    )  # fmt: skip
    np.testing.assert_array_equal(frame.costmap.cost, planned.costmap.cost)
    np.testing.assert_array_equal(frame.costmap.lethal, planned.costmap.lethal)
    assert planned.planning_costmap.lethal.sum() > planned.costmap.lethal.sum()


def test_caution_projects_the_cautious_probabilities_of_the_samples(demo):
    seg = SpreadSegmenter(demo.levels)
    d = seg.predict(demo.image, samples=4)
    cautious = demo.projector.costmap(cautious_probs(d.probs, d.std, 1.0))
    mean = demo.projector.costmap(d.probs)
    assert cautious.lethal.sum() > mean.lethal.sum()  # σ = 0.6 > 0.5: the left third is lethal
    for sampling, expected in [
        (Sampling(4, caution=1.0), cautious),
        (Sampling(4), cautious),  # the default caution is k = 1, as in every entry point
        (Sampling(4, caution=None), mean),  # no caution: the mean of the samples
        (Sampling(1, caution=1.0), mean),  # one pass has no spread: the caution does not apply
    ]:
        got = costmap_from_frame(
            demo.image, demo.camera, seg, projector=demo.projector, sampling=sampling
        )
        np.testing.assert_array_equal(got.costmap.lethal, expected.lethal)
        np.testing.assert_array_equal(got.costmap.cost, expected.cost)
    result = _run(demo, seg, sampling=Sampling(4))  # plan_from_frame plans on it
    np.testing.assert_array_equal(result.costmap.lethal, cautious.lethal)
    np.testing.assert_array_equal(result.probs, cautious_probs(d.probs, d.std, 1.0))


def test_bad_caution_fails_before_perception_and_a_spread_is_needed(demo):
    seg = SpreadSegmenter(demo.levels)
    for caution in (-0.5, float("nan"), float("inf"), True, "1"):
        with pytest.raises(ValueError, match="caution must be a finite number"):
            _run(demo, seg, sampling=Sampling(4, caution=caution))
    assert seg.calls == []
    no_spread = OracleSegmenter(demo.levels)  # its prediction has no std
    with pytest.raises(ValueError, match="needs the MC-dropout spread"):
        _run(demo, no_spread, sampling=Sampling(4))
    with pytest.raises(ValueError, match="must be a GroundProjector"):
        costmap_from_probabilities(no_spread.probs, demo.camera)


class _UnsureSegmenter:
    """Deterministic MC 'samples': P(impossible) rises to the right, σ grows from the bottom.

    Where ``p̄1 + σ1`` passes 0.5 but ``p̄1`` does not, the default caution (k = 1) makes a
    cell lethal that the mean of the samples leaves free.
    """

    input_size = (32, 64)

    def __init__(self):
        self.calls = []

    def predict(self, image, samples=1):
        self.calls.append(samples)
        h, w = image.shape[:2]
        p1 = np.broadcast_to(np.linspace(0.05, 0.45, w, dtype=np.float32), (h, w))
        probs = np.stack([p1, 0.5 * (1.0 - p1), 0.5 * (1.0 - p1)]).astype(np.float32)
        sigma = np.broadcast_to(np.linspace(0.0, 0.2, h, dtype=np.float32)[:, None], (h, w))
        std = np.stack([sigma, 0.5 * sigma, sigma]) if samples > 1 else None
        levels = np.full((h, w), 3, np.uint8)
        return SimpleNamespace(probs=probs, levels=levels, expected=None, std=std)


def test_samples_8_give_one_costmap_through_every_entry_point(tmp_path, monkeypatch):
    """plan_from_frame, costmap_from_frame, the env's ModelPredictor, the bag's stream, the CLI."""
    pytest.importorskip("torch")  # the model predictor seeds torch's generator with samples > 1
    pytest.importorskip("ompl")
    import sevnav.pipeline
    from sevnav.cli.plan_from_image import main
    from sevnav.perception import Segmenter
    from sevnav.sim_env.predictors import ModelPredictor
    from sevnav.sim_env.scoring import ground_truth_costmap

    image = np.full((120, 200, 3), 90, np.uint8)
    path = tmp_path / "frame.png"
    cv2.imwrite(str(path), image)
    seg = _UnsureSegmenter()
    monkeypatch.setattr(Segmenter, "load", classmethod(lambda cls, weights=None, **kw: seg))
    seen = []
    real = sevnav.pipeline.plan_from_frame

    def spy(*args, **kwargs):
        seen.append((args[1], kwargs["projector"], real(*args, **kwargs)))
        return seen[-1][2]

    monkeypatch.setattr(sevnav.pipeline, "plan_from_frame", spy)
    assert main([str(path), "--samples", "8", "--planner", "grid", "--out", str(tmp_path)]) in (
        0,
        1,
    )
    camera, projector, from_cli = seen[0]
    assert seg.calls == [8]
    sampling = Sampling(8)  # the one default caution, k = 1
    costmaps = {
        "cli": from_cli.costmap,
        "plan_from_frame": real(image, camera, seg, sampling=sampling, projector=projector).costmap,
        "costmap_from_frame": costmap_from_frame(
            image, camera, seg, sampling=sampling, projector=projector
        ).costmap,
    }
    frame = SimpleNamespace(image=image, levels=np.full(image.shape[:2], 3, np.uint8), name="f")
    gt = ground_truth_costmap(projector.project_labels(frame.levels), projector.spec)
    costmaps["model_predictor"] = ModelPredictor(seg, sampling).costmap(frame, projector, gt)
    from sevnav.stream import FrameStream  # sevnav bag's per-frame step

    costmaps["bag_stream"] = (
        FrameStream(seg, sampling=sampling).process(image, camera, projector).costmap
    )
    reference = costmaps.pop("cli")
    for name, cm in costmaps.items():
        np.testing.assert_array_equal(cm.cost, reference.cost, err_msg=name)
        np.testing.assert_array_equal(cm.lethal, reference.lethal, err_msg=name)
    mean = costmap_from_frame(
        image, camera, seg, sampling=Sampling(8, caution=None), projector=projector
    ).costmap
    assert mean.lethal.sum() < reference.lethal.sum()  # the caution took part
    assert json.loads((tmp_path / "frame_plan.json").read_text())["parameters"]["caution"] == 1.0
