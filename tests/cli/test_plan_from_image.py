import json
import time

import cv2
import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("ompl")

from sevnav.cli.plan_from_image import main  # noqa: E402
from sevnav.costmap import CameraModel  # noqa: E402
from sevnav.perception.checkpoint import save_model  # noqa: E402
from sevnav.perception.model import build_segnet  # noqa: E402

H, W = 96, 160


def _constant_model(path, logits):
    """A tiny random SegNet whose head outputs constant logits, so the map is predictable."""
    torch.manual_seed(0)
    model = build_segnet(width=0.125)
    with torch.no_grad():
        model.classifier.weight.zero_()
        model.classifier.bias.copy_(torch.tensor(logits))
    return save_model(path, model, input_size=(32, 64))


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    root = tmp_path_factory.mktemp("models")
    return {
        "preferable": _constant_model(root / "pref.pt", [-2.0, 0.0, 2.0]),
        "impossible": _constant_model(root / "imp.pt", [3.0, 0.0, 0.0]),
    }


@pytest.fixture
def frame(tmp_path):
    rng = np.random.default_rng(0)
    path = tmp_path / "frame01.png"
    cv2.imwrite(str(path), rng.integers(0, 256, (H, W, 3), dtype=np.uint8))
    return path


def _read(out, stem="frame01"):
    return json.loads((out / f"{stem}_plan.json").read_text())


