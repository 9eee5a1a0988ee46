"""Our log messages are ASCII everywhere, and so are the errors a plan reports.

Under ``LC_ALL=C PYTHONUTF8=0`` Python's streams are ASCII: a log record with "×" or "∫" sent to
stdout or to a file opened in the locale's encoding fails ("--- Logging error ---"), and an
error on stderr comes out escaped. OMPL's own messages are ASCII; ours must be too.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "sevnav"
LOG_METHODS = {"debug", "info", "warning", "error", "exception", "critical", "log"}

# Where exception messages are checked too: what planning and the costmap report.
ERROR_PARTS = ("costmap", "planning", "pipeline.py", "stream.py", "rosbag/mounting.py")


def _strings(node: ast.AST) -> list[ast.Constant]:
    return [n for n in ast.walk(node) if isinstance(n, ast.Constant) and isinstance(n.value, str)]


def _non_ascii(path: Path, *, errors: bool) -> list[str]:
    """``file:line: string`` of each non-ASCII string logged (or, with ``errors``, raised)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        call = isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
        logged = call and node.func.attr in LOG_METHODS  # type: ignore[union-attr]
        raised = errors and isinstance(node, ast.Raise) and node.exc is not None
        if logged or raised:
            found += [
                f"{path.name}:{s.lineno}: {s.value!r}"
                for s in _strings(node)
                if not s.value.isascii()
            ]
    return found


def test_log_messages_are_ascii():
    found = [f for p in sorted(PACKAGE.rglob("*.py")) for f in _non_ascii(p, errors=False)]
    assert found == []


@pytest.mark.parametrize("part", ERROR_PARTS)
def test_errors_of_planning_and_the_costmap_are_ascii(part):
    root = PACKAGE / part
    paths = sorted(root.rglob("*.py")) if root.is_dir() else [root]
    found = [f for p in paths for f in _non_ascii(p, errors=True)]
    assert found == []


def test_the_check_sees_non_ascii_messages(tmp_path):
    path = tmp_path / "planted.py"
    path.write_text(
        "import logging\n"
        'logging.getLogger(__name__).info("J = \\u222b c ds, %d", 1)\n'
        'raise ValueError(f"{2}\\u00d7{3} px")\n'
        'print("\\u2208 is fine in other strings")\n',
        encoding="utf-8",
    )
    assert _non_ascii(path, errors=False) == ["planted.py:2: 'J = \u222b c ds, %d'"]
    assert len(_non_ascii(path, errors=True)) == 2
