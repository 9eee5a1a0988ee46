"""The distribution's metadata: licence, notices, and what ships in the wheel."""

import fnmatch
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")

REPO = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))


def test_license_is_an_spdx_expression_with_its_files():
    project = PYPROJECT["project"]
    assert project["license"] == "BSD-3-Clause"
    assert not any(c.startswith("License ::") for c in project["classifiers"])  # PEP 639
    assert project["license-files"] == ["LICENSE", "NOTICE"]
    assert (REPO / "LICENSE").read_text(encoding="utf-8").startswith("BSD 3-Clause License")
    requires = PYPROJECT["build-system"]["requires"]
    assert requires == ["setuptools>=77"]  # the first setuptools that reads PEP 639 licences


def test_the_model_terms_are_stated_where_an_installing_user_sees_them():
    project = PYPROJECT["project"]
    assert "non-commercial research use only" in project["description"]
    notice = (REPO / "NOTICE").read_text(encoding="utf-8")
    assert "default.pt" in notice and "non-commercial research use only" in notice
    assert "default.onnx" in notice  # the same weights, the same terms
    card = REPO / "sevnav" / "perception" / "weights" / "MODEL_CARD.md"
    assert "non-commercial" in card.read_text(encoding="utf-8")
    shipped = PYPROJECT["tool"]["setuptools"]["package-data"]["sevnav"]
    names = ("MODEL_CARD.md", "default.pt", "default.onnx")
    for name in (*(f"perception/weights/{n}" for n in names), "py.typed"):
        assert any(fnmatch.fnmatch(name, pattern) for pattern in shipped), name


def test_the_sdist_carries_every_test_file_and_the_examples(tmp_path):
    """A user who downloads the sdist can run the suite and the README's demo from it."""
    import subprocess
    import sys
    import tarfile

    code = (
        "import sys; from setuptools import build_meta; "
        "print(build_meta.build_sdist(sys.argv[1]))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path)],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    )
    name = out.stdout.strip().splitlines()[-1]
    with tarfile.open(tmp_path / name) as sdist:
        members = {m.split("/", 1)[1] for m in sdist.getnames() if "/" in m}
    tests = {p.relative_to(REPO).as_posix() for p in (REPO / "tests").rglob("*.py")}
    assert tests and tests <= members, sorted(tests - members)[:5]
    for example in ("examples/demo_frame.png", "examples/demo_camera.yaml"):
        assert example in members
        assert f"sevnav/cli/demo/{example.split('/')[1]}" in members  # a wheel built from it
    assert not any("__pycache__" in m for m in members)


def test_the_wheel_carries_the_demo_frame_and_camera_the_examples_hold(tmp_path):
    """A user who installed the wheel runs ``plan-from-image --demo`` on these files."""
    import shutil
    import subprocess
    import sys
    import zipfile

    package = REPO / "sevnav" / "cli" / "demo"
    for name in ("demo_frame.png", "demo_camera.yaml"):  # the same bytes as the examples
        assert (package / name).read_bytes() == (REPO / "examples" / name).read_bytes(), name
    code = (
        "import sys; from setuptools import build_meta; "
        "print(build_meta.build_wheel(sys.argv[1]))"
    )
    had_build = (REPO / "build").exists()
    try:
        out = subprocess.run(
            [sys.executable, "-c", code, str(tmp_path)],
            cwd=REPO,
            capture_output=True,
            text=True,
            check=True,
        )
    finally:
        if not had_build:  # setuptools stages the wheel in ./build; the next build starts clean
            shutil.rmtree(REPO / "build", ignore_errors=True)
    name = out.stdout.strip().splitlines()[-1]
    with zipfile.ZipFile(tmp_path / name) as wheel:
        members = set(wheel.namelist())
        for shipped in ("demo_frame.png", "demo_camera.yaml"):
            data = wheel.read(f"sevnav/cli/demo/{shipped}")
            assert data == (package / shipped).read_bytes(), shipped
    assert "sevnav/perception/weights/default.onnx" in members
    assert not any(m.startswith(("examples/", "tests/")) for m in members)
