import json

import numpy as np
import pytest
from PIL import Image

from sevnav.cli.main import main
from sevnav.sim_env.benchmark import read_rows
from sevnav.sim_env.synthetic import SyntheticFrames

MAPPING = "classes:\n" + "".join(f"  - {{value: {v}, level: {v}}}\n" for v in range(4))


def _folder_dataset(root, frames):
    """Write frames in the 'folder' dataset layout: images/val, labels/val (levels as ids)."""
    (root / "images" / "val").mkdir(parents=True)
    (root / "labels" / "val").mkdir(parents=True)
    (root / "mapping.yaml").write_text(MAPPING)
    for f in frames:
        Image.fromarray(f.image).save(root / "images" / "val" / f"{f.name}.png")
        Image.fromarray(f.levels).save(root / "labels" / "val" / f"{f.name}.png")
    return root


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    # Rendered with the 'synthetic' camera, which is also the 'folder' dataset's default camera.
    frames = SyntheticFrames(3, image_size=(60, 120), seed=20)
    return _folder_dataset(tmp_path_factory.mktemp("data"), frames)


def _args(root, out, *extra, planners="grid", episodes="2"):
    return [
        "benchmark",
        "--dataset",
        "folder",
        "--root",
        str(root),
        "--split",
        "val",
        "--planners",
        planners,
        "--perception",
        "oracle",
        "--episodes",
        episodes,
        "--out",
        str(out),
        "--time-limit",
        "0.1",
        "--no-progress",
        *extra,
    ]


def test_benchmark_writes_rows_summary_and_plots(dataset, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(_args(dataset, out, "--ompl-log")) == 0
    rows = read_rows(out / "episodes.csv")
    assert [(r["episode"], r["planner"]) for r in rows] == [(0, "grid"), (1, "grid")]
    assert all(r["success"] and r["regret"] == 1.0 for r in rows)  # oracle: harness check
    summary = json.loads((out / "summary.json").read_text())
    assert summary["groups"][0]["success_rate"] == 1.0 and summary["no_goal_episodes"] == 0
    for name in ("summary.md", "regret.png", "budget.png", "config.json", "ompl_0.1s.log"):
        assert (out / name).is_file()
    stdout = capsys.readouterr().out
    assert stdout == (out / "summary.md").read_text() and "| grid | 0.1 | 2 |" in stdout


def test_rerun_resumes_and_extends(dataset, tmp_path):
    out = tmp_path / "out"
    assert main(_args(dataset, out, episodes="1")) == 0
    first = read_rows(out / "episodes.csv")
    assert main(_args(dataset, out, episodes="3")) == 0
    rows = read_rows(out / "episodes.csv")
    assert [r["episode"] for r in rows] == [0, 1, 2]
    assert rows[0]["plan_time"] == first[0]["plan_time"]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"planners": "grid,astar"}, "unknown planner 'astar'; valid names: grid"),
        ({"root": "missing"}, "expected the dataset root folder"),
        ({"root": "empty"}, "mapping"),
        ({"root": "camvid_layout"}, "mapping"),
        ({"extra": ("--weights", "nope.pt")}, "weights file not found"),
        ({"extra": ("--samples", "4")}, "--samples 4 needs --perception model"),
        ({"extra": ("--samples", "0")}, "--samples must be >= 1"),
        ({"extra": ("--caution", "2")}, "--caution applies with --samples N > 1 only"),
        ({"episodes": "1000000000"}, "--episodes must be at most 100000, got 1000000000"),
    ],
)
def test_bad_input_exits_2_with_one_line(dataset, tmp_path, capsys, change, message):
    root = dataset
    if "root" in change:
        root = tmp_path / change["root"]
        if change["root"] != "missing":
            root.mkdir()
        if change["root"] == "camvid_layout":
            (root / "val").mkdir()
            (root / "valannot").mkdir()
    args = _args(
        root,
        tmp_path / "out",
        *change.get("extra", ()),
        planners=change.get("planners", "grid"),
        episodes=change.get("episodes", "2"),
    )
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sevnav benchmark: error: ") and message in err[0]


def test_empty_split_exits_2(dataset, tmp_path, capsys):
    root = _folder_dataset(tmp_path / "empty_split", [])
    assert main(_args(root, tmp_path / "out")) == 2
    assert "sevnav benchmark: error:" in capsys.readouterr().err


def test_no_goal_in_any_episode_exits_2_after_reporting(tmp_path, capsys):
    blocked = SyntheticFrames(1, image_size=(60, 120))[0]
    walls = type(blocked)(blocked.image, np.ones_like(blocked.levels), "all_impossible")
    root = _folder_dataset(tmp_path / "blocked", [walls])
    out = tmp_path / "out"
    assert main(_args(root, out)) == 2
    assert "no goal can be sampled" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["no_goal_episodes"] == 2 and summary["no_goal_episode_ids"] == [0, 1]
    assert [r["status"] for r in read_rows(out / "episodes.csv")] == ["no_goal", "no_goal"]


