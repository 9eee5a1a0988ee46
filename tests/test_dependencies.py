"""The dependency direction of DESIGN.md, and what importing each part pulls in."""

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "sevnav"

# part → parts of ours it may import (the CLI is the composition root: anything). The levels
# module is the one thing costmap and perception share; the pipeline sits above perception,
# costmap and planning and below the CLI and the replay environment; the stream (frames in
# sequence: perception ahead, plan, fuse) above the pipeline, for the bag command and the live
# node. The executors (local processes, Ray) run chunks of anyone's work and import nothing of
# ours but the shared modules.
ALLOWED = {
    "executors": set(),
    "costmap": {"levels"},
    "perception": {"levels"},
    "planning": {"costmap", "levels"},
    "pipeline": {"costmap", "levels", "perception", "planning"},
    "stream": {"costmap", "levels", "pipeline", "planning"},
    "sim_env": {"costmap", "executors", "levels", "perception", "pipeline", "planning"},
    "rosbag": {"costmap", "levels", "perception"},
    "ros2": {"costmap", "levels", "pipeline", "planning", "rosbag", "stream"},
}

# modules of ours that every component may import: each imports nothing of ours
SHARED = {"levels", "errors", "files"}  # the levels module, the input-error type, atomic writes

# What sim_env may import from perception at module level: the torch-free dataset readers
# (``test_light_imports`` checks ``from sevnav.perception import open_dataset``); the
# Segmenter (torch) only inside functions, or for type checking.
SIM_ENV_EAGER = ("sevnav.perception.datasets",)
SIM_ENV_EAGER_NAMES = {"Frame", "open_dataset"}  # of sevnav.perception itself


def _files(package: Path, part: str) -> list[Path]:
    folder = package / part
    return sorted(folder.rglob("*.py")) if folder.is_dir() else [package / f"{part}.py"]


def _module_name(package: Path, path: Path) -> list[str]:
    """``["sevnav", "costmap", "inflation"]`` of ``sevnav/costmap/inflation.py``."""
    parts = [package.name, *path.relative_to(package).with_suffix("").parts]
    return parts[:-1] if parts[-1] == "__init__" else parts


def _absolute(package: Path, path: Path, node: ast.ImportFrom) -> str:
    """The absolute module of a ``from ... import`` (relative ones resolved against ``path``)."""
    if node.level == 0:
        return node.module or ""
    here = _module_name(package, path)
    is_package = path.name == "__init__.py"
    base = here[: len(here) - node.level + (1 if is_package else 0)]
    return ".".join(base + ([node.module] if node.module else []))


def _type_checking(node: ast.AST) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
    )


def _imports(package: Path, path: Path) -> list[tuple[str, bool]]:
    """``(imported name, at module level)`` of every import of ours in a file.

    A name is the module, and for ``from m import a`` also ``m.a``. Module level means it runs
    on import: not inside a function, and not under ``if TYPE_CHECKING:``.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found: list[tuple[str, bool]] = []

    def visit(node: ast.AST, eager: bool) -> None:
        for child in ast.iter_child_nodes(node):
            lazy = isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
            child_eager = eager and not lazy and not _type_checking(child)
            if isinstance(child, ast.Import):
                found.extend((alias.name, eager) for alias in child.names)
            elif isinstance(child, ast.ImportFrom):
                module = _absolute(package, path, child)
                found.append((module, eager))
                found.extend((f"{module}.{a.name}", eager) for a in child.names)
            visit(child, child_eager)

    visit(tree, True)
    return [(name, eager) for name, eager in found if name.split(".")[0] == package.name]


def violations(package: Path) -> list[str]:
    """Every import of ``package`` against the rules above, one line each."""
    out = []
    for component in sorted(ALLOWED):
        for path in _files(package, component):
            where = path.relative_to(package.parent)
            for name, eager in _imports(package, path):
                parts = name.split(".")
                if len(parts) < 2:
                    continue
                target = parts[1]
                if target == component or target in SHARED:
                    continue
                if target not in ALLOWED[component]:
                    out.append(f"{where} imports {name}")
                elif component == "rosbag" and target == "perception":
                    if not name.startswith("sevnav.perception.image_files"):  # the decode rule
                        out.append(f"{where} imports {name} (rosbag may import image_files only)")
                elif component == "sim_env" and target == "perception" and eager:
                    torch_free = name.startswith(SIM_ENV_EAGER) or name in {
                        "sevnav.perception",
                        *(f"sevnav.perception.{n}" for n in SIM_ENV_EAGER_NAMES),
                    }
                    if not torch_free:
                        out.append(f"{where} imports {name} at module level (the Segmenter lazily)")
    return out


def test_every_part_is_checked():
    parts = {
        p.stem for p in PACKAGE.iterdir() if p.suffix == ".py" or (p / "__init__.py").is_file()
    }
    assert parts - {"__init__", "cli"} == set(ALLOWED) | SHARED


def test_dependency_direction():
    assert all(_files(PACKAGE, part) for part in ALLOWED)
    assert violations(PACKAGE) == []


def _copy(tmp_path: Path) -> Path:
    """A copy of the package's Python files (what the check reads)."""

    def not_python(folder: str, names: list[str]) -> set[str]:
        return {n for n in names if not n.endswith(".py") and not (Path(folder) / n).is_dir()}

    copy = tmp_path / "sevnav"
    shutil.copytree(PACKAGE, copy, ignore=not_python)
    return copy


