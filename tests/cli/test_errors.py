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


def test_ctrl_c_exits_130(capsys):
    assert run_guarded("prog", _raise(KeyboardInterrupt())) == 130
    assert capsys.readouterr().err == "prog: interrupted\n"
