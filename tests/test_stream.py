"""sevnav.stream: perception ahead on a thread, one record per frame, fusion by the cost model."""

import threading
from types import SimpleNamespace

import numpy as np
import pytest

from sevnav.costmap import CameraModel, CostModel, GridSpec, Sampling, cautious_probs
from sevnav.pipeline import costmap_from_frame
from sevnav.planning import PlannerOptions
from sevnav.stream import FrameStream, FusedWindow, predict_ahead

H, W = 48, 64
GRID = GridSpec.from_ranges(0.1, (0.0, 8.0), (-4.0, 4.0))


def _camera():
    return CameraModel.from_fov((H, W), hfov_deg=70.0, height=1.0, pitch_deg=12.0)


def _probs(seed=0):
    """Asymmetric probabilities: a near post on the right, a patch at P(impossible) 0.45."""
    rng = np.random.default_rng(seed)
    p_imp = np.clip(rng.normal(0.15, 0.1, (H, W)), 0.0, 1.0).astype(np.float32)
    p_imp[30:, 40:46] = 0.9
    p_imp[16:24, 8:24] = 0.45
    return np.stack([p_imp, 0.6 * (1 - p_imp), 0.4 * (1 - p_imp)]).astype(np.float32)


class FixedSegmenter:
    """Returns the same prediction for any image; with samples, a spread that makes caution bite."""

    def __init__(self, probs):
        self.probs, self.calls = probs, []

    def predict(self, image, samples=0):
        self.calls.append(samples)
        std = np.full_like(self.probs, 0.1)
        levels = (np.argmax(self.probs, axis=0) + 1).astype(np.uint8)
        return SimpleNamespace(probs=self.probs, std=std if samples > 1 else None, levels=levels)


IMAGE = np.zeros((H, W, 3), np.uint8)


def _stream(**kw):
    kw.setdefault("fused", FusedWindow((20.0, 20.0), 0.1, 0.9))
    return FrameStream(FixedSegmenter(_probs()), grid=GRID, base_frame="base_footprint", **kw)


def test_the_record_holds_the_frames_costmap_and_the_fused_window():
    stream = _stream()
    cam = _camera()
    proj = stream.projector(cam)
    assert proj.spec == GRID and proj.cost_model == CostModel()
    record = stream.process(IMAGE, cam, proj, pose=(0.0, 0.0, 0.0))
    expected = costmap_from_frame(IMAGE, cam, stream.segmenter, projector=proj)
    np.testing.assert_array_equal(record.costmap.lethal, expected.costmap.lethal)
    assert record.costmap.frame_id == "base_footprint"
    assert record.fused.frame_id == "odom" and record.pose == (0.0, 0.0, 0.0)
    assert not record.planned and record.path is None and record.waypoints is None
    without_pose = stream.process(IMAGE, cam, proj)
    assert without_pose.fused is None and without_pose.pose is None


def _fused_lethal_on_frame_cells(record):
    cm = record.costmap
    ixy = np.argwhere(np.ones(cm.shape, bool))[:, ::-1]
    cells = record.fused.world_to_map(cm.map_to_world(ixy))
    return record.fused.lethal[cells[:, 1], cells[:, 0]].reshape(cm.shape)


@pytest.mark.parametrize(
    "model",
    [CostModel(), CostModel(lethal_probability=0.4), CostModel(lethal_share=0.9)],
)
def test_the_cost_models_lethal_rule_reaches_the_fused_grid(model):
    stream = _stream(cost_model=model)
    cam = _camera()
    record = stream.process(IMAGE, cam, stream.projector(cam), pose=(0.0, 0.0, 0.0))
    assert record.costmap.lethal.any()
    np.testing.assert_array_equal(_fused_lethal_on_frame_cells(record), record.costmap.lethal)


def test_a_looser_lethal_probability_adds_the_same_cells_to_both_grids():
    cam = _camera()
    out = {}
    for name, model in {"default": CostModel(), "loose": CostModel(lethal_probability=0.4)}.items():
        stream = _stream(cost_model=model)
        out[name] = stream.process(IMAGE, cam, stream.projector(cam), pose=(0.0, 0.0, 0.0))
    added = out["loose"].costmap.lethal & ~out["default"].costmap.lethal
    assert added.sum() > 10  # the 0.45 patch
    fused_added = _fused_lethal_on_frame_cells(out["loose"]) & ~_fused_lethal_on_frame_cells(
        out["default"]
    )
    np.testing.assert_array_equal(fused_added, added)