@pytest.mark.parametrize(
    ("file", "planted", "caught"),
    [
        ("costmap/inflation.py", "from ..planning import plan", "sevnav.planning.plan"),
        ("costmap/__init__.py", "from ..planning import plan", "sevnav.planning.plan"),
        ("costmap/grid.py", "from .. import pipeline", "sevnav.pipeline"),
        ("planning/cost.py", "from ..perception.segmenter import Segmenter", "sevnav.perception"),
        ("rosbag/messages.py", "import sevnav.stream", "sevnav.stream"),
        ("stream.py", "from .rosbag import messages", "sevnav.rosbag"),
        ("sim_env/scene.py", "from ..perception import Segmenter", "at module level"),
        ("sim_env/scene.py", "from sevnav.perception.segmenter import Segmenter", "module level"),
    ],
)
def test_a_planted_import_is_caught(tmp_path, file, planted, caught):
    copy = _copy(tmp_path)
    assert violations(copy) == []
    target = copy / file
    target.write_text(target.read_text(encoding="utf-8") + f"\n{planted}\n", encoding="utf-8")
    found = violations(copy)
    assert len(found) >= 1 and all(f.startswith(f"sevnav/{file} imports ") for f in found)
    assert any(caught in f for f in found), found


LAZY_AND_TYPING = """

if TYPE_CHECKING:
    from sevnav.perception import Segmenter


def _load():
    from ..perception.segmenter import Segmenter

    return Segmenter


from ..perception.datasets import Frame as _F
from sevnav.perception import open_dataset as _o
"""


def test_lazy_and_type_checking_imports_of_the_segmenter_are_allowed(tmp_path):
    copy = _copy(tmp_path)
    target = copy / "sim_env" / "scene.py"
    target.write_text(target.read_text(encoding="utf-8") + LAZY_AND_TYPING, encoding="utf-8")
    assert violations(copy) == []


@pytest.mark.parametrize("module", sorted(SHARED))
def test_shared_modules_import_nothing_of_ours(module):
    path = PACKAGE / f"{module}.py"
    if not path.is_file():
        pytest.skip(f"sevnav/{module}.py does not exist on this branch")
    assert _imports(PACKAGE, path) == []


def _modules_after(statement: str) -> set[str]:
    code = f"import sys; {statement}; print(','.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return {m.split(".")[0] for m in out.stdout.strip().split(",")}


@pytest.mark.parametrize(
    ("statement", "forbidden"),
    [
        ("import sevnav", {"torch", "ompl", "gymnasium", "cv2"}),
        ("import sevnav.costmap", {"torch", "ompl", "gymnasium"}),
        ("import sevnav.planning", {"torch", "gymnasium"}),
        ("from sevnav.perception import open_dataset", {"torch", "ompl", "gymnasium"}),
        ("import sevnav.rosbag", {"torch", "ompl", "gymnasium", "rosbags"}),
        ("import sevnav.rosbag.setup", {"torch", "ompl", "gymnasium", "rosbags"}),
        ("import sevnav.levels", {"torch", "ompl", "gymnasium", "cv2", "scipy"}),
        ("from sevnav import plan_from_frame", {"torch", "ompl", "gymnasium"}),
        ("import sevnav.stream", {"torch", "gymnasium", "rosbags"}),
        ("import sevnav.sim_env", {"torch"}),
        ("import sevnav.ros2", {"torch", "ompl", "rclpy", "rosbags"}),
        ("import sevnav.ros2.frames", {"torch", "rclpy", "rosbags"}),
        ("import sevnav.cli.ros2_command", {"torch", "rclpy", "rosbags"}),
    ],
)
def test_light_imports(statement, forbidden):
    loaded = _modules_after(statement)
    assert not (loaded & forbidden), f"{statement!r} imported {sorted(loaded & forbidden)}"


def test_importing_sevnav_imports_no_subpackage():
    code = "import sys, sevnav; print(','.join(m for m in sys.modules if m.startswith('sevnav.')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_every_command_line_module_is_at_most_300_lines():
    """The CLI composes the library; work that grows a command module belongs in the library."""
    paths = _files(PACKAGE, "cli")
    sizes = {p.name: len(p.read_text(encoding="utf-8").splitlines()) for p in paths}
    assert sizes and not {name: n for name, n in sizes.items() if n > 300}
