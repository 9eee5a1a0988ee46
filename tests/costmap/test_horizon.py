"""The pitch from a frame's ground: rendered scenes with a known pitch, fallbacks, the hold."""

import math

import numpy as np
import pytest

from sevnav.costmap import CameraModel
from sevnav.costmap.horizon import (
    HorizonTracker,
    PitchEstimate,
    PitchHold,
    camera_with_pitch,
    estimate_pitch,
)
from sevnav.errors import InputError
from sevnav.sim_env.scene import GroundScene, Obstacle, render_scene

SIZE = (120, 240)


@pytest.fixture(scope="module")
def open_scene():
    """Grass to 300 m with a road (level 3) left of centre and a box: ground to near the horizon."""
    res = 1.0
    x = np.arange(0.0, 300.0, res) + 0.5
    y = np.arange(-300.0, 300.0, res) + 0.5
    levels = np.full((len(y), len(x)), 2, np.uint8)
    levels[(y > -1.0) & (y < 4.0), :] = 3
    box = Obstacle(8.0, -2.0, 1.0, half_size=(0.5, 0.5), colour=(150, 62, 44))
    return GroundScene(levels, res, (0.0, -300.0), (box,))


@pytest.mark.parametrize("pitch", [-3.0, 8.0])
@pytest.mark.parametrize("hfov", [50.0, 90.0])
def test_known_pitch_of_a_rendered_scene_up_and_down(open_scene, pitch, hfov):
    cam = CameraModel.from_fov(SIZE, hfov_deg=hfov, height=1.2, pitch_deg=pitch)
    levels = render_scene(open_scene, cam).levels
    exact = estimate_pitch(levels, cam, margin_deg=0.25)
    assert exact is not None and exact.pitch_deg == pytest.approx(pitch, abs=0.5)
    assert exact.confidence > 0.8 and "upper boundary" in exact.evidence
    # The default margin puts the horizon above the ground: never a larger error below.
    safe = estimate_pitch(levels, cam)
    assert safe is not None and pitch - 0.5 < safe.pitch_deg <= pitch + 1.6
    ground_rows = np.nonzero(np.isin(levels, (2, 3)))[0]
    assert safe.horizon_row < ground_rows.min()
    row = cam.cy - cam.fy * math.tan(math.radians(safe.pitch_deg))
    assert safe.horizon_row == pytest.approx(row)


def test_ground_ending_near_gives_a_lower_bound(open_scene):
    """Ground ending at 20 m: the top of the ground lies atan(1.2 / 20) below the horizon."""
    cam = CameraModel.from_fov(SIZE, hfov_deg=60.0, height=1.2, pitch_deg=4.0)
    levels = render_scene(open_scene, cam).levels
    xy = cam.pixels_to_ground(np.argwhere(np.ones(SIZE, bool))[:, ::-1])
    far = ~(xy[:, 0] < 20.0)  # NaN (sky) or beyond 20 m
    levels = np.where(far.reshape(SIZE), 1, levels).astype(np.uint8)
    e = estimate_pitch(levels, cam, margin_deg=0.0)
    assert e is not None
    assert e.pitch_deg == pytest.approx(4.0 - math.degrees(math.atan(1.2 / 20.0)), abs=0.3)


def test_no_ground_is_none_and_ground_to_the_top_is_not_confident():
    cam = CameraModel.from_fov(SIZE)
    assert estimate_pitch(np.ones(SIZE, np.uint8), cam) is None
    specks = np.ones(SIZE, np.uint8)
    specks[::7, ::9] = 3  # isolated pixels are no evidence
    assert estimate_pitch(specks, cam) is None
    everywhere = np.full(SIZE, 3, np.uint8)
    e = estimate_pitch(everywhere, cam)
    assert e is not None and e.confidence <= 0.1 and "top of the frame" in e.evidence