def test_samples_with_caution_reach_the_fused_grid():
    cam = _camera()
    stream = _stream(sampling=Sampling(4, caution=2.0))
    record = stream.process(IMAGE, cam, stream.projector(cam), pose=(0.0, 0.0, 0.0))
    assert stream.segmenter.calls == [4]
    spread = np.full_like(_probs(), 0.1)
    np.testing.assert_array_equal(record.probs, cautious_probs(_probs(), spread, 2.0))
    mean = _stream().process(IMAGE, cam, stream.projector(cam), pose=(0.0, 0.0, 0.0))
    # caution makes more cells lethal, in the frame's costmap and in the fused grid alike
    assert record.costmap.lethal.sum() > mean.costmap.lethal.sum() + 10
    np.testing.assert_array_equal(_fused_lethal_on_frame_cells(record), record.costmap.lethal)


def test_planning_records_the_path_and_fuses_the_same_probabilities():
    pytest.importorskip("ompl")
    cam = _camera()
    stream = _stream(sampling=Sampling(4, caution=1.0), plan=PlannerOptions("grid"))
    record = stream.process(IMAGE, cam, stream.projector(cam), pose=(0.5, -0.2, 0.1))
    assert record.planned and record.path is not None and record.failure is None
    assert record.waypoints.shape[1] == 2 and record.headings is None
    np.testing.assert_array_equal(
        record.probs, cautious_probs(_probs(), np.full_like(_probs(), 0.1), 1.0)
    )
    assert record.fused is not None and record.fused.lethal.any()


def test_predict_ahead_keeps_order_and_defers_a_read_error():
    class Seg:
        def __init__(self):
            self.threads = set()

        def predict(self, image, samples=0):
            self.threads.add(threading.get_ident())
            return SimpleNamespace(value=int(image[0, 0, 0]), samples=samples)

    def frames(n, fail_at=None):
        for i in range(n):
            if i == fail_at:
                raise ValueError(f"cannot decode frame {i}")
            yield SimpleNamespace(image=np.full((2, 2, 3), i, np.uint8), name=f"f{i}")

    seg, seen = Seg(), []
    out = list(predict_ahead(frames(5), seg, 3, seen.append, ahead=2))
    assert [(f.name, p.value, p.samples) for f, p, _, _ in out] == [
        (f"f{i}", i, 3) for i in range(5)
    ]
    assert [f.name for f in seen] == [f"f{i}" for i in range(5)]
    assert threading.get_ident() not in seg.threads  # predicted on another thread
    got = []
    with pytest.raises(ValueError, match="cannot decode frame 3"):
        for f, _, _, _ in predict_ahead(frames(5, fail_at=3), seg, 1, lambda f: None):
            got.append(f.name)
    assert got == ["f0", "f1", "f2"]  # every frame before the bad one came out first


def test_a_robot_radius_keeps_the_plan_off_the_inflated_obstacle():
    cam = _camera()
    plan = PlannerOptions("grid")
    thin, wide = _stream(plan=plan), _stream(plan=plan, robot_radius=0.5)
    a = thin.process(IMAGE, cam, thin.projector(cam), goal=(6.0, -1.0))
    b = wide.process(IMAGE, cam, wide.projector(cam), goal=(6.0, -1.0))
    np.testing.assert_array_equal(a.costmap.cost, b.costmap.cost)  # the frame's own costmap
    assert a.path is not None and b.path is not None
    lethal = a.costmap.map_to_world(np.argwhere(a.costmap.lethal)[:, ::-1])

    def clearance(path):  # [m] from the path's waypoints to the nearest lethal cell centre
        return min(float(np.min(np.hypot(*(lethal - p).T))) for p in path.waypoints)

    assert clearance(a.path) < 0.5 <= clearance(b.path)  # the radius moved the path off


def test_the_costmap_is_handed_out_before_planning_and_is_the_records():
    cam = _camera()
    seen = []
    stream = _stream(plan=PlannerOptions("grid"))
    record = stream.process(IMAGE, cam, stream.projector(cam), on_costmap=seen.append)
    plain = _stream(plan=PlannerOptions("grid"))
    expected = plain.process(IMAGE, cam, plain.projector(cam))
    (early,) = seen
    np.testing.assert_array_equal(early.cost, record.costmap.cost)
    np.testing.assert_array_equal(early.lethal, expected.costmap.lethal)
    np.testing.assert_array_equal(record.path.waypoints, expected.path.waypoints)
    assert stream.segmenter.calls == [0]  # perception once
