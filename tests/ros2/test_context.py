"""ROS parameters of the command line's options, and the --ros-args checks (no rclpy needed)."""

import pytest

from sevnav.errors import InputError
from sevnav.ros2.context import _check_ros_args, _coerce, check_topic_name


def test_parameter_values_are_checked_against_the_options_types():
    assert _coerce("pitch_deg", 3, float) == 3.0 and isinstance(_coerce("p", 3, float), float)
    assert _coerce("samples", 4, int) == 4
    assert _coerce("plan", True, bool) is True
    assert _coerce("camera", None, str) is None  # unset
    assert _coerce("unknown_cost", 2, str) == "2"  # a YAML number for a text option
    assert _coerce("unknown_cost", 2.5, str) == "2.5"
    with pytest.raises(InputError, match="time_limit must be a number, got 'abc'"):
        _coerce("time_limit", "abc", float)
    with pytest.raises(InputError, match="samples must be an integer"):
        _coerce("samples", True, int)  # a bool is no count
    with pytest.raises(InputError, match="plan must be true or false"):
        _coerce("plan", 1, bool)
    with pytest.raises(InputError, match="must be finite"):
        _coerce("height_m", float("nan"), float)


def test_ros_args_mistakes_are_named(tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text("sevnav:\n  ros__parameters: {}\n")
    _check_ros_args(["--ros-args", "-p", "a:=1", "--params-file", str(params)])
    _check_ros_args([])
    with pytest.raises(InputError, match="needs NAME:=VALUE, got 'a=1'"):
        _check_ros_args(["--ros-args", "-p", "a=1"])
    with pytest.raises(InputError, match="needs NAME:=VALUE, got None"):
        _check_ros_args(["--ros-args", "-p"])
    with pytest.raises(FileNotFoundError, match="missing.yaml"):
        _check_ros_args(["--ros-args", "--params-file", str(tmp_path / "missing.yaml")])


def test_topic_names_are_checked_by_rclpy_s_rules():
    pytest.importorskip("rclpy", reason="the ros2 extra is not installed")
    check_topic_name("--odom-topic", "/robot/odom")
    check_topic_name("--odom-topic", "")  # not given
    check_topic_name("--goal-topic", None)
    with pytest.raises(InputError, match=r"--odom-topic: '/bad name' is not a valid ROS topic"):
        check_topic_name("--odom-topic", "/bad name")
    with pytest.raises(InputError, match="must not start with a number"):
        check_topic_name("--goal-topic", "9goal")