def test_a_narrow_spike_is_less_confident_than_a_flat_boundary():
    cam = CameraModel.from_fov(SIZE)
    flat = np.ones(SIZE, np.uint8)
    flat[70:] = 2
    spike = flat.copy()
    spike[40:70, 100:110] = 3  # a road reaching far in 10 of 240 columns
    a, b = estimate_pitch(flat, cam), estimate_pitch(spike, cam)
    assert a is not None and b is not None
    assert b.confidence < a.confidence and b.pitch_deg > a.pitch_deg  # horizon above the spike


def test_intrinsics_scale_to_the_levels_size_and_mounting_is_ignored():
    full = CameraModel.from_fov((240, 480), hfov_deg=60.0, pitch_deg=20.0)
    levels = np.ones(SIZE, np.uint8)
    levels[80:] = 3
    e = estimate_pitch(levels, full)
    f = estimate_pitch(levels, CameraModel.from_fov(SIZE, hfov_deg=60.0, pitch_deg=0.0))
    assert e is not None and f is not None
    assert e.pitch_deg == pytest.approx(f.pitch_deg, abs=1e-6) and e.pitch_deg < 0


def test_bad_inputs_raise_input_error():
    cam = CameraModel.from_fov(SIZE)
    with pytest.raises(InputError, match="levels"):
        estimate_pitch(np.ones((*SIZE, 3), np.uint8), cam)
    with pytest.raises(InputError, match="margin_deg"):
        estimate_pitch(np.ones(SIZE, np.uint8), cam, margin_deg=-1.0)
    with pytest.raises(InputError, match="k must"):
        PitchHold(k=0)


def test_camera_with_pitch_matches_from_fov_and_keeps_intrinsics():
    level = CameraModel.from_fov(SIZE, hfov_deg=70.0, height=0.8, pitch_deg=0.0)
    for pitch in (-4.0, 9.0):
        tilted = camera_with_pitch(level, pitch)
        ref = CameraModel.from_fov(SIZE, hfov_deg=70.0, height=0.8, pitch_deg=pitch)
        np.testing.assert_allclose(tilted.base_from_camera, ref.base_from_camera, atol=1e-12)
        assert tilted.horizon_row() == pytest.approx(ref.horizon_row())
        assert (tilted.fx, tilted.cy) == (level.fx, level.cy)


def _e(pitch, confidence=0.9):
    return PitchEstimate(pitch, confidence, 0.0, f"pitch {pitch}")


def test_hold_takes_the_median_of_the_first_k_confident_estimates_then_holds():
    hold = PitchHold(k=3, min_confidence=0.5)
    assert hold.update(None) is None and hold.update(_e(20.0, 0.2)) is None  # no evidence yet
    assert hold.update(_e(2.0)).pitch_deg == 2.0 and not hold.held
    assert hold.update(_e(6.0)).pitch_deg == 4.0
    assert hold.update(_e(3.0)).pitch_deg == 3.0 and hold.held
    for pitch in (30.0, -10.0, 30.0):  # later frames do not move it
        assert hold.update(_e(pitch)).pitch_deg == 3.0
    assert "held" in hold.current.evidence


def test_uncertain_far_ground_counts_with_the_probabilities():
    """Rows 40-69 are 'impossible' by argmax but P(ground) 0.45: ground with the probabilities."""
    cam = CameraModel.from_fov(SIZE)
    probs = np.zeros((3, *SIZE), np.float32)
    probs[0] = 1.0
    probs[:, 40:70] = np.array([0.55, 0.25, 0.2])[:, None, None]
    probs[:, 70:] = np.array([0.1, 0.1, 0.8])[:, None, None]
    levels = (probs.argmax(0) + 1).astype(np.uint8)
    by_levels = estimate_pitch(levels, cam)
    by_probs = estimate_pitch(levels, cam, probs=probs)
    strict = estimate_pitch(levels, cam, probs=probs, ground_probability=0.5)
    assert by_levels is not None and by_probs is not None and strict is not None
    assert by_probs.horizon_row == pytest.approx(by_levels.horizon_row - 30)
    assert strict.pitch_deg == pytest.approx(by_levels.pitch_deg)
    with pytest.raises(InputError, match="probs"):
        estimate_pitch(levels, cam, probs=probs[:, :10])
    with pytest.raises(InputError, match="ground_probability"):
        estimate_pitch(levels, cam, probs=probs, ground_probability=0.0)


