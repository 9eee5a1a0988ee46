import os
import subprocess
import sys
import time

import pytest

from sevnav.executors.reaper import descendants, start_time

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")

# A process with a child of its own: the reaper ends both (the child is no listed process).
_PARENT_AND_CHILD = (
    "import subprocess, sys, time\n"
    "child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'])\n"
    "print(child.pid, flush=True)\n"
    "time.sleep(120)\n"
)


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _wait_gone(pids, seconds=10.0):
    deadline = time.monotonic() + seconds
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    return [p for p in pids if _alive(p)]


def test_end_of_input_kills_the_listed_processes_and_their_children_only():
    target = subprocess.Popen([sys.executable, "-c", _PARENT_AND_CHILD], stdout=subprocess.PIPE)
    spared = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    reaper = subprocess.Popen(
        [sys.executable, "-m", "sevnav.executors.reaper"], stdin=subprocess.PIPE
    )
    try:
        child = int(target.stdout.readline())
        assert descendants(target.pid) == [child]
        lines = f"{target.pid} {start_time(target.pid)}\n"
        lines += f"{spared.pid} {start_time(spared.pid) + 1}\n"  # a reused id: another start time
        reaper.stdin.write(lines.encode())
        reaper.stdin.flush()
        time.sleep(0.3)
        assert _alive(target.pid) and _alive(child)  # nothing happens before the input ends
        reaper.stdin.close()
        assert reaper.wait(timeout=30) == 0
        target.wait(timeout=10)
        assert _wait_gone([child]) == []
        assert _alive(spared.pid)
    finally:
        for proc in (target, spared, reaper):
            proc.kill()
            proc.wait()
        target.stdout.close()


def test_start_time_of_a_gone_process_is_none():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    assert start_time(proc.pid) is None and start_time(os.getpid()) > 0
