import logging

import pytest

pytest.importorskip("ompl")

from ompl import util as ou  # noqa: E402

from sevnav.planning.ompl_messages import ompl_messages, parse_messages  # noqa: E402

LOG = logging.getLogger("sevnav.planning.test_ompl_messages")


def test_parse_joins_continuation_lines_and_keeps_the_kind():
    text = "Debug:   a\nWarning: b\n  more\nError:   c\n         at line 79 in x.cpp\n"
    assert parse_messages(text) == [
        ("Debug", "a"),
        ("Warning", "b (more)"),
        ("Error", "c (at line 79 in x.cpp)"),
    ]
    assert parse_messages("") == []


def _emit_error():
    """Seeding OMPL's generator after it was used makes OMPL log an error itself."""
    ou.RNG().uniform01()
    ou.RNG.setSeed(7)


def test_quiet_errors_become_warnings_and_nothing_is_printed(capfd, caplog):
    caplog.set_level(logging.INFO, logger=LOG.name)
    level = ou.getLogLevel()
    capfd.readouterr()
    with ompl_messages(LOG):
        _emit_error()
    assert capfd.readouterr() == ("", "")
    warnings = [r for r in caplog.records if r.name == LOG.name]
    assert [r.levelno for r in warnings] == [logging.WARNING]
    assert warnings[0].getMessage().startswith("OMPL Error: Random number generation")
    assert ou.getLogLevel() == level


def test_the_previous_state_is_restored_when_the_block_raises(capfd, caplog):
    caplog.set_level(logging.DEBUG, logger=LOG.name)
    level = ou.getLogLevel()
    with pytest.raises(RuntimeError, match="inside"):
        with ompl_messages(LOG):
            _emit_error()
            raise RuntimeError("inside")
    assert ou.getLogLevel() == level
    assert [r.levelno for r in caplog.records if r.name == LOG.name] == [logging.DEBUG]
    capfd.readouterr()
    ou.setLogLevel(ou.LOG_NONE)  # the default handler is back: silenced here, it would print
    _emit_error()
    ou.setLogLevel(level)
    assert capfd.readouterr() == ("", "")