def test_resuming_with_other_settings_exits_2(dataset, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(_args(dataset, out, episodes="1")) == 0
    assert main(_args(dataset, out, "--seed", "3", episodes="1")) == 2
    assert "other settings (seed)" in capsys.readouterr().err


def test_missing_predictions_fail_before_the_run_is_recorded(dataset, tmp_path, capsys):
    out = tmp_path / "out"
    args = _args(dataset, out, "--predictions", str(tmp_path / "none"))
    args[args.index("oracle")] = "cached"
    assert main(args) == 2
    assert "predictions folder not found" in capsys.readouterr().err
    assert not (out / "config.json").exists()


def test_holdout_replays_only_the_training_hold_out(dataset, tmp_path):
    from sevnav.perception import open_dataset
    from sevnav.perception.training.data import holdout_mask

    names = [
        f.name for f in open_dataset("folder", dataset, "val", mapping=dataset / "mapping.yaml")
    ]
    mask = holdout_mask(names, 0.5, salt="folder:val")
    held = {n for n, h in zip(names, mask, strict=True) if h}
    assert 0 < len(held) < len(names)
    out = tmp_path / "out"
    argv = _args(dataset, out, "--holdout", "0.5", episodes="4")
    assert main(argv) == 0
    assert {r["frame"] for r in read_rows(out / "episodes.csv")} == held
    assert json.loads((out / "config.json").read_text())["holdout"] == 0.5
    summary = json.loads((out / "summary.json").read_text())
    assert summary["grid_frames"] == len(held) and summary["far_lethal"] == 0.0  # oracle
    assert summary["near_missed"] in (0.0, None)
    # a resume without the hold-out is another run's settings
    assert main(_args(dataset, out, episodes="4")) == 2


def test_bad_holdout_exits_2(dataset, tmp_path, capsys):
    assert main(_args(dataset, tmp_path / "out", "--holdout", "1.5")) == 2
    assert "--holdout" in capsys.readouterr().err


def test_smooth_is_recorded_in_the_config_and_the_rows(dataset, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(_args(dataset, out, "--smooth")) == 0
    assert json.loads((out / "config.json").read_text())["smooth"] is True
    rows = read_rows(out / "episodes.csv")
    assert all(r["success"] and r["regret"] <= 1.0 for r in rows)  # vs the unsmoothed optimum
    assert all(r["heading_change_per_m"] >= 0.0 for r in rows)
    assert "largest turn [°]" in capsys.readouterr().out
    assert main(_args(dataset, out)) == 2  # the unsmoothed run is another run
    assert "other settings (smooth)" in capsys.readouterr().err


@pytest.mark.slow
def test_model_mode_with_samples(dataset, tmp_path):
    pytest.importorskip("torch")
    out = tmp_path / "out"
    args = _args(dataset, out, "--samples", "2", "--caution", "0.5", episodes="1")
    args[args.index("oracle")] = "model"
    assert main(args) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["samples"] == 2 and config["caution"] == 0.5
    assert len(read_rows(out / "episodes.csv")) == 1


def test_a_second_run_on_a_folder_in_use_exits_2_with_one_line(dataset, tmp_path, capsys):
    import os

    from sevnav.files import lock_folder

    out = tmp_path / "out"
    with lock_folder(out, what="sevnav benchmark run"):  # another run holds the folder
        assert main(_args(dataset, out)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"sevnav benchmark: error: {out}: in use by")
    assert f"(process {os.getpid()})" in err[0]
    assert not (out / "episodes.csv").exists() and not (out / "config.json").exists()
    assert main(_args(dataset, out)) == 0  # free again; the stale lock file does not block


@pytest.mark.parametrize("locale", ["C", "POSIX"])
def test_ascii_locale_writes_utf8_files_and_prints_escapes(dataset, tmp_path, locale):
    import os
    import subprocess
    import sys
    from pathlib import Path

    out = tmp_path / "out"
    env = {**os.environ, "LC_ALL": locale, "LANG": locale, "PYTHONUTF8": "0"}
    env["PYTHONCOERCECLOCALE"] = "0"  # keep the ASCII locale (no C.UTF-8 coercion)
    env.pop("PYTHONIOENCODING", None)
    argv = [sys.executable, "-m", "sevnav.cli.main", *_args(dataset, out, "--ompl-log")]
    repo = Path(__file__).resolve().parents[2]
    proc = subprocess.run(argv, capture_output=True, env=env, cwd=repo)
    assert proc.returncode == 0, proc.stderr.decode("ascii", "replace")
    log = (out / "ompl_0.1s.log").read_bytes().decode("ascii")  # as OMPL's own logs
    assert "J = integral of (length_weight + c) ds" in log
    table = (out / "summary.md").read_text(encoding="utf-8")
    assert "1.000–1.000" in table  # the regret IQR's en dash, in UTF-8
    assert proc.stdout.decode("ascii") == table.replace("–", "\\u2013").replace("°", "\\xb0")


@pytest.mark.parametrize("config", ["[1, 2]", '"a string"', "[" * 100_000 + "]" * 100_000])
def test_a_config_json_that_is_no_object_exits_2_naming_it(dataset, tmp_path, capsys, config):
    out = tmp_path / "out"
    out.mkdir()
    (out / "config.json").write_text(config, encoding="utf-8")
    assert main(_args(dataset, out)) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and f"{out / 'config.json'} is not a sevnav benchmark config" in err[0]
    assert not (out / "episodes.csv").exists()


def test_a_planted_lock_link_is_refused_and_its_target_untouched(dataset, tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n", encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    (out / ".sevnav.lock").symlink_to(victim)
    assert main(_args(dataset, out)) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"sevnav benchmark: error: {out / '.sevnav.lock'}: is a symbolic link; "
                   "sevnav never writes through a link"]  # fmt: skip
    assert victim.read_text(encoding="utf-8") == "precious\n"
    assert sorted(p.name for p in out.iterdir()) == [".sevnav.lock"]
