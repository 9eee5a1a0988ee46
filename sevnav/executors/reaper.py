"""Ends a local Ray cluster's processes when the driver that started it is gone (Linux).

Ray's head processes outlive a driver killed by ``kill -9`` (its agents are re-parented to
init and keep running). The driver therefore starts this module as a small process of its own
session, ``python -m sevnav.executors.reaper``, and writes to its standard input one line
``PID START_TIME`` per cluster process (``START_TIME``: field 22 of ``/proc/PID/stat``, so a
reused process id is never killed). End of input — the driver closed the pipe, or died —
makes the reaper SIGKILL the listed processes still alive, and their children, then exit.
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Iterable
from pathlib import Path

__all__ = ["alive", "descendants", "reap", "start_time"]


def start_time(pid: int) -> int | None:
    """The start time of process ``pid`` [clock ticks since boot], None when it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text(encoding="ascii", errors="replace")
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2 :].split()  # after "(comm)", which may hold spaces
    return int(fields[19])


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, ended but not yet waited for, does not)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text(encoding="ascii", errors="replace")
    except OSError:
        return False
    return stat[stat.rindex(")") + 2 :].split()[0] != "Z"


def _parents() -> dict[int, int]:
    """Parent id of every process now running."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text(encoding="ascii", errors="replace")
        except OSError:
            continue
        parents[int(entry.name)] = int(stat[stat.rindex(")") + 2 :].split()[1])
    return parents


def descendants(pid: int) -> list[int]:
    """Process ids of every descendant of ``pid`` now running (children first)."""
    children: dict[int, list[int]] = {}
    for child, parent in _parents().items():
        children.setdefault(parent, []).append(child)
    found, queue = [], list(children.get(pid, []))
    while queue:
        p = queue.pop(0)
        found.append(p)
        queue.extend(children.get(p, []))
    return found


def reap(processes: Iterable[tuple[int, int]]) -> int:
    """SIGKILL each ``(pid, start time)`` still alive with that start time, and its children.

    Returns:
        The number of processes signalled.
    """
    targets = []
    for pid, started in processes:
        if start_time(pid) == started:
            targets.append(pid)
            targets.extend(descendants(pid))
    killed = 0
    for pid in dict.fromkeys(targets):
        try:
            os.kill(pid, signal.SIGKILL)
            killed += 1
        except OSError:
            pass
    return killed


def main() -> int:
    """Read ``PID START_TIME`` lines until end of input, then reap them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C of the driver's terminal: the driver
    watched: dict[int, int] = {}
    for line in sys.stdin:
        parts = line.split()
        if len(parts) == 2 and parts[0].isdigit() and parts[1].isdigit():
            watched[int(parts[0])] = int(parts[1])
    reap(watched.items())
    return 0


if __name__ == "__main__":
    sys.exit(main())
