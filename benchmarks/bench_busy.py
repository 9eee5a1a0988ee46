"""``Segmenter.predict`` with and without one busy CPU-bound process beside it.

One run measures, for each runtime setup, the median time of ``Segmenter.predict`` (bundled
model, one 360×480 RGB frame) on the machine as it is ("idle") and with one busy-loop process
(``while True: pass``) running beside it, and prints both medians and their ratio. Each setup
runs in a fresh process (OpenMP reads its settings once, when torch loads), so the setups
cannot leak into each other; the busy loop is one process for the whole run, stopped
(``SIGSTOP``) during the idle blocks and resumed (``SIGCONT``) during the busy ones, and idle and
busy blocks alternate so that a change in the machine's background load affects both alike.
After each switch the calls of the first ``--settle`` seconds are not timed (the medians are
of the steady state, for every setup alike).

Setups:

* ``old``: what ``Segmenter.load`` did before it stopped touching the process: glibc malloc
  thresholds raised, torch intra-op threads = CPUs available, OpenMP's default wait policy.
* ``new``: the documented runtime setup, :func:`sevnav.perception.runtime.configure_runtime`
  called before torch is imported (as the CLI does): a shorter OpenMP spin and adaptive
  threads. The column "calls at full threads" says how often it ran at all the threads.
* ``env:NAME=VALUE,...`` and ``threads:N``, joined with ``+`` to ``old`` (the default base) or
  ``new``, e.g. ``old+env:OMP_WAIT_POLICY=PASSIVE`` or ``new+threads:2``: variations to explore
  (the environment set here wins over ``configure_runtime``'s choice).

The machine's load average and the nice level are printed with the numbers: on a shared
machine "idle" means "without the extra busy loop", not an idle machine. The busy loop runs in
the benchmark's own session, so under Linux's autogroup scheduling it shares the benchmark's
CPU share against other sessions; on a machine that other sessions keep busy, give the
benchmark's session priority (as root, second form) so that it sees the machine as if it
were idle apart from the one busy loop.

Usage::

    python benchmarks/bench_busy.py                       # old and new, 6 rounds of 25 calls
    setsid sh -c 'echo -20 > /proc/self/autogroup; exec python benchmarks/bench_busy.py'
    python benchmarks/bench_busy.py --setups old,new,old+threads:1 --rounds 10 --calls 30
    python benchmarks/bench_busy.py --pin-busy 0          # pin the busy loop to CPU 0
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

_REPO = Path(__file__).resolve().parents[1]
_BUSY_LOOP = "while True:\n    pass\n"


def _apply_setup(setup: str) -> dict[str, Any]:
    """Make this (fresh) process's runtime setup; must run before torch is imported."""
    parts = setup.split("+")
    threads = None
    for part in parts:
        kind, _, value = part.partition(":")
        if kind == "env":
            for item in value.split(","):
                name, _, val = item.partition("=")
                os.environ[name] = val
        elif kind == "threads":
            threads = int(value)
        elif kind not in ("old", "new"):
            raise SystemExit(f"unknown setup part {part!r}")
    if "new" in parts:
        from sevnav.perception.runtime import configure_runtime

        settings = configure_runtime(threads)
        return {"threads": settings.threads, "malloc_tuned": settings.malloc_tuned}
    import torch

    from sevnav.perception.runtime import tune_malloc

    tuned = tune_malloc()
    torch.set_num_threads(threads or len(os.sched_getaffinity(0)))
    return {"threads": torch.get_num_threads(), "malloc_tuned": tuned}


