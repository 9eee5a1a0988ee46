"""Running the scripts in ``benchmarks/`` as a user would, and tiny inputs for them.

The scripts are run as subprocesses (``python benchmarks/NAME.py ...`` from the repository
root) with this checkout's ``sevnav`` first on ``PYTHONPATH``. Their tests check the exit code
and the table headers and key lines, not the numbers.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

REPO = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("SEVNAV_DATA", REPO.parent / "shared" / "data"))
"""The real datasets (``$SEVNAV_DATA``, default ``../shared/data`` from the repository root)."""

_HELPERS = REPO / "tests" / "perception"
_LEVELS_AS_IDS = "classes:\n" + "".join(f"  - {{value: {v}, level: {v}}}\n" for v in range(4))

RunScript = Callable[..., subprocess.CompletedProcess]


@pytest.fixture(scope="session")
def run_script() -> RunScript:
    """``run_script("bench_x.py", *args, timeout=120)``: run it, fail unless it exits 0.

    Returns the finished ``subprocess.CompletedProcess`` (``stdout``, ``stderr`` as text).
    """

    def run(script: str, *args: str | os.PathLike[str], timeout: float = 120.0):
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(
            [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]
        )
        env.pop("SEVNAV_DATA", None)  # the scripts get their data on the command line
        cmd = [sys.executable, f"benchmarks/{script}", *map(str, args)]
        done = subprocess.run(
            cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout, check=False
        )
        if done.returncode != 0:
            pytest.fail(
                f"{script} exited {done.returncode}\n--- stdout\n{done.stdout[-3000:]}\n"
                f"--- stderr\n{done.stderr[-5000:]}",
                pytrace=False,
            )
        return done

    return run


@pytest.fixture(scope="session")
def bundled_weights() -> Path:
    """The bundled model file in this checkout."""
    return REPO / "sevnav" / "perception" / "weights" / "default.pt"


@pytest.fixture(scope="session")
def real_data() -> Path:
    """The real data folder; skips the test where it or one of its three datasets is absent."""
    for folder in ("camvid", "idd20k_lite", "yamaha_v0"):
        if not (DATA / folder).is_dir():
            pytest.skip(f"real data not found at {DATA / folder} (set SEVNAV_DATA)")
    return DATA


def _photo(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """A smooth asymmetric RGB image with some noise (JPEG-friendly), uint8."""
    v, u = np.mgrid[0:h, 0:w]
    img = np.stack([255 * u / (w - 1), 255 * v / (h - 1), np.full((h, w), 60.0)], axis=-1)
    return np.clip(img + rng.normal(0, 10, img.shape), 0, 255).astype(np.uint8)


def _bands(values: list[int], h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    """(h, w) uint8: horizontal bands of ``values`` top to bottom, a random block of the last."""
    label = np.repeat(np.asarray(values, np.uint8), -(-h // len(values)))[:h, None]
    label = np.repeat(label, w, axis=1)
    r, c = int(rng.integers(0, h // 2)), int(rng.integers(0, w // 2))
    label[r : r + h // 4, c : c + w // 4] = values[-1]
    return label


def _helper(name: str, path: Path) -> Any:
    """The shared test helper module at ``path`` (``tests/`` is no package)."""
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def synthetic_data(tmp_path_factory) -> Path:
    """A data folder in the real data's layout: ``camvid/`` (train, val), ``idd20k_lite/``
    and ``yamaha_v0/`` (train), 10 frames of 48×96 per split, every level present."""
    root = tmp_path_factory.mktemp("data")
    camvid = _helper("synthetic_camvid", _HELPERS / "synthetic_camvid.py")
    files = _helper("dataset_fixtures", _HELPERS / "datasets" / "fixtures.py")
    for seed, split in enumerate(("train", "val")):
        camvid.write_camvid(root / "camvid", split, 10, seed=seed, size=(48, 96))
    rng = np.random.default_rng(0)
    h, w = 48, 96
    for i in range(10):
        seq, frame = str(i % 3), f"frame{1000 + i}"
        ids = _bands([255, 6, 2, 1, 0], h, w, rng)  # void, sky, living, non-drivable, drivable
        files.write_ids(root / "idd20k_lite" / "gtFine" / "train" / seq / f"{frame}_label.png", ids)
        image = root / "idd20k_lite" / "leftImg8bit" / "train" / seq / f"{frame}_image.jpg"
        files.write_rgb(image, _photo(rng, h, w))
        idx = _bands([8, 7, 2, 1], h, w, rng)  # sky, high vegetation, grass, smooth trail
        folder = root / "yamaha_v0" / "train" / f"iid{i:06d}"
        files.write_palette(folder / "labels.png", idx, files.YCOR_PALETTE)
        files.write_rgb(folder / "rgb.jpg", _photo(rng, h, w))
    return root


@pytest.fixture(scope="session")
def folder_dataset(tmp_path_factory) -> Path:
    """A ``folder`` dataset (split ``val``, levels as label ids) of 3 rendered 60×120 scenes.

    Rendered with the ``synthetic`` camera, the ``folder`` dataset's default camera.
    """
    from sevnav.sim_env.synthetic import SyntheticFrames

    root = tmp_path_factory.mktemp("folder")
    (root / "images" / "val").mkdir(parents=True)
    (root / "labels" / "val").mkdir(parents=True)
    (root / "mapping.yaml").write_text(_LEVELS_AS_IDS, encoding="utf-8")
    for f in SyntheticFrames(3, image_size=(60, 120), seed=20):
        Image.fromarray(f.image).save(root / "images" / "val" / f"{f.name}.png")
        Image.fromarray(f.levels).save(root / "labels" / "val" / f"{f.name}.png")
    return root