def test_the_margin_grows_as_the_confidence_falls_below_0_8():
    cam = CameraModel.from_fov(SIZE)
    spike = np.ones(SIZE, np.uint8)
    spike[70:, :60] = 2  # ground in a quarter of the columns: confidence 0.5 · 1.0
    base = estimate_pitch(spike, cam, confidence_margin_deg=0.0)
    wide = estimate_pitch(spike, cam)
    assert base is not None and wide is not None and base.confidence == wide.confidence
    assert base.confidence == pytest.approx(0.5)
    # 1.5 deg + 15 deg · (0.8 − 0.5) = 6 deg above the top of the ground (row 69.5)
    for e, margin in ((base, 1.5), (wide, 6.0)):
        assert e.horizon_row == pytest.approx(69.5 - cam.fy * math.tan(math.radians(margin)))
    flat = np.ones(SIZE, np.uint8)
    flat[70:] = 2  # confidence 1: only the base margin, with or without the confidence margin
    assert (
        estimate_pitch(flat, cam).pitch_deg
        == estimate_pitch(flat, cam, confidence_margin_deg=0.0).pitch_deg
    )
    with pytest.raises(InputError, match="confidence_margin_deg must be >= 0"):
        estimate_pitch(flat, cam, confidence_margin_deg=-1.0)


def test_tracker_holds_a_sequence_and_records_what_it_used(open_scene):
    level = CameraModel.from_fov(SIZE, hfov_deg=60.0, height=1.2, pitch_deg=0.0)
    tracker = HorizonTracker(default_pitch_deg=5.0)
    assert tracker.record() == {
        "source": "default pitch (no horizon evidence)",
        "pitch_deg": 5.0,
        "pitch_frames": 0,
    }
    np.testing.assert_allclose(
        tracker.camera(level).base_from_camera,
        CameraModel.from_fov(SIZE, hfov_deg=60.0, pitch_deg=5.0).base_from_camera,
    )
    seen = []
    for pitch in [4.0] * 5 + [-2.0] * 3:  # after the hold the camera "moves": ignored
        levels = render_scene(open_scene, camera_with_pitch(level, pitch)).levels
        tracker.observe(levels, level)
        seen.append(tracker.pitch_deg)
    assert tracker.held and len(set(seen[4:])) == 1 and tracker.frames == 5
    assert 4.0 <= seen[-1] <= 4.0 + 1.6  # the base margin only, above the true pitch
    record = tracker.record()
    assert record["source"] == "pitch estimated from the frame" and record["pitch_held"]
    assert record["pitch_deg"] == pytest.approx(seen[-1], abs=1e-3)


def test_a_single_frame_uses_a_weak_estimate_with_the_confidence_margin():
    cam = CameraModel.from_fov(SIZE, pitch_deg=0.0)
    spike = np.ones(SIZE, np.uint8)
    spike[70:, :40] = 2  # ground in a sixth of the columns: confidence 1/3 · 0.77 ≈ 0.26
    single = HorizonTracker.single_frame()
    single.observe(spike, cam)
    assert single.held and single.pitch_deg == estimate_pitch(spike, cam).pitch_deg
    sequence = HorizonTracker()
    sequence.observe(spike, cam)  # below the sequence's 0.5: not used
    assert sequence.current is None and sequence.pitch_deg == 5.0
    top = np.full(SIZE, 3, np.uint8)  # ground to the top: no horizon in view, not even alone
    lone = HorizonTracker.single_frame()
    lone.observe(top, cam)
    assert lone.current is None and "default" in lone.record()["source"]
