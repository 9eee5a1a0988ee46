"""``sevnav ros2``'s command line: the missing extra, the options as ROS parameters."""

import argparse
import importlib.util

import pytest

from sevnav.cli import ros2_command
from sevnav.cli.main import main


def test_without_the_extra_exit_2_names_the_pip_command(monkeypatch, capsys):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "rclpy" else real(name, *a)
    )
    assert main(["ros2", "run", "--height", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert 'pip install -e ".[ros2]"' in err[0] and "rclpy" in err[0]


def _run_parser():
    parser = argparse.ArgumentParser()
    ros2_command.add_arguments(parser)
    return parser


def test_ros_args_are_kept_for_rclpy():
    args = _run_parser().parse_args(
        ["run", "--height", "1.5", "--ros-args", "-p", "pitch_deg:=3", "--params-file", "f.yaml"]
    )
    assert args.height == 1.5
    assert args.ros_args == ["-p", "pitch_deg:=3", "--params-file", "f.yaml"]


def test_every_option_is_a_parameter_with_its_type():
    parser = _run_parser()
    args = parser.parse_args(["run", "--height", "1.5", "--plan", "--samples", "4"])
    defaults, kinds, _ = ros2_command._parameters(args._parsers["run"], args)
    assert defaults["height_m"] == 1.5 and kinds["height_m"] is float
    assert defaults["pitch_deg"] is None and kinds["pitch_deg"] is float
    assert defaults["plan"] is True and kinds["plan"] is bool
    assert defaults["samples"] == 4 and kinds["samples"] is int
    assert defaults["image_topic"] == "/camera/image_raw" and kinds["image_topic"] is str
    assert "ros_args" not in defaults and "help" not in defaults
    options = {a.dest for a in args._parsers["run"]._actions} - {"help", "ros_args", "verbose"}
    names = {ros2_command.PARAMETER_NAMES.get(d, d) for d in options}
    assert names == set(defaults)


def test_parameter_values_go_back_into_the_options(tmp_path):
    parser = _run_parser()
    args = parser.parse_args(["run", "--height", "1.5"])
    defaults, kinds, _ = ros2_command._parameters(args._parsers["run"], args)
    values = {**defaults, "pitch_deg": 3.0, "weights": str(tmp_path / "m.pt"), "camera": ""}
    ros2_command._apply(args, values)
    assert args.pitch == 3.0 and args.weights == tmp_path / "m.pt" and args.camera is None


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["ros2", "play", "missing.mcap"], "not found"),
        (["ros2", "play", "x.mcap", "--rate", "0"], "--rate must be > 0"),
    ],
)
def test_player_bad_input_exit_2(argv, message, capsys):
    pytest.importorskip("rclpy", reason="rclpy absent: the ros2 extra is not installed")
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
