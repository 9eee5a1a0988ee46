"""Live latency of ``sevnav ros2 run``: image publish -> ``/sevnav/costmap`` receipt.

This process publishes 960x540 rgb8 frames (the synthetic demo scene, rendered once) and their
CameraInfo at a fixed rate, each stamped with its publish time, and receives the node's
costmaps; the node runs as its own process (``sevnav ros2 run``, the bundled model) on
localhost discovery and a random domain. Reports p50 / p95 latency [ms] over the frames that
came back, the share of published frames processed, and the node's resident memory [MiB]
every ``--rss-every`` seconds.

    python benchmarks/bench_ros2_latency.py --seconds 60
    python benchmarks/bench_ros2_latency.py --seconds 60 --plan     # --planner grid
"""

from __future__ import annotations

import argparse
import json
import os
import random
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--rate", type=float, default=10.0, help="frames per second")
    parser.add_argument("--plan", action="store_true", help="node plans with --planner grid")
    parser.add_argument("--warmup", type=float, default=5.0, help="[s] not counted")
    parser.add_argument("--threads", type=int, default=1, help="the node's torch threads")
    parser.add_argument("--rss-every", type=float, default=10.0, help="[s] between RSS samples")
    args = parser.parse_args()

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(random.randint(1, 100))
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from sevnav.ros2.convert import grid_qos, message_class, to_message
    from sevnav.rosbag.messages import image_message

    h, w = 540, 960
    camera, image = _frame((h, w))
    cmd = [sys.executable, "-m", "sevnav.cli.main", "ros2", "run", "--height", "1.2"]
    cmd += ["--pitch", "5", "--odom-topic", "", "--no-overlay", "--threads", str(args.threads)]
    if args.plan:
        cmd += ["--plan", "--planner", "grid"]
    node_proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    sent: dict[tuple[int, int], float] = {}
    got: dict[tuple[int, int], float] = {}

    def on_costmap(msg):
        got[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = time.monotonic()

    node.create_subscription(
        message_class("nav_msgs/msg/OccupancyGrid"), "/sevnav/costmap", on_costmap, grid_qos()
    )
    image_type = message_class("sensor_msgs/msg/Image")
    image_pub = node.create_publisher(image_type, "/camera/image_raw", 1)
    info_pub = node.create_publisher(
        message_class("sensor_msgs/msg/CameraInfo"), "/camera/camera_info", 1
    )
    k = camera.K.ravel()
    info_fields = {
        "height": h,
        "width": w,
        "distortion_model": "plumb_bob",
        "d": np.zeros(5),
        "k": k,
        "r": np.eye(3).ravel(),
        "p": np.hstack([camera.K, np.zeros((3, 1))]).ravel(),
    }
    while image_pub.get_subscription_count() == 0:  # the node is up
        executor.spin_once(timeout_sec=0.1)
    t_start = time.monotonic()
    period = 1.0 / args.rate
    i = 0
    counted = 0
    rss_mib: list[float] = []
    next_rss = t_start
    while time.monotonic() - t_start < args.warmup + args.seconds:
        if time.monotonic() >= next_rss:
            rss_mib.append(_rss_mib(node_proc.pid))
            next_rss += args.rss_every
        target = t_start + i * period
        while time.monotonic() < target:
            executor.spin_once(timeout_sec=max(0.0, min(0.005, target - time.monotonic())))
        stamp = node.get_clock().now().seconds_nanoseconds()
        header = {"stamp": {"sec": stamp[0], "nanosec": stamp[1]}, "frame_id": "camera"}
        info_pub.publish(to_message(info_pub.msg_type, {"header": header, **info_fields}))
        msg = to_message(image_pub.msg_type, image_message(image, stamp, "camera"))
        t_pub = time.monotonic()
        image_pub.publish(msg)
        if t_pub - t_start >= args.warmup:
            sent[stamp] = t_pub
            counted += 1
        i += 1
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    node_proc.send_signal(signal.SIGINT)
    _, node_log = node_proc.communicate(timeout=10)
    counters = [line for line in node_log.splitlines() if "frames:" in line]
    print(counters[-1] if counters else node_log[-2000:], file=sys.stderr)
    latency = np.array([(got[s] - t) * 1e3 for s, t in sent.items() if s in got])
    result = {
        "frames_published": counted,
        "frames_processed": int(latency.size),
        "share_processed": round(latency.size / max(counted, 1), 3),
        "p50_ms": round(float(np.percentile(latency, 50)), 1) if latency.size else None,
        "p95_ms": round(float(np.percentile(latency, 95)), 1) if latency.size else None,
        "rate_hz": args.rate,
        "image": f"{w}x{h} rgb8",
        "plan": "grid" if args.plan else None,
        "threads": args.threads,
        "node_rss_mib": rss_mib,
    }
    print(json.dumps(result))
    executor.shutdown()
    node.destroy_node()
    context.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
