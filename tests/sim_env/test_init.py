import subprocess
import sys

import gymnasium

import sevnav.sim_env


def test_replay_env_is_registered():
    assert gymnasium.spec("sevnav/Replay-v0").entry_point == "sevnav.sim_env.replay_env:ReplayEnv"
    assert sevnav.sim_env.ReplayEnv.__name__ == "ReplayEnv"


def test_import_does_not_load_torch():
    code = "import sys, sevnav.sim_env; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_the_module_form_of_the_id_makes_the_env_in_a_fresh_interpreter():
    """gymnasium imports ``sevnav.sim_env`` itself for ``"sevnav.sim_env:sevnav/Replay-v0"``."""
    code = """
import sys
import gymnasium
import numpy as np
from sevnav.perception.datasets.frame import Frame
levels = np.full((60, 120), 3, np.uint8)
levels[:30] = 0  # sky: void
frames = [Frame(np.zeros((60, 120, 3), np.uint8), levels, "flat")]
before = "sevnav.sim_env" in sys.modules
try:
    gymnasium.make("sevnav/Replay-v0", frames=frames)
except gymnasium.error.NamespaceNotFound:
    print("plain id: NamespaceNotFound")
env = gymnasium.make("sevnav.sim_env:sevnav/Replay-v0", frames=frames)
obs, info = env.reset(seed=0)
print(before, type(env.unwrapped).__name__, obs["cost"].shape, "torch" in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.splitlines() == [
        "plain id: NamespaceNotFound",  # gymnasium's own error, before any sevnav code runs
        "False ReplayEnv (200, 200) False",
    ], out.stderr
