"""Live latency of ``sevnav ros2 run``: image publish -> ``/sevnav/costmap`` receipt.

This process publishes 960x540 rgb8 frames (the synthetic demo scene, rendered once) and their
CameraInfo at a fixed rate, each stamped with its publish time, and receives the node's
costmaps; the node runs as its own process (``sevnav ros2 run``, the bundled model) on
localhost discovery and a random domain. Reports p50 / p95 latency [ms] over the frames that
came back, the share of published frames processed, the node's own median time per stage of
a frame (from its ``/sevnav/info``: waiting, decoding, the model, the costmap, the rest) and
its resident memory [MiB] every ``--rss-every`` seconds, with the machine's load average
before and after.

``--variant NAME=ARGS`` (repeatable) compares settings in one run: ARGS are extra
``sevnav ros2 run`` arguments, after any ``KEY=VALUE`` environment settings of both ends
(such as ``FASTDDS_DEFAULT_PROFILES_FILE=examples/fastdds_shm.xml``). The variants take
turns, ``--rounds`` times each (fresh processes and a fresh domain every turn, ``--seconds``
split between the turns), so a change of load on a shared machine falls on all of them; each
variant's p50 and p95 are also given as a ratio to the first variant's.

    python benchmarks/bench_ros2_latency.py --seconds 60
    python benchmarks/bench_ros2_latency.py --seconds 60 --plan     # --planner grid
    python benchmarks/bench_ros2_latency.py --seconds 120 --rounds 2 \
        --variant "threads1=--threads 1" --variant "threads2=--threads 2"
    python benchmarks/bench_ros2_latency.py --seconds 120 --rounds 4 --variant "udp=" \
        --variant "shm=FASTDDS_DEFAULT_PROFILES_FILE=examples/fastdds_shm.xml"
    python benchmarks/bench_ros2_latency.py --seconds 600 --rss-every 30   # memory over 10 min
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import random
import shlex
import signal
import subprocess
import sys
import time

import numpy as np


def _frame(size: tuple[int, int]):
    from sevnav.costmap import CameraModel
    from sevnav.sim_env.scene import demo_scene, render_scene

    camera = CameraModel.from_fov(size, hfov_deg=70.0, height=1.2, pitch_deg=5.0)
    return camera, render_scene(demo_scene(), camera).image


def _rss_mib(pid: int) -> float:
    """Resident set size of a process [MiB] (Linux ``/proc``)."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return round(int(line.split()[1]) / 1024, 1)
    return float("nan")


def _load() -> list[float]:
    return [round(v, 2) for v in os.getloadavg()]


