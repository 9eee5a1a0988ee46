import errno

import pytest

from sevnav.cli.errors import (
    EXIT_BAD_INPUT,
    EXIT_INTERNAL,
    EXIT_NO_RESULT,
    EXIT_OK,
    error_line,
    run_guarded,
)
from sevnav.errors import InputError


def _raise(exc):
    def fn():
        raise exc

    return fn


@pytest.mark.parametrize("code", [EXIT_OK, EXIT_NO_RESULT])
def test_the_commands_own_code_passes_through(code, capsys):
    assert run_guarded("prog", lambda: code) == code
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize(
    ("exc", "expected"),
    [
        (InputError("--seed must be >= 0,\n  got -1"), "--seed must be >= 0, got -1"),
        (ValueError("plain value error"), "plain value error"),
        (KeyError("unknown dataset 'x'"), "unknown dataset 'x'"),
        (
            OSError(errno.ENOSPC, "No space left on device", "/out/a.json"),
            "/out/a.json: No space left on device",
        ),
        (FileExistsError(errno.EEXIST, "File exists", "frame.png"), "frame.png: File exists"),
        (PermissionError(errno.EACCES, "Permission denied", "/root/x"), "/root/x: Permission"),
        (FileNotFoundError("model file not found: m.pt"), "model file not found: m.pt"),
        (OverflowError("cannot convert float infinity to integer"), "float infinity"),
        (MemoryError(), "out of memory"),
    ],
)
def test_bad_input_and_failing_environment_exit_2_with_one_line(exc, expected, capsys):
    assert run_guarded("prog", _raise(exc)) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("prog: error: ")
    assert expected in err[0]


def test_os_error_with_two_paths_names_both():
    exc = OSError(errno.EXDEV, "Invalid cross-device link", "/a/tmp", None, "/b/out")
    assert error_line(exc) == "/a/tmp -> /b/out: Invalid cross-device link"


@pytest.mark.parametrize(
    "exc", [RuntimeError("boom"), TypeError("bad\nargument"), FloatingPointError("nan")]
)
def test_internal_error_exits_3_with_one_line_and_a_hint(exc, capsys):
    assert run_guarded("prog", _raise(exc)) == EXIT_INTERNAL
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("prog: internal error (a bug): ")
    assert type(exc).__name__ in err[0] and "-v" in err[0]
    assert "Traceback" not in err[0]


def test_internal_error_with_verbose_prints_the_traceback(capsys):
    assert run_guarded("prog", _raise(RuntimeError("boom")), verbose=True) == EXIT_INTERNAL
    err = capsys.readouterr().err
    assert err.splitlines()[0] == "prog: internal error (a bug): RuntimeError: boom"
    assert "Traceback (most recent call last)" in err and "raise exc" in err


def test_bad_input_with_verbose_stays_one_line(capsys):
    assert run_guarded("prog", _raise(InputError("bad")), verbose=True) == EXIT_BAD_INPUT
    assert capsys.readouterr().err == "prog: error: bad\n"


def test_setup_logging_quiets_opencv_unless_verbose():
    import logging

    cv2 = pytest.importorskip("cv2")
    from sevnav.cli.errors import setup_logging

    levels = cv2.utils.logging
    before = levels.getLogLevel()
    try:
        setup_logging(False)
        assert levels.getLogLevel() == levels.LOG_LEVEL_ERROR
        setup_logging()  # a subcommand's own call keeps the command line's choice
        assert levels.getLogLevel() == levels.LOG_LEVEL_ERROR
        assert not logging.getLogger("sevnav.planning").isEnabledFor(logging.DEBUG)
        setup_logging(True)
        assert levels.getLogLevel() == levels.LOG_LEVEL_WARNING  # INFO would go to stdout
        setup_logging()
        assert levels.getLogLevel() == levels.LOG_LEVEL_WARNING
        assert logging.getLogger("sevnav.planning").isEnabledFor(logging.DEBUG)
        assert not logging.getLogger("PIL").isEnabledFor(logging.DEBUG)  # ours only
    finally:
        setup_logging(False)
        levels.setLogLevel(before)


def test_ctrl_c_exits_130(capsys):
    assert run_guarded("prog", _raise(KeyboardInterrupt())) == 130
    assert capsys.readouterr().err == "prog: interrupted\n"


# -- end to end: the commands' exit codes ------------------------------------------------------

H, W = 96, 160


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    torch = pytest.importorskip("torch")
    from sevnav.perception.checkpoint import save_model
    from sevnav.perception.model import build_segnet

    torch.manual_seed(0)
    model = build_segnet(width=0.125)
    with torch.no_grad():
        model.classifier.weight.zero_()
        model.classifier.bias.copy_(torch.tensor([-2.0, 0.0, 2.0]))  # preferable everywhere
    return save_model(tmp_path_factory.mktemp("model") / "m.pt", model, input_size=(32, 64))


@pytest.fixture
def frame(tmp_path):
    cv2 = pytest.importorskip("cv2")
    import numpy as np

    path = tmp_path / "in" / "frame01.png"
    path.parent.mkdir()
    cv2.imwrite(str(path), np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8))
    return path