def _child(setup: str, busy_pid: int, rounds: int, calls: int, warmup: int, settle: float) -> None:
    info = _apply_setup(setup)
    import numpy as np

    from sevnav.perception import Segmenter

    segmenter = Segmenter.load(backend="torch")  # the torch runtime setups are measured
    image = np.random.default_rng(0).integers(0, 256, (360, 480, 3), dtype=np.uint8)

    import torch

    full = torch.get_num_threads()
    at_full = {"idle": 0, "busy": 0}

    def block(n: int, phase: str = "") -> list[float]:
        out = []
        for _ in range(n):
            t0 = time.perf_counter()
            segmenter.predict(image)
            out.append((time.perf_counter() - t0) * 1e3)
            if phase:
                at_full[phase] += torch.get_num_threads() == full
        return out

    def settle_for(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            segmenter.predict(image)

    idle: list[float] = []
    busy: list[float] = []
    block(warmup)
    for _ in range(rounds):
        os.kill(busy_pid, signal.SIGSTOP)
        settle_for(settle)
        idle += block(calls, "idle")
        os.kill(busy_pid, signal.SIGCONT)
        settle_for(settle)
        busy += block(calls, "busy")
    os.kill(busy_pid, signal.SIGSTOP)
    info.update(
        idle_ms=statistics.median(idle),
        busy_ms=statistics.median(busy),
        idle_p90_ms=float(np.percentile(idle, 90)),
        busy_p90_ms=float(np.percentile(busy, 90)),
        nice=os.nice(0),
        idle_full_share=at_full["idle"] / len(idle),
        busy_full_share=at_full["busy"] / len(busy),
        omp_env={k: v for k, v in os.environ.items() if k.startswith(("OMP_", "GOMP_", "KMP_"))},
    )
    print(json.dumps(info))


def _start_busy(pin: int | None) -> subprocess.Popen[bytes]:
    code = _BUSY_LOOP if pin is None else f"import os\nos.sched_setaffinity(0, {{{pin}}})\n"
    if pin is not None:
        code += _BUSY_LOOP
    proc = subprocess.Popen([sys.executable, "-c", code])
    os.kill(proc.pid, signal.SIGSTOP)
    return proc


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--setups", default="old,new", help="comma-separated setups (see above)")
    parser.add_argument("--rounds", type=int, default=6, help="idle/busy block pairs per setup")
    parser.add_argument("--calls", type=int, default=25, help="predict calls per block")
    parser.add_argument("--warmup", type=int, default=15, help="untimed calls first")
    parser.add_argument(
        "--settle", type=float, default=2.5, help="untimed calls for S seconds after each switch"
    )
    parser.add_argument("--repeat", type=int, default=1, help="run the setups this many times")
    parser.add_argument("--pin-busy", type=int, default=None, metavar="CPU", help="pin the loop")
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--busy-pid", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child is not None:
        _child(args.child, args.busy_pid, args.rounds, args.calls, args.warmup, args.settle)
        return 0

    setups = args.setups.split(",")
    busy = _start_busy(args.pin_busy)
    results: list[tuple[str, dict[str, Any], tuple[float, ...], tuple[float, ...]]] = []
    env = {**os.environ, "PYTHONPATH": str(_REPO)}
    try:
        for _ in range(args.repeat):
            for setup in setups:
                before = os.getloadavg()
                cmd = [sys.executable, __file__, "--child", setup, "--busy-pid", str(busy.pid)]
                cmd += ["--rounds", str(args.rounds), "--calls", str(args.calls)]
                cmd += ["--warmup", str(args.warmup), "--settle", str(args.settle)]
                out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
                if out.returncode != 0:
                    print(out.stderr, file=sys.stderr)
                    return 1
                info = json.loads(out.stdout.strip().splitlines()[-1])
                results.append((setup, info, before, os.getloadavg()))
    finally:
        os.kill(busy.pid, signal.SIGCONT)
        busy.kill()
        busy.wait()

    pinned = "not pinned" if args.pin_busy is None else f"pinned to CPU {args.pin_busy}"
    print(
        f"Segmenter.predict, bundled model, 360x480 frame; {args.rounds} rounds x {args.calls} "
        f"calls idle and busy per setup, {args.settle:g} s settling; "
        f"CPUs {len(os.sched_getaffinity(0))}; busy loop {pinned}, "
        f"nice {os.nice(0)} (same as the benchmark)"
    )
    print()
    print(
        "| setup | threads | OpenMP env | idle median ms | busy median ms | "
        "busy / idle | idle p90 | busy p90 | calls at full threads idle / busy | "
        "load avg before → after |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for setup, info, before, after in results:
        ratio = info["busy_ms"] / info["idle_ms"]
        omp = " ".join(f"{k}={v}" for k, v in sorted(info["omp_env"].items())) or "default"
        print(
            f"| {setup} | {info['threads']} | {omp} | {info['idle_ms']:.1f} | "
            f"{info['busy_ms']:.1f} | {ratio:.2f} | {info['idle_p90_ms']:.1f} | "
            f"{info['busy_p90_ms']:.1f} | {info['idle_full_share']:.0%} / "
            f"{info['busy_full_share']:.0%} | {before[0]:.2f} → {after[0]:.2f} |"
        )
    by_setup = {s: [r[1] for r in results if r[0] == s] for s in setups}
    if "old" in by_setup and "new" in by_setup:
        old_idle = statistics.median(r["idle_ms"] for r in by_setup["old"])
        new_idle = statistics.median(r["idle_ms"] for r in by_setup["new"])
        new_ratio = statistics.median(r["busy_ms"] / r["idle_ms"] for r in by_setup["new"])
        print()
        print(
            f"new idle / old idle = {new_idle / old_idle:.2f} (target <= 1.10); "
            f"new busy / new idle = {new_ratio:.2f} (target <= 2.0)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
