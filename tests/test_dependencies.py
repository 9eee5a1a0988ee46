"""The dependency direction of DESIGN.md, and what importing each part pulls in."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "sevnav"

# part → parts of ours it may import (the CLI is the composition root: anything). The levels
# module is the one thing costmap and perception share; the pipeline sits above perception,
# costmap and planning and below the CLI and the replay environment.
ALLOWED = {
    "costmap": {"levels"},
    "perception": {"levels"},
    "planning": {"costmap", "levels"},
    "pipeline": {"costmap", "levels", "perception", "planning"},
    "sim_env": {"costmap", "levels", "perception", "pipeline", "planning"},
    "rosbag": {"costmap", "levels", "perception"},
}

# modules of ours that every component may import: each imports nothing of ours
SHARED = {"levels", "errors", "files"}  # the levels module, the input-error type, atomic writes


def _files(part: str) -> list[Path]:
    folder = PACKAGE / part
    return sorted(folder.rglob("*.py")) if folder.is_dir() else [PACKAGE / f"{part}.py"]


def _imported_components(path: Path) -> set[tuple[str, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] == "sevnav" and len(parts) > 1:
                found.add((parts[1], name))
    return found


def test_every_part_is_checked():
    parts = {
        p.stem for p in PACKAGE.iterdir() if p.suffix == ".py" or (p / "__init__.py").is_file()
    }
    assert parts - {"__init__", "cli"} == set(ALLOWED) | SHARED


@pytest.mark.parametrize("component", sorted(ALLOWED))
def test_dependency_direction(component):
    paths = _files(component)
    assert paths and all(p.is_file() for p in paths)
    for path in paths:
        for target, name in _imported_components(path):
            if target == component or target in SHARED:
                continue
            assert target in ALLOWED, f"{path.name} imports {name}, which no component may import"
            assert target in ALLOWED[component], f"{path.name} imports {name}"
            if component == "rosbag" and target == "perception":
                # the one decode rule for frames, nothing of the model
                assert name.startswith("sevnav.perception.image_files"), f"{path.name}: {name}"
            if component == "sim_env" and target == "perception":
                # only the dataset readers at module level; the Segmenter lazily
                assert name.startswith(("sevnav.perception.datasets", "sevnav.perception"))


@pytest.mark.parametrize("module", sorted(SHARED))
def test_shared_modules_import_nothing_of_ours(module):
    path = PACKAGE / f"{module}.py"
    if not path.is_file():
        pytest.skip(f"sevnav/{module}.py does not exist on this branch")
    assert _imported_components(path) == set()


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
        ("import sevnav.levels", {"torch", "ompl", "gymnasium", "cv2", "scipy"}),
        ("from sevnav import plan_from_frame", {"torch", "ompl", "gymnasium"}),
    ],
)
def test_light_imports(statement, forbidden):
    loaded = _modules_after(statement)
    assert not (loaded & forbidden), f"{statement!r} imported {sorted(loaded & forbidden)}"


def test_importing_sevnav_imports_no_subpackage():
    code = "import sys, sevnav; print(','.join(m for m in sys.modules if m.startswith('sevnav.')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