def _plan(frame, model_file, out, *extra):
    pytest.importorskip("ompl")
    from sevnav.cli.plan_from_image import main

    argv = [str(frame), "--weights", str(model_file), "--goal", "8", "1.5", "--out", str(out)]
    return main([*argv, "--planner", "grid", *extra])


def _errors(capsys):
    err = capsys.readouterr().err.splitlines()
    return [line for line in err if not line.startswith(("INFO", "DEBUG", "WARNING"))]


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--seed", "-1"], "--seed must be an integer in [0, 18446744073709551615], got -1"),
        (["--time-limit", "1e9"], "--time-limit must be a positive number of seconds, at most 60"),
        (["--time-limit", "inf"], "at most 60"),
    ],
)
def test_plan_from_image_bad_options_exit_2(frame, model_file, tmp_path, capsys, extra, needle):
    assert _plan(frame, model_file, tmp_path / "out", *extra) == 2
    err = _errors(capsys)
    assert len(err) == 1 and err[0].startswith("plan-from-image: error: ") and needle in err[0]


def test_the_ompl_seed_is_validated_before_ompl_sees_it(frame, model_file, tmp_path, capsys):
    rc = _plan(frame, model_file, tmp_path / "out", "--planner", "rrtconnect", "--seed", "-1")
    assert rc == 2 and "Traceback" not in capsys.readouterr().err


def test_an_infinite_image_size_in_a_camera_file_exits_2_naming_it(
    frame, model_file, tmp_path, capsys
):
    camera = tmp_path / "cam.yaml"
    camera.write_text(
        "image_size: [.inf, 640]\nintrinsics: {fx: 400, fy: 400, cx: 320, cy: 180}\n"
        "mounting: {height: 1.2, pitch_deg: 5}\n",
        encoding="utf-8",
    )
    assert _plan(frame, model_file, tmp_path / "out", "--camera", str(camera)) == 2
    err = _errors(capsys)
    assert len(err) == 1 and str(camera) in err[0] and "OverflowError" in err[0]


def test_a_frame_too_large_to_decode_exits_2_at_once(model_file, tmp_path, capsys):
    import struct
    import zlib

    def chunk(kind, data):
        crc = struct.pack(">I", zlib.crc32(kind + data))
        return struct.pack(">I", len(data)) + kind + data + crc

    ihdr = struct.pack(">IIBBBBB", 20000, 20000, 8, 2, 0, 0, 0)  # 20000 × 20000 RGB, 8 bit
    big = tmp_path / "big.png"
    big.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b""))
    assert _plan(big, model_file, tmp_path / "out") == 2
    err = _errors(capsys)
    assert len(err) == 1 and "20000x20000 px (400 MP)" in err[0] and "up to 100 MP" in err[0]


def test_a_full_disk_exits_2_and_leaves_no_temporary_or_empty_file(
    frame, model_file, tmp_path, capsys, monkeypatch
):
    import os

    def full_disk(src, dst):
        raise OSError(errno.ENOSPC, "No space left on device", str(dst))

    monkeypatch.setattr(os, "replace", full_disk)
    out = tmp_path / "out"
    assert _plan(frame, model_file, out) == 2
    err = _errors(capsys)
    assert len(err) == 1 and err[0].endswith("frame01_plan.png: No space left on device")
    assert sorted(p.name for p in out.iterdir()) == []  # nothing, not even --out's lock


def test_a_full_disk_during_the_write_names_the_output(
    frame, model_file, tmp_path, capsys, monkeypatch
):
    from sevnav import files

    class FullDisk:
        def __init__(self, path, mode, **kwargs):
            self._f = open(path, mode, **kwargs)  # noqa: SIM115

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self._f.close()

    monkeypatch.setattr(files, "open", FullDisk, raising=False)
    out = tmp_path / "out"
    assert _plan(frame, model_file, out) == 2
    err = _errors(capsys)
    assert err == [f"plan-from-image: error: {out / 'frame01_plan.png'}: No space left on device"]
    assert sorted(p.name for p in out.iterdir()) == []  # nothing, not even --out's lock


def test_an_internal_error_exits_3_and_shows_the_traceback_with_v(
    frame, model_file, tmp_path, capsys, monkeypatch
):
    from sevnav.cli import viz

    def broken(*args, **kwargs):
        raise RuntimeError("drawing failed")

    monkeypatch.setattr(viz, "draw_plan", broken)
    assert _plan(frame, model_file, tmp_path / "out") == 3
    err = _errors(capsys)
    assert err == [
        "plan-from-image: internal error (a bug): RuntimeError: drawing failed "
        "(run with -v for the traceback)"
    ]
    assert _plan(frame, model_file, tmp_path / "out", "-v") == 3
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "in broken" in err


