"""Every command that runs the model makes the one runtime call, exactly once."""

from __future__ import annotations

import pytest

from sevnav.cli import main as sevnav_main
from sevnav.cli import plan_from_image
from sevnav.perception import runtime


@pytest.fixture
def calls(monkeypatch):
    seen: list[tuple] = []
    monkeypatch.setattr(runtime, "configure_runtime", lambda *a, **k: seen.append((a, k)))
    return seen


_DATA = ["--dataset", "camvid", "--root", "ROOT", "--split", "val"]


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", *_DATA],
        ["predict", *_DATA, "--out", "OUT"],
        [
            "calibrate",
            "--weights",
            "OUT/m.pt",
            "--out",
            "OUT/c.pt",
            "--datasets",
            "camvid:ROOT:val",
        ],
        [
            "benchmark",
            *_DATA,
            "--planners",
            "grid",
            "--perception",
            "model",
            "--episodes",
            "1",
            "--out",
            "OUT",
        ],  # fmt: skip
    ],
)
def test_model_commands_configure_the_runtime_once(argv, calls, tmp_path):
    argv = [a.replace("ROOT", str(tmp_path / "none")).replace("OUT", str(tmp_path / "o"))
            for a in argv]  # fmt: skip
    sevnav_main.main(argv)  # the missing dataset fails the command after the call
    assert len(calls) == 1


def test_commands_without_the_model_leave_the_runtime_alone(calls, tmp_path):
    argv = ["benchmark", *_DATA, "--planners", "grid", "--perception", "oracle", "--episodes", "1",
            "--out", str(tmp_path / "o")]  # fmt: skip
    argv[4] = str(tmp_path / "none")
    sevnav_main.main(argv)
    assert calls == []


def test_plan_from_image_configures_the_runtime_once(calls, tmp_path):
    frame = tmp_path / "corrupt.png"
    frame.write_bytes(b"not a png")
    assert plan_from_image.main([str(frame)]) == 2
    assert len(calls) == 1


def test_benchmark_workers_each_configure_their_share_of_threads(calls):
    from sevnav.cli.benchmark_command import _configured_env

    assert _configured_env(lambda: "env", 1) == "env"
    assert calls == [((1,), {})]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--bogus"], "sevnav: error: "),
        (["nosuch"], "invalid choice: 'nosuch'"),
        (["bag", "--bogus"], "sevnav bag: error: "),
        (["evaluate", "--dataset", "camvid"], "required: --root, --split"),
        (["benchmark", "--episodes", "x"], "sevnav benchmark: error: "),
        (["train", "--bogus", "1"], "sevnav train: error: "),
    ],
)
def test_a_bad_option_is_one_line_naming_it_without_the_usage_block(argv, needle, capsys):
    assert sevnav_main.main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and needle in err[0] and err[0].endswith("--help)")
    assert "usage:" not in err[0]