def _turn(args, extra: list[str], seconds: float) -> dict:
    """One node run of ``seconds`` (after the warm-up) with ``extra`` node arguments.

    Runs in a process of its own (:func:`_in_process`), with the variant's environment.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from sevnav.ros2.convert import grid_qos, message_class, to_message
    from sevnav.rosbag.messages import image_message

    camera, image = _frame((540, 960))
    domain = random.randint(1, 100)
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env["ROS_DOMAIN_ID"] = str(domain)
    h, w = image.shape[:2]
    cmd = [sys.executable, "-m", "sevnav.cli.main", "ros2", "run", "--height", "1.2"]
    cmd += ["--pitch", "5", "--odom-topic", "", "--no-overlay", "--status-period", "2"]
    if args.plan:
        cmd += ["--plan", "--planner", "grid"]
    node_proc = subprocess.Popen([*cmd, *extra], env=env, stderr=subprocess.PIPE, text=True)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("bench", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    got: dict[tuple[int, int], float] = {}
    infos: list[str] = []

    def on_costmap(msg):
        got[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = time.monotonic()

    node.create_subscription(
        message_class("nav_msgs/msg/OccupancyGrid"), "/sevnav/costmap", on_costmap, grid_qos()
    )
    string = message_class("std_msgs/msg/String")
    node.create_subscription(string, "/sevnav/info", lambda m: infos.append(m.data), grid_qos())
    image_pub = node.create_publisher(
        message_class("sensor_msgs/msg/Image"), "/camera/image_raw", 1
    )
    info_type = message_class("sensor_msgs/msg/CameraInfo")
    info_pub = node.create_publisher(info_type, "/camera/camera_info", 1)
    info_fields = {
        "height": h,
        "width": w,
        "distortion_model": "plumb_bob",
        "d": np.zeros(5),
        "k": camera.K.ravel(),
        "r": np.eye(3).ravel(),
        "p": np.hstack([camera.K, np.zeros((3, 1))]).ravel(),
    }
    while image_pub.get_subscription_count() == 0:  # the node is up
        executor.spin_once(timeout_sec=0.1)
    sent: dict[tuple[int, int], float] = {}
    t_start = time.monotonic()
    period = 1.0 / args.rate
    i = 0
    rss_mib: list[float] = []
    next_rss = t_start
    while time.monotonic() - t_start < args.warmup + seconds:
        if time.monotonic() >= next_rss:
            rss_mib.append(_rss_mib(node_proc.pid))
            next_rss += args.rss_every
        target = t_start + i * period
        while time.monotonic() < target:
            executor.spin_once(timeout_sec=max(0.0, min(0.005, target - time.monotonic())))
        msg = to_message(image_pub.msg_type, image_message(image, (0, 0), "camera"))
        stamp = node.get_clock().now().seconds_nanoseconds()  # just before it is sent
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
        header = {"stamp": {"sec": stamp[0], "nanosec": stamp[1]}, "frame_id": "camera"}
        info_pub.publish(to_message(info_type, {"header": header, **info_fields}))
        t_pub = time.monotonic()
        image_pub.publish(msg)
        if t_pub - t_start >= args.warmup:
            sent[stamp] = t_pub
        i += 1
    end = time.monotonic() + 2.5  # the last costmaps, and an /sevnav/info after them
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    node_proc.send_signal(signal.SIGINT)
    _, node_log = node_proc.communicate(timeout=10)
    executor.shutdown()
    node.destroy_node()
    context.try_shutdown()
    if not infos:
        raise SystemExit(f"the node published no /sevnav/info:\n{node_log[-2000:]}")
    info = json.loads(infos[-1])
    latency = [(got[s] - t) * 1e3 for s, t in sent.items() if s in got]
    return {
        "published": len(sent),
        "latency_ms": latency,
        "node_frames": info["frames"],
        "node_median_ms": info.get("median_ms"),
        "node_rss_mib": rss_mib,
    }


def _summary(name: str, extra: str, turns: list[dict], every: float) -> dict:
    latency = np.array([v for t in turns for v in t["latency_ms"]])
    published = sum(t["published"] for t in turns)
    pct = (lambda q: round(float(np.percentile(latency, q)), 1)) if latency.size else None
    return {
        "variant": name,
        "settings": extra,
        "frames_published": published,
        "frames_processed": int(latency.size),
        "share_processed": round(latency.size / max(published, 1), 3),
        "p50_ms": pct(50) if pct else None,
        "p95_ms": pct(95) if pct else None,
        "p50_ms_per_turn": [round(float(np.median(t["latency_ms"])), 1) for t in turns],
        "node_median_ms_per_turn": [t["node_median_ms"] for t in turns],
        "node_frames_per_turn": [t["node_frames"] for t in turns],
        "node_rss_mib_per_turn": [t["node_rss_mib"] for t in turns],
        "node_rss": [_rss_summary(t["node_rss_mib"], every) for t in turns],
    }


def _rss_summary(samples: list[float], every: float) -> dict:
    """Start, end and peak [MiB] of one turn's RSS samples, and their slope [MiB/min].

    The slope is a straight line's, fitted to the samples from the second minute on (the
    model and the buffers are allocated in the first).
    """
    out = {"start": samples[0], "end": samples[-1], "max": max(samples)}
    later = samples[int(math.ceil(60.0 / every)) :]
    if len(later) >= 3:
        minutes = np.arange(len(later)) * every / 60.0
        out["slope_mib_per_min"] = round(float(np.polyfit(minutes, later, 1)[0]), 3)
    return out


def _split(spec: str) -> tuple[str, dict[str, str], list[str]]:
    """``NAME=[KEY=VALUE ...] [ARGS]`` -> ``(name, environment, node arguments)``."""
    name, _, rest = spec.partition("=")
    tokens = shlex.split(rest)
    env = {}
    while tokens and "=" in tokens[0] and tokens[0].split("=", 1)[0].isupper():
        key, _, value = tokens.pop(0).partition("=")
        env[key] = value
    return name, env, tokens


def _in_process(args, spec: str, seconds: float) -> dict:
    """:func:`_turn` in a child process with the variant's environment."""
    _, env, extra = _split(spec)
    cmd = [sys.executable, __file__, "--turn", json.dumps({"extra": extra, "seconds": seconds})]
    cmd += ["--rate", str(args.rate), "--warmup", str(args.warmup)]
    cmd += ["--rss-every", str(args.rss_every)] + (["--plan"] if args.plan else [])
    done = subprocess.run(cmd, env={**os.environ, **env}, stdout=subprocess.PIPE, check=True)
    return json.loads(done.stdout)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="[s] counted, per variant")
    parser.add_argument("--rate", type=float, default=10.0, help="frames per second")
    parser.add_argument("--plan", action="store_true", help="node plans with --planner grid")
    parser.add_argument("--warmup", type=float, default=5.0, help="[s] not counted, per turn")
    parser.add_argument("--rss-every", type=float, default=10.0, help="[s] between RSS samples")
    parser.add_argument(
        "--variant",
        action="append",
        metavar="NAME=ARGS",
        help="node settings to compare (extra 'sevnav ros2 run' arguments); default: none",
    )
    parser.add_argument("--rounds", type=int, default=1, help="turns of each variant")
    parser.add_argument("--turn", help=argparse.SUPPRESS)  # one turn, in a child process
    args = parser.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # this process's children too
    if args.turn:
        turn = json.loads(args.turn)
        print(json.dumps(_turn(args, turn["extra"], turn["seconds"])))
        return 0
    variants = [(v.partition("=")[0], v) for v in args.variant or ["default="]]

    import onnxruntime

    settings = {
        "image": "960x540 rgb8",
        "rate_hz": args.rate,
        "seconds_per_variant": args.seconds,
        "rounds": args.rounds,
        "plan": "grid" if args.plan else None,
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "onnxruntime": onnxruntime.__version__,
        "load_before": _load(),
    }
    turns: dict[str, list[dict]] = {name: [] for name, _ in variants}
    for _ in range(args.rounds):
        for name, spec in variants:
            turns[name].append(_in_process(args, spec, args.seconds / args.rounds))
            print(name, turns[name][-1]["node_frames"], _load(), file=sys.stderr)
    settings["load_after"] = _load()
    print(json.dumps(settings))
    first = None
    for name, spec in variants:
        result = _summary(name, spec.partition("=")[2], turns[name], args.rss_every)
        if first is None:
            first = result
        elif first["p50_ms"] and result["p50_ms"]:
            result["p50_ratio"] = round(result["p50_ms"] / first["p50_ms"], 3)
            result["p95_ratio"] = round(result["p95_ms"] / first["p95_ms"], 3)
        print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
