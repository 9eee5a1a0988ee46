"""Fixtures shared by the command tests."""

import importlib.util
from pathlib import Path

import pytest

_HELPER = Path(__file__).resolve().parents[1] / "perception" / "synthetic_camvid.py"


@pytest.fixture(scope="session")
def write_camvid():
    """``write_camvid(root, split, n, seed=..., size=...)``: tiny datasets in CamVid's layout."""
    spec = importlib.util.spec_from_file_location("synthetic_camvid", _HELPER)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.write_camvid
