"""What C libraries write on file descriptor 2 is caught for the block, then restored."""

import logging
import os

import pytest

from sevnav.perception.native_output import native_messages


def test_lines_written_on_fd_2_are_caught_and_logged_not_printed(capfd, caplog):
    caplog.set_level(logging.DEBUG, logger="sevnav.perception.native_output")
    with native_messages("decoding x.jpg") as lines:
        os.write(2, b"Corrupt JPEG data: 3 extraneous bytes\n\n  libpng warning: iCCP  \n")
    assert lines == ["Corrupt JPEG data: 3 extraneous bytes", "libpng warning: iCCP"]
    assert capfd.readouterr().err == ""
    assert [r.getMessage() for r in caplog.records] == [
        "decoding x.jpg: Corrupt JPEG data: 3 extraneous bytes",
        "decoding x.jpg: libpng warning: iCCP",
    ]
    os.write(2, b"after\n")  # standard error is back
    assert capfd.readouterr().err == "after\n"


def test_stderr_is_restored_after_an_error_and_blocks_nest(capfd):
    with pytest.raises(RuntimeError), native_messages() as lines:
        os.write(2, b"before the error\n")
        raise RuntimeError("in the block")
    assert lines == ["before the error"]
    with native_messages() as outer:
        os.write(2, b"outer\n")
        with native_messages() as inner:
            os.write(2, b"inner\n")
    assert (outer, inner) == (["outer"], ["inner"])
    os.write(2, b"restored\n")
    assert capfd.readouterr().err == "restored\n"
