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


@pytest.fixture
def run_plan_from_image():
    """``run(*args, limit_bytes=None)``: ``plan-from-image ARGS`` in a subprocess.

    A crash (signal 11) shows as a negative return code instead of taking the test run with it.
    With ``limit_bytes`` the subprocess runs on one CPU (so torch's per-thread stacks and malloc
    arenas do not grow with the machine's cores) within that much address space.
    """
    import os
    import subprocess
    import sys

    def run(*args, limit_bytes=None):
        def cap():
            import resource

            os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
            resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))

        code = (
            "import sys; from sevnav.cli.plan_from_image import main; sys.exit(main(sys.argv[1:]))"
        )
        return subprocess.run(
            [sys.executable, "-c", code, *map(str, args)],
            capture_output=True,
            timeout=300,
            preexec_fn=cap if limit_bytes else None,
            env={**os.environ, "MALLOC_ARENA_MAX": "2"},
        )

    return run