def test_sevnav_v_shows_an_internal_errors_traceback(monkeypatch, capsys):
    from types import SimpleNamespace

    from sevnav.cli import main as sevnav_main

    def run(args):
        raise ZeroDivisionError("bug")

    fake = SimpleNamespace(add_arguments=lambda parser: None, run=run)
    monkeypatch.setattr(sevnav_main, "_load", lambda name: fake)
    assert sevnav_main.main(["predict"]) == 3
    assert "(run with -v for the traceback)" in capsys.readouterr().err
    assert sevnav_main.main(["predict", "-v"]) == 3
    err = capsys.readouterr().err
    assert err.startswith("sevnav predict: internal error (a bug): ZeroDivisionError: bug\n")
    assert "Traceback (most recent call last)" in err


# -- one line per bad input: argparse, held log records, warnings, SIGTERM ----------------------


def test_a_bad_option_is_one_line_without_the_usage_block(capsys):
    from sevnav.cli.errors import OneLineParser

    parser = OneLineParser(prog="prog")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("run").add_argument("--n", type=int, required=True)
    with pytest.raises(SystemExit) as info:
        parser.parse_args(["run", "--n", "x"])
    assert info.value.code == EXIT_BAD_INPUT
    assert capsys.readouterr().err.splitlines() == [
        "prog run: error: argument --n: invalid int value: 'x' (see prog run --help)"
    ]


@pytest.fixture
def held_log(monkeypatch):
    """The command line's log handler on a root logger without pytest's handlers."""
    import logging

    from sevnav.cli import errors

    root = logging.getLogger()
    monkeypatch.setattr(root, "handlers", [])
    logging.captureWarnings(False)  # pytest restores showwarning after each test
    errors.setup_logging(False)
    assert root.handlers == [errors._handler]
    yield logging.getLogger("sevnav.test")
    errors.setup_logging(False)
    errors._handler.let_go(keep=False)
    logging.captureWarnings(False)


def test_log_records_before_a_bad_input_error_are_dropped(held_log, capsys):
    def fn():
        held_log.info("camera frame: cam")
        held_log.warning("odometry ends early")
        raise InputError("frame 3: cannot decode in.bag")

    assert run_guarded("prog", fn) == EXIT_BAD_INPUT
    assert capsys.readouterr().err == "prog: error: frame 3: cannot decode in.bag\n"


def test_log_records_of_a_run_that_ends_are_written_in_order(held_log, capsys):
    def fn():
        held_log.info("first")
        held_log.warning("second")
        return EXIT_NO_RESULT

    assert run_guarded("prog", fn) == EXIT_NO_RESULT
    assert capsys.readouterr().err.splitlines() == [
        "INFO sevnav.test: first",
        "WARNING sevnav.test: second",
    ]


def test_log_records_of_a_long_run_are_written_as_it_goes(held_log, capsys, monkeypatch):
    from sevnav.cli import errors

    monkeypatch.setattr(errors, "HOLD_S", 0.0)

    def fn():
        held_log.info("setup done")
        assert capsys.readouterr().err == "INFO sevnav.test: setup done\n"
        raise InputError("frame 900: bad")

    assert run_guarded("prog", fn) == EXIT_BAD_INPUT
    assert capsys.readouterr().err == "prog: error: frame 900: bad\n"


def test_verbose_writes_log_records_at_once_and_shows_library_warnings(held_log, capsys):
    import warnings

    from sevnav.cli import errors

    def fn(shown):
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            warnings.warn("invalid value encountered in divide", RuntimeWarning, stacklevel=1)
        held_log.debug("detail")
        err = capsys.readouterr().err
        assert ("invalid value encountered" in err) == shown and ("detail" in err) == shown
        raise InputError("bad")

    errors.setup_logging(False)
    assert run_guarded("prog", lambda: fn(False)) == EXIT_BAD_INPUT  # silenced without -v
    assert capsys.readouterr().err == "prog: error: bad\n"
    errors.setup_logging(True)
    assert run_guarded("prog", lambda: fn(True), verbose=True) == EXIT_BAD_INPUT


def test_sigterm_runs_the_cleanups_and_exits_143(capsys):
    import os
    import signal
    import time

    from sevnav.cli.errors import EXIT_TERMINATED

    cleaned = []

    def fn():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # the handler raises here, at once
            return EXIT_OK
        finally:
            cleaned.append(True)

    before = signal.getsignal(signal.SIGTERM)
    assert run_guarded("prog", fn) == EXIT_TERMINATED == 143
    assert cleaned == [True]
    assert capsys.readouterr().err == "prog: terminated\n"
    assert signal.getsignal(signal.SIGTERM) == before


def test_sigterm_in_a_forked_child_ends_it_as_usual():
    import os
    import signal
    import time
    import warnings

    def fn():
        with warnings.catch_warnings():  # Python >= 3.12 warns of fork() beside threads
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
        if pid == 0:  # a data-loader worker, say: inherits the handler
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(5)
            finally:
                os._exit(7)  # reached only if SIGTERM raised in the child
        _, status = os.waitpid(pid, 0)
        return 0 if os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGTERM else 1

    assert run_guarded("prog", fn) == EXIT_OK
