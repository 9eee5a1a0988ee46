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