def test_solved_with_a_goal_writes_png_and_json(frame, models, capsys):
    rc = main(
        [
            str(frame),
            "--weights",
            str(models["preferable"]),
            "--goal",
            "8",
            "1.5",
            "--planner",
            "grid",
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and "solved with grid" in out[0]
    record = _read(frame.parent)
    assert record["solved"] is True and record["status"] == "Exact solution"
    pts = np.array(record["path"]["waypoints_m"])
    np.testing.assert_allclose(pts[0], [0.0, 0.0])
    np.testing.assert_allclose(pts[-1], [8.0, 1.5])
    assert record["goal_m"] == [8.0, 1.5]
    params = record["parameters"]
    assert params["planner"] == "grid" and params["time_limit_s"] == 0.25
    assert params["camera"]["image_size"] == [H, W]
    # ground everywhere, to the top of the frame: no horizon in view, the default pitch is used
    assert params["camera"]["source"] == "default from_fov, default pitch (no horizon evidence)"
    assert params["camera"]["height"] == 1.2 and params["camera"]["pitch_deg"] == 5.0
    assert params["grid"] == {"resolution": 0.1, "x_range": [0.0, 20.0], "y_range": [-10.0, 10.0]}
    stages = {
        "read_s",
        "load_model_s",
        "perception_s",
        "projection_s",
        "goal_s",
        "planning_s",
        "write_s",
        "total_s",
    }
    assert set(record["timings_s"]) == stages
    assert all(v >= 0 for v in record["timings_s"].values())
    picture = cv2.imread(str(frame.parent / "frame01_plan.png"))
    from sevnav.cli.panel_scales import AXIS_WIDTH, BAR_WIDTH

    assert picture.shape[0] > H  # 200 × 200 grid: a square map beside the frame, its scales
    assert picture.shape[1] == W + AXIS_WIDTH + H + BAR_WIDTH
    assert not list(frame.parent.glob(".*tmp"))


def test_default_planner_and_default_goal(frame, models, capsys):
    rc = main([str(frame), "--weights", str(models["preferable"]), "--time-limit", "0.1"])
    assert rc == 0
    record = _read(frame.parent)
    assert record["parameters"]["planner"] == "bitstar"
    assert record["parameters"]["goal_rule"] == "sevnav.planning.default_goal"
    goal = record["goal_m"]
    assert 16.0 <= goal[0] < 20.0 and abs(goal[1]) < 1.0  # far and straight ahead
    assert record["path"]["waypoints_m"][-1] == goal
    assert "goal_s" in record["timings_s"]
    assert "solved with bitstar" in capsys.readouterr().out


def test_no_path_exits_1_and_still_writes_files(frame, models, capsys, tmp_path):
    out = tmp_path / "results"
    rc = main([str(frame), "--weights", str(models["impossible"]), "--out", str(out)])
    assert rc == 1
    record = _read(out)
    assert record["solved"] is False and record["path"] is None
    assert record["status"] == "No goal"
    assert (out / "frame01_plan.png").is_file()
    assert "no path" in capsys.readouterr().out


def test_nav2_files(frame, models, tmp_path):
    out = tmp_path / "nav2"
    rc = main(
        [
            str(frame),
            "--weights",
            str(models["preferable"]),
            "--goal",
            "5",
            "0",
            "--planner",
            "grid",
            "--nav2",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    meta = (out / "frame01_costmap.yaml").read_text()
    assert "mode: scale" in meta and (out / "frame01_costmap.png").is_file()
    assert _read(out)["outputs"]["nav2_yaml"].endswith("frame01_costmap.yaml")


def test_camera_file_is_scaled_to_the_frame(frame, models, tmp_path):
    cam = CameraModel.from_fov((2 * H, 2 * W), hfov_deg=70.0, height=1.0, pitch_deg=8.0)
    path = cam.save(tmp_path / "cam.yaml")
    rc = main(
        [
            str(frame),
            "--weights",
            str(models["preferable"]),
            "--camera",
            str(path),
            "--goal",
            "6",
            "0",
            "--planner",
            "grid",
        ]
    )
    assert rc == 0
    info = _read(frame.parent)["parameters"]["camera"]
    assert info["image_size"] == [H, W]
    assert info["K"][0][0] == pytest.approx(cam.fx / 2)


def _one_line_error(capsys, *needles):
    err = capsys.readouterr().err.strip().splitlines()
    err = [line for line in err if not line.startswith(("INFO", "DEBUG"))]
    assert len(err) == 1, err
    assert err[0].startswith("plan-from-image: error:")
    assert "Traceback" not in err[0]
    for needle in needles:
        assert needle in err[0]


def test_bad_inputs_exit_2_with_one_line(frame, models, tmp_path, capsys):
    w = ["--weights", str(models["preferable"])]
    corrupt = tmp_path / "corrupt.png"
    corrupt.write_bytes(b"\x89PNG not really")
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("image_size: [1, 2\n")
    info = tmp_path / "info.yaml"
    info.write_text(
        "image_width: 160\nimage_height: 96\ncamera_matrix: {data: "
        "[100, 0, 80, 0, 100, 48, 0, 0, 1]}\n"
    )
    cases = [
        ([str(tmp_path / "missing.png"), *w], "frame not found"),
        ([str(corrupt), *w], "cannot decode"),
        ([str(frame), *w, "--camera", str(tmp_path / "none.yaml")], "camera file not found"),
        ([str(frame), *w, "--camera", str(bad_yaml)], "not valid YAML"),
        ([str(frame), *w, "--camera", str(info)], "needs the mounting"),
        ([str(frame), *w, "--goal", "30", "0"], "outside the map"),
        ([str(frame), *w, "--goal", "5", "-10.5"], "outside the map"),
        ([str(frame), *w, "--planner", "astar"], "unknown planner 'astar'; valid names: grid"),
        ([str(frame), *w, "--space", "r3"], "unknown space"),
        ([str(frame), *w, "--time-limit", "0"], "--time-limit"),
        ([str(frame), *w, "--space", "dubins"], "turning_radius"),
        ([str(frame), "--weights", str(tmp_path / "nope.pt")], "nope.pt"),
        ([str(frame), *w, "--goal", "1"], "--goal"),
        ([str(frame), *w, "--out", str(frame)], "--out must be a folder"),
    ]
    for argv, needle in cases:
        assert main(argv) == 2, argv
        _one_line_error(capsys, needle)


def test_goal_inside_an_obstacle_exits_2_and_keeps_earlier_files(frame, models, capsys):
    assert (
        main(
            [
                str(frame),
                "--weights",
                str(models["preferable"]),
                "--goal",
                "8",
                "0",
                "--planner",
                "grid",
            ]
        )
        == 0
    )
    before = {p.name: p.read_bytes() for p in frame.parent.glob("frame01_plan.*")}
    capsys.readouterr()
    rc = main([str(frame), "--weights", str(models["impossible"]), "--goal", "8", "0"])
    assert rc == 2
    _one_line_error(capsys, "lethal cell")
    after = {p.name: p.read_bytes() for p in frame.parent.glob("frame01_plan.*")}
    assert after == before


def test_help_exits_0(capsys):
    with pytest.raises(SystemExit) as info:
        raise SystemExit(main(["--help"]))
    assert info.value.code == 0
    assert "plan-from-image" in capsys.readouterr().out


def test_ros_camera_info_with_height_and_pitch(frame, models, tmp_path):
    info = tmp_path / "info.yaml"
    info.write_text(
        "image_width: 320\nimage_height: 192\n"
        "camera_matrix: {rows: 3, cols: 3, data: [200, 0, 160, 0, 200, 96, 0, 0, 1]}\n"
    )
    argv = [
        str(frame),
        "--weights",
        str(models["preferable"]),
        "--camera",
        str(info),
        "--height",
        "0.9",
        "--pitch",
        "4",
        "--goal",
        "6",
        "0",
        "--planner",
        "grid",
    ]
    assert main(argv) == 0
    cam = _read(frame.parent)["parameters"]["camera"]
    assert cam["height"] == 0.9 and cam["pitch_deg"] == 4.0
    assert cam["image_size"] == [H, W]
    assert cam["K"][0][0] == pytest.approx(100.0)  # halved with the image
    assert cam["base_from_camera"][2][3] == pytest.approx(0.9)


def test_readme_main_command_on_the_shipped_example(tmp_path, capsys):
    """`plan-from-image examples/demo_frame.png --camera examples/demo_camera.yaml`."""
    from pathlib import Path

    examples = Path(__file__).resolve().parents[2] / "examples"
    argv = [str(examples / "demo_frame.png"), "--camera", str(examples / "demo_camera.yaml"),
            "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    record = json.loads((tmp_path / "demo_frame_plan.json").read_text())
    assert record["solved"] and record["parameters"]["weights"] == "bundled"
    assert (tmp_path / "demo_frame_plan.png").is_file()
    assert "solved" in capsys.readouterr().out


def test_demo_plans_on_the_bundled_frame_into_the_current_folder(tmp_path, monkeypatch, capsys):
    """`plan-from-image --demo`: what a wheel user runs; nothing is written into the package."""
    from sevnav.cli.plan_arguments import DEMO_CAMERA, DEMO_FRAME

    shipped = sorted(p.name for p in DEMO_FRAME.parent.iterdir())
    monkeypatch.chdir(tmp_path)
    assert main(["--demo", "--planner", "grid"]) == 0
    record = json.loads((tmp_path / "demo_frame_plan.json").read_text())
    assert record["solved"] and record["frame"] == str(DEMO_FRAME)
    assert record["parameters"]["camera"]["source"] == str(DEMO_CAMERA)
    assert record["parameters"]["camera"]["image_size"] == [360, 640]  # the demo camera's
    assert cv2.imread(str(tmp_path / "demo_frame_plan.png")) is not None
    assert sorted(p.name for p in DEMO_FRAME.parent.iterdir()) == shipped
    out = tmp_path / "elsewhere"
    assert main(["--demo", "--planner", "grid", "--out", str(out)]) == 0
    assert (out / "demo_frame_plan.png").is_file()
    assert "solved" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([], "required: INPUT (or --demo)"),
        (["--demo", "frame.png"], "--demo plans on the bundled frame and camera"),
        (["--demo", "--camera", "cam.yaml"], "--demo plans on the bundled frame and camera"),
    ],
)
def test_demo_and_inputs_exit_2_with_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and message in err[0]


def _demo_argv(tmp_path):
    from pathlib import Path

    examples = Path(__file__).resolve().parents[2] / "examples"
    return [str(examples / "demo_frame.png"), "--camera", str(examples / "demo_camera.yaml"),
            "--out", str(tmp_path)]  # fmt: skip


@pytest.mark.parametrize("radius", ["0.5", "0.8", "1.5"])
def test_robot_radius_on_the_readme_demo_plans(tmp_path, radius, capsys):
    """Exited 2 before: the goal was chosen before inflation (0.5 m: "goal lies in a lethal
    cell"), and the inflation ring was narrower than the robot (0.8 m)."""
    rc = main([*_demo_argv(tmp_path), "--robot-radius", radius, "--planner", "grid"])
    assert rc == 0, capsys.readouterr().err
    record = json.loads((tmp_path / "demo_frame_plan.json").read_text())
    assert record["solved"] and record["parameters"]["robot_radius_m"] == float(radius)
    assert record["costmap"]["planning_lethal_share"] > record["costmap"]["lethal_share"]
    assert record["path"]["cost"] is not None  # finite on the inflated costmap


def test_cost_model_options_are_applied_and_recorded(frame, models, tmp_path):
    w = ["--weights", str(models["preferable"]), "--planner", "grid", "--goal", "8", "1.5"]
    assert main([str(frame), *w, "--length-weight", "0.3", "--no-smooth"]) == 0
    record = _read(frame.parent)
    model = record["parameters"]["cost_model"]
    assert model["length_weight"] == 0.3 and model["unknown_cost"] == 1.0
    assert model["level_costs"] == {"impossible": 1.0, "possible": 0.5, "preferable": 0.0}
    assert record["parameters"]["smooth"] is False
    # the recorded model read back from a file, with the loose options on top
    saved = tmp_path / "model.json"
    saved.write_text(json.dumps({**model, "lethal_share": 0.5}))
    argv = [str(frame), *w, "--cost-model", str(saved), "--unknown-cost", "0.7"]
    assert main(argv) == 0
    again = _read(frame.parent)["parameters"]
    assert again["cost_model"] == {**model, "lethal_share": 0.5, "unknown_cost": 0.7}
    assert again["smooth"] is True


def test_bad_cost_model_options_exit_2(frame, models, tmp_path, capsys):
    w = [str(frame), "--weights", str(models["preferable"]), "--planner", "grid"]
    bad = tmp_path / "bad.json"
    bad.write_text('{"length_weight": -1}')
    cases = [
        ([*w, "--cost-model", str(bad)], "length_weight must be >= 0"),
        ([*w, "--cost-model", str(tmp_path / "none.json")], "none.json"),
        ([*w, "--unknown-cost", "cheap"], "--unknown-cost must be a number or 'forbid'"),
        ([*w, "--unknown-cost", "forbid"], "start (0, 0) m lies in unknown space"),
        ([*w, "--length-weight", "nan"], "length_weight must be finite"),
        ([*w, "--robot-radius", "-1"], "robot_radius must be >= 0"),
        ([*w, "--samples", "0"], "--samples must be >= 1"),
        ([*w, "--samples", "-2"], "--samples must be >= 1"),
        ([*w, "--samples", "65"], "--samples must be at most 64, got 65"),
        ([*w, "--samples", "100000"], "--samples must be at most 64"),  # hung the command
        ([*w, "--samples", "1e30"], "--samples"),
    ]
    for argv, needle in cases:
        t0 = time.perf_counter()
        assert main(argv) == 2, argv
        _one_line_error(capsys, needle)
        assert time.perf_counter() - t0 < 10.0, argv  # refused up front, not after sampling


# -- sequences and video ------------------------------------------------------------------------


def _write_video(path, n, size=(H, W)):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 12.0, size[::-1])
    rng = np.random.default_rng(1)
    for _ in range(n):
        writer.write(rng.integers(0, 256, (*size, 3), dtype=np.uint8))
    writer.release()
    return path


def _summary_csv(folder):
    import csv

    with open(folder / "summary.csv", newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_several_images_and_a_folder_keep_their_names(frame, models, tmp_path, capsys):
    folder = tmp_path / "seq"
    folder.mkdir()
    rng = np.random.default_rng(2)
    for name in ("b", "a"):
        cv2.imwrite(str(folder / f"{name}.png"), rng.integers(0, 256, (H, W, 3), dtype=np.uint8))
    out = tmp_path / "out"
    argv = [str(frame), str(folder), "--weights", str(models["preferable"]), "--planner", "grid"]
    drawn, put_text = [], cv2.putText

    def spy(img, text, *args, **kwargs):  # on the writer's thread
        drawn.append(text)
        return put_text(img, text, *args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cv2, "putText", spy)
        assert main([*argv, "--out", str(out)]) == 0
    # a folder's images are a sequence: their position, no time; a lone image file: none
    assert [t for t in drawn if t.startswith("frame ")] == ["frame 0", "frame 1"]
    assert sorted(p.name for p in out.glob("*_plan.*")) == [
        "a_plan.json", "a_plan.png", "b_plan.json", "b_plan.png",
        "frame01_plan.json", "frame01_plan.png",
    ]  # fmt: skip
    rows = _summary_csv(out)
    assert [(r["frame"], r["index"], r["solved"]) for r in rows] == [
        ("frame01", "0", "1"),
        ("a", "0", "1"),
        ("b", "1", "1"),
    ]
    assert all(float(r["J"]) > 0 and float(r["goal_x_m"]) > 10 for r in rows)
    assert all(float(r["total_s"]) > 0 for r in rows)  # no timing order: the machine is shared
    assert len(capsys.readouterr().out.strip().splitlines()) == 4  # 3 frames + the summary


def test_video_every_n_with_panel_video(models, tmp_path, capsys):
    clip = _write_video(tmp_path / "drive.mp4", 7)
    out = tmp_path / "out"
    argv = [str(clip), "--weights", str(models["preferable"]), "--planner", "grid"]
    panels = tmp_path / "panels.mp4"
    drawn, put_text = [], cv2.putText

    def spy(img, text, *args, **kwargs):  # on the writer's thread
        drawn.append(text)
        return put_text(img, text, *args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cv2, "putText", spy)
        assert main([*argv, "--every", "3", "--out", str(out), "--video-out", str(panels)]) == 0
    frames = [t for t in drawn if t.startswith("frame ")]
    assert frames == ["frame 0, t = 0.000 s", "frame 3, t = 0.250 s", "frame 6, t = 0.500 s"]
    names = sorted(p.name for p in out.glob("*_plan.png"))
    assert names == ["drive_000000_plan.png", "drive_000003_plan.png", "drive_000006_plan.png"]
    record = json.loads((out / "drive_000003_plan.json").read_text())
    assert record["index"] == 3 and record["name"] == "drive_000003"
    assert record["frame"] == str(clip) and record["parameters"]["every"] == 3
    assert "load_model_s" not in record["timings_s"]  # the model loaded once, for frame 0
    first = json.loads((out / "drive_000000_plan.json").read_text())
    assert first["timings_s"]["load_model_s"] > 0
    assert [r["index"] for r in _summary_csv(out)] == ["0", "3", "6"]
    capture = cv2.VideoCapture(str(panels))
    assert capture.get(cv2.CAP_PROP_FRAME_COUNT) == 3
    assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(4.0)  # 12 fps / every 3
    ok, panel = capture.read()
    png = cv2.imread(str(out / "drive_000000_plan.png"))
    assert ok and panel.shape[:2] == (png.shape[0] - png.shape[0] % 2, png.shape[1])
    capture.release()
    assert "3 panels ->" in capsys.readouterr().out


def test_a_full_disk_under_the_panel_video_exits_2_naming_it_and_keeps_every_frame(
    models, tmp_path, capsys, monkeypatch
):
    """The encoder's write fails at the second panel: the video stops, the frames go on."""
    import errno

    import av

    clip = _write_video(tmp_path / "drive.mp4", 4)
    out, panels = tmp_path / "out", tmp_path / "panels.mp4"
    real_mux, calls = av.container.OutputContainer.mux, []

    def full_disk(self, packets):
        calls.append(1)
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_mux(self, packets)

    monkeypatch.setattr(av.container.OutputContainer, "mux", full_disk)
    argv = [str(clip), "--weights", str(models["preferable"]), "--planner", "grid"]
    assert main([*argv, "--out", str(out), "--video-out", str(panels)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"plan-from-image: error: {panels}: the video could not be written whole (4 panels; "
        "disk full?): No space left on device"
    ]
    assert len(list(out.glob("drive_*_plan.png"))) == 4 == len(list(out.glob("*_plan.json")))
    assert [r["index"] for r in _summary_csv(out)] == ["0", "1", "2", "3"]  # written before
    assert not panels.exists() and not list(tmp_path.glob(".panels.*"))


def test_any_frame_without_a_path_exits_1_and_writes_everything(models, tmp_path, monkeypatch):
    """Bright frames are 'impossible' everywhere, dark ones preferable."""
    from types import SimpleNamespace

    from sevnav.perception import Segmenter

    class BrightIsBlocked:
        input_size = (32, 64)

        def predict(self, image, samples=0):
            h, w = image.shape[:2]
            probs = np.zeros((3, h, w), np.float32)
            probs[0 if image.mean() > 128 else 2] = 1.0
            return SimpleNamespace(probs=probs, levels=probs.argmax(0).astype(np.uint8) + 1)

    fake = classmethod(lambda cls, path=None, **kw: BrightIsBlocked())
    monkeypatch.setattr(Segmenter, "load", fake)
    folder = tmp_path / "seq"
    folder.mkdir()
    for name, value in (("a_dark", 20), ("b_bright", 230), ("c_dark", 30)):
        cv2.imwrite(str(folder / f"{name}.png"), np.full((H, W, 3), value, np.uint8))
    assert main([str(folder), "--planner", "grid"]) == 1
    rows = _summary_csv(folder)
    assert [(r["frame"], r["solved"], r["status"]) for r in rows] == [
        ("a_dark", "1", "Exact solution"),
        ("b_bright", "0", "No goal"),
        ("c_dark", "1", "Exact solution"),
    ]
    assert rows[1]["J"] == "" and rows[1]["goal_x_m"] == ""
    assert len(list(folder.glob("*_plan.png"))) == 3 and len(list(folder.glob("*_plan.json"))) == 3
    # the folder now also holds the outputs; planning it again skips them
    assert main([str(folder), "--planner", "grid"]) == 1
    assert len(_summary_csv(folder)) == 3


def test_bad_sequence_inputs_exit_2_before_the_model_loads(models, tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    broken = tmp_path / "broken.mp4"
    broken.write_bytes(b"\x00" * 64)
    clip = _write_video(tmp_path / "ok.mp4", 2)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    for sub in ("a", "b"):
        cv2.imwrite(str(tmp_path / sub / "x.png"), np.zeros((H, W, 3), np.uint8))
    w = ["--weights", str(tmp_path / "never-loaded.pt")]  # reaching the model would name it
    cases = [
        ([str(empty), *w], "holds no image files"),
        ([str(clip), *w, "--every", "0"], "--every must be >= 1"),
        ([str(clip), *w, "--video-out", str(tmp_path / "p.gif")], "must end in .mp4 or .webm"),
        ([str(clip), *w, "--video-out", str(tmp_path)], "--video-out must name a video file"),
        (
            [str(tmp_path / "a" / "x.png"), str(tmp_path / "b" / "x.png"), *w, "--out", "o"],
            "would write the same output files",
        ),
    ]
    for argv, needle in cases:
        assert main(argv) == 2, argv
        _one_line_error(capsys, needle)
    assert main([str(broken), "--weights", str(models["preferable"])]) == 2
    _one_line_error(capsys, "broken.mp4")


def test_a_damaged_frame_in_a_sequence_is_skipped_counted_and_reported(
    frame, models, tmp_path, capsys, caplog
):
    corrupt = tmp_path / "zz_corrupt.png"
    corrupt.write_bytes(b"\x89PNG not really")
    out = tmp_path / "out"
    argv = [str(frame), str(corrupt), "--weights", str(models["preferable"]), "--planner", "grid"]
    assert main([*argv, "--out", str(out)]) == 0
    err = [r.getMessage() for r in caplog.records if "skipped" in r.getMessage()]
    assert len(err) == 1 and "1 of 2 inputs skipped as unreadable" in err[0]
    assert "cannot decode" in err[0] and "zz_corrupt.png" in err[0]
    assert (out / "frame01_plan.png").is_file() and (out / "frame01_plan.json").is_file()
    assert not (out / "summary.csv").exists()
    assert not list(out.glob("zz_corrupt*"))
    assert [p.name for p in out.glob(".*")] == []  # no temporary file, no lock left
    other = tmp_path / "zz_other.jpg"
    other.write_bytes(b"\xff\xd8\xff\xe0 cut")
    capsys.readouterr()
    assert main([str(corrupt), str(other), *argv[2:], "--out", str(out)]) == 2  # nothing read
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("plan-from-image: error: no input could be read: 2 of 2 inputs")


def _info_file(tmp_path, width, height, model_lines=""):
    info = tmp_path / "info.yaml"
    info.write_text(
        f"image_width: {width}\nimage_height: {height}\n"
        "camera_matrix: {rows: 3, cols: 3, data: [200, 0, 158, 0, 190, 99, 0, 0, 1]}\n"
        + model_lines
    )
    return info


def test_fisheye_camera_info_is_recorded_in_the_plan_json(frame, models, tmp_path):
    fisheye = (
        "distortion_model: equidistant\n"
        "distortion_coefficients: {rows: 1, cols: 4, data: [0.05, -0.01, 0.002, 0.0]}\n"
    )
    argv = [str(frame), "--weights", str(models["preferable"]), "--camera",
            str(_info_file(tmp_path, 320, 192, fisheye)), "--height", "1.0", "--pitch", "10",
            "--goal", "5", "0", "--planner", "grid"]  # fmt: skip
    assert main(argv) == 0
    cam = _read(frame.parent)["parameters"]["camera"]
    assert cam["distortion_model"] == "equidistant"
    assert cam["distortion"] == [0.05, -0.01, 0.002, 0.0]


def test_camera_info_of_another_aspect_ratio_exits_2_naming_both_sizes(
    frame, models, tmp_path, capsys
):
    argv = [str(frame), "--weights", str(models["preferable"]), "--camera",
            str(_info_file(tmp_path, 320, 240)), "--height", "1.0", "--goal", "5", "0"]  # fmt: skip
    assert main(argv) == 2
    _one_line_error(capsys, "320x240", f"{W}x{H}")


def test_unknown_distortion_model_exits_2_naming_it(frame, models, tmp_path, capsys):
    model = "distortion_model: kannala_brandt\n"
    argv = [str(frame), "--weights", str(models["preferable"]), "--camera",
            str(_info_file(tmp_path, 320, 192, model)), "--height", "1.0"]  # fmt: skip
    assert main(argv) == 2
    _one_line_error(capsys, "kannala_brandt")


def test_rectified_flag_reads_the_projection_matrix(frame, models, tmp_path):
    extra = (
        "distortion_model: plumb_bob\n"
        "distortion_coefficients: {rows: 1, cols: 5, data: [-0.3, 0.1, 0, 0, 0]}\n"
        "projection_matrix: {rows: 3, cols: 4, data: [180, 0, 161, 0, 0, 182, 97, 0, 0, 0, 1, 0]}\n"
    )
    argv = [str(frame), "--weights", str(models["preferable"]), "--camera",
            str(_info_file(tmp_path, 320, 192, extra)), "--rectified", "--height", "1.0",
            "--goal", "5", "0", "--planner", "grid"]  # fmt: skip
    assert main(argv) == 0
    cam = _read(frame.parent)["parameters"]["camera"]
    assert cam["rectified"] is True and cam["distortion"] == []
    assert cam["K"][0][0] == pytest.approx(90.0)  # P's fx, halved with the image


def test_samples_plan_on_the_cautious_costmap(tmp_path, monkeypatch):
    """Mean P(impossible) 0.3 with spread 0.3: cautious (k = 1) it is lethal, by the mean not."""
    from types import SimpleNamespace

    from sevnav.perception import Segmenter

    class Unsure:
        input_size = (32, 64)

        def predict(self, image, samples=1):
            h, w = image.shape[:2]
            probs = np.empty((3, h, w), np.float32)
            probs[0], probs[1], probs[2] = 0.3, 0.1, 0.6
            std = np.full((3, h, w), 0.3 if samples > 1 else 0.0, np.float32)
            return SimpleNamespace(
                probs=probs, levels=np.full((h, w), 3, np.uint8), std=std if samples > 1 else None
            )

    monkeypatch.setattr(Segmenter, "load", classmethod(lambda cls, path=None, **kw: Unsure()))
    frame = tmp_path / "frame01.png"
    cv2.imwrite(str(frame), np.full((H, W, 3), 90, np.uint8))
    grid = [str(frame), "--planner", "grid"]
    assert main(grid) == 0
    assert _read(tmp_path)["parameters"]["caution"] is None
    assert main([*grid, "--samples", "4"]) == 1  # every cell lethal: no goal
    assert _read(tmp_path)["parameters"]["caution"] == 1.0
    assert main([*grid, "--samples", "4", "--caution", "0"]) == 0  # k = 0: the mean again
    assert _read(tmp_path)["parameters"]["samples"] == 4


def test_bad_caution_exits_2(frame, models, capsys):
    w = [str(frame), "--weights", str(models["preferable"]), "--planner", "grid"]
    for argv, needle in (
        ([*w, "--caution", "1"], "--caution applies with --samples N > 1 only"),
        ([*w, "--samples", "2", "--caution", "-1"], "--caution must be a finite number >= 0"),
        ([*w, "--samples", "2", "--caution", "inf"], "--caution must be a finite number >= 0"),
    ):
        assert main(argv) == 2, argv
        _one_line_error(capsys, needle)


class _GroundBelowRow:
    """Ground (preferable) from row ``r`` down, where ``r`` is the frame's grey value."""

    input_size = (32, 64)

    def predict(self, image, samples=1):
        from types import SimpleNamespace

        h, w = image.shape[:2]
        row = round(float(image.mean()))
        levels = np.ones((h, w), np.uint8)
        levels[row:] = 3
        probs = np.stack([levels == k for k in (1, 2, 3)]).astype(np.float32)
        return SimpleNamespace(probs=probs, levels=levels, std=None)


_LOAD_GROUND_BELOW_ROW = classmethod(lambda cls, path=None, **kw: _GroundBelowRow())


def _expected_pitch(row, h=H, w=W, hfov=60.0, margin=1.5):
    f = (w / 2) / np.tan(np.radians(hfov / 2))
    horizon = row - 0.5 - f * np.tan(np.radians(margin))
    return float(np.degrees(np.arctan2((h - 1) / 2 - horizon, f)))


@pytest.mark.parametrize("row", [30, 70])  # horizon above the centre (looks down), below (up)
def test_pitch_is_estimated_from_the_frame_and_recorded(tmp_path, monkeypatch, row):
    from sevnav.perception import Segmenter

    monkeypatch.setattr(Segmenter, "load", _LOAD_GROUND_BELOW_ROW)
    frame = tmp_path / "frame01.png"
    cv2.imwrite(str(frame), np.full((H, W, 3), row, np.uint8))
    assert main([str(frame), "--planner", "grid", "--goal", "5", "0"]) in (0, 1)
    cam = _read(tmp_path)["parameters"]["camera"]
    assert "estimated" in cam["source"] and cam["pitch_confidence"] == 1.0
    assert cam["pitch_deg"] == pytest.approx(_expected_pitch(row), abs=1e-3)
    assert (cam["pitch_deg"] > 0) == (row < H / 2)
    # the camera used is the recorded one: its optical axis is tilted down by that pitch
    axis_z = np.asarray(cam["base_from_camera"])[2, 2]
    assert np.degrees(np.arcsin(-axis_z)) == pytest.approx(cam["pitch_deg"], abs=1e-3)
    # a given pitch is not estimated
    assert main([str(frame), "--planner", "grid", "--goal", "5", "0", "--pitch", "2"]) in (0, 1)
    cam = _read(tmp_path)["parameters"]["camera"]
    assert cam["source"] == "default from_fov" and cam["pitch_deg"] == 2.0


def test_a_sequence_holds_the_median_of_its_first_five_estimates(tmp_path, monkeypatch):
    from sevnav.perception import Segmenter

    monkeypatch.setattr(Segmenter, "load", _LOAD_GROUND_BELOW_ROW)
    folder = tmp_path / "seq"
    folder.mkdir()
    rows = [50, 56, 44, 52, 48, 20, 75]
    for i, row in enumerate(rows):
        cv2.imwrite(str(folder / f"f{i}.png"), np.full((H, W, 3), row, np.uint8))
    main([str(folder), "--planner", "grid", "--goal", "5", "0", "--out", str(tmp_path / "o")])
    cams = [_read(tmp_path / "o", f"f{i}")["parameters"]["camera"] for i in range(len(rows))]
    pitches = [c["pitch_deg"] for c in cams]
    assert pitches[0] == pytest.approx(_expected_pitch(50), abs=1e-3)
    assert pitches[1] == pytest.approx(np.median([_expected_pitch(r) for r in rows[:2]]), abs=1e-3)
    held = np.median([_expected_pitch(r) for r in rows[:5]])
    assert pitches[4:] == pytest.approx([held] * 3, abs=1e-3)  # frames 6 and 7 do not move it
    assert [c["pitch_held"] for c in cams] == [False] * 4 + [True] * 3


def test_pitch_auto_beside_a_camera_info_uses_its_intrinsics(tmp_path, monkeypatch, capsys):
    from sevnav.perception import Segmenter

    monkeypatch.setattr(Segmenter, "load", _LOAD_GROUND_BELOW_ROW)
    info = tmp_path / "info.yaml"
    info.write_text(
        "image_width: 320\nimage_height: 192\n"
        "camera_matrix: {rows: 3, cols: 3, data: [200, 0, 160, 0, 200, 96, 0, 0, 1]}\n"
    )
    frame = tmp_path / "frame01.png"
    cv2.imwrite(str(frame), np.full((H, W, 3), 30, np.uint8))
    argv = [str(frame), "--camera", str(info), "--pitch", "auto", "--planner", "grid"]
    assert main([*argv, "--goal", "5", "0"]) in (0, 1)
    cam = _read(tmp_path)["parameters"]["camera"]
    assert cam["source"] == f"{info}, pitch estimated from the frame" and cam["height"] == 1.2
    f, cy = 100.0, 47.75  # the camera_info's K at half the size
    horizon = 30 - 0.5 - f * np.tan(np.radians(1.5))
    expected = np.degrees(np.arctan2(cy - horizon, f))
    assert cam["pitch_deg"] == pytest.approx(expected, abs=1e-3)
    # a sevnav camera file holds its mounting: auto is refused; a bad value too
    sevnav_file = CameraModel.from_fov((H, W)).save(tmp_path / "cam.yaml")
    bad = [str(frame), "--camera", str(sevnav_file), "--pitch", "auto"]
    capsys.readouterr()
    assert main(bad) == 2 and "--pitch auto" in capsys.readouterr().err
    assert main([str(frame), "--pitch", "steep"]) == 2
    assert "'auto'" in capsys.readouterr().err


def test_a_second_run_on_one_out_exits_2_naming_the_first(frame, models, tmp_path, capsys):
    import os

    from sevnav.files import lock_folder

    out = tmp_path / "out"
    argv = [str(frame), "--weights", str(models["preferable"]), "--planner", "grid"]
    with lock_folder(out, what="plan-from-image run"):  # another run writes there
        assert main([*argv, "--out", str(out)]) == 2
        assert [p.name for p in out.iterdir()] == [".sevnav.lock"]  # the other run's
    _one_line_error(capsys, f"{out}: in use by another plan-from-image run", str(os.getpid()))
    assert list(out.iterdir()) == []  # its owner took the lock file away
    assert main([*argv, "--out", str(out)]) == 0


def test_bad_input_creates_no_out_folder(frame, tmp_path, capsys):
    out = tmp_path / "out"
    never = ["--weights", str(tmp_path / "never-loaded.pt")]
    assert main([str(frame), *never, "--every", "0", "--out", str(out)]) == 2
    assert main([str(frame), *never, "--out", str(out)]) == 2  # the model file is missing
    assert not out.exists()  # the lock is taken only once everything is checked


def test_a_long_sequence_announces_its_planning_time_up_front(
    frame, models, tmp_path, caplog, monkeypatch
):
    import shutil

    from sevnav.cli import plan_from_image

    monkeypatch.setattr(plan_from_image, "LONG_RUN_S", 0.3)  # 2 frames × 0.2 s ≥ 0.3 s
    (tmp_path / "in").mkdir()
    for name in ("a.png", "b.png"):
        shutil.copy(frame, tmp_path / "in" / name)
    argv = [str(tmp_path / "in"), "--weights", str(models["preferable"]), "--time-limit", "0.2"]
    main([*argv, "--out", str(tmp_path / "a")])
    notes = [r.getMessage() for r in caplog.records if "budget per frame" in r.getMessage()]
    assert len(notes) == 1 and notes[0].startswith("2 frames: at least 0 min with ")
    caplog.clear()
    main([*argv, "--planner", "grid", "--out", str(tmp_path / "b")])  # exact: no budget to spend
    assert not [r for r in caplog.records if "budget per frame" in r.getMessage()]
