"""What ``plan-from-image`` writes: per frame a picture and a JSON record, per run a summary.

* ``<name>_plan.png``: :func:`sevnav.cli.viz.draw_plan` of the frame (the planning costmap,
  inflated by the robot radius, on the right);
* ``<name>_plan.json``: the frame's record (see :func:`frame_record`);
* ``<name>_costmap.yaml`` + ``.png`` with ``--nav2``: the projected costmap before inflation
  (Nav2 inflates by its own footprint), map_server scale mode;
* ``summary.csv`` when the run has more than one frame, one row per processed frame
  (:data:`SUMMARY_COLUMNS`);
* a video of the panels with ``--video-out`` (:class:`sevnav.cli.panel_video.PanelVideo`).

:class:`FrameWriter` renders and writes each frame on one background thread, in order, while
the caller plans the next frame (PNG encoding and most drawing release the GIL, so the two
overlap on two cores). Every file is written atomically: a uniquely named temporary file in the
target folder, renamed over the target, removed when the write fails.

Convention:
    Pictures are ``(H, W, 3)`` uint8 RGB in memory; timings [s]; positions (x, y) [m] in the
    base frame.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
from collections import deque
from collections.abc import Callable, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from sevnav.cli import viz
from sevnav.cli.frame_sources import InputFrame
from sevnav.cli.panel_video import PanelVideo
from sevnav.costmap import CameraModel
from sevnav.files import json_safe, lock_folder, write_atomic
from sevnav.pipeline import FramePlan

__all__ = [
    "SUMMARY_COLUMNS",
    "FrameWriter",
    "WriteJob",
    "caption",
    "encode_png",
    "frame_record",
    "lock_outputs",
    "summary_row",
    "write_atomic",
    "write_summary",
]

SUMMARY_COLUMNS = (
    "frame",
    "source",
    "index",
    "solved",
    "status",
    "J",
    "length_m",
    "goal_x_m",
    "goal_y_m",
    "read_s",
    "perception_s",
    "projection_s",
    "goal_s",
    "planning_s",
    "write_s",
    "total_s",
)
"""Columns of ``summary.csv``: the frame's output stem, its file, its index, the result, J
[m] and length [m] (empty without a path), the goal [m] (empty without one), stage times [s]."""


def encode_png(picture: NDArray[np.uint8]) -> bytes:
    """PNG bytes of an RGB picture (OpenCV's defaults: fast level and run-length strategy)."""
    bgr = cv2.cvtColor(picture, cv2.COLOR_RGB2BGR)
    ok, png = cv2.imencode(".png", bgr)
    if not ok:
        raise RuntimeError("OpenCV could not encode the plan picture as PNG")
    return png.tobytes()


def caption(planner: str, result: FramePlan) -> str:
    """The one-line caption under a panel."""
    path = result.path
    if path is None:
        return f"{planner}: no path ({result.status})"
    return f"{planner}: J = {path.cost:.2f} m, length {path.length:.1f} m"


def frame_record(
    result: FramePlan,
    *,
    source: Path,
    name: str,
    index: int,
    start: tuple[float, float],
    timings: Mapping[str, float],
    parameters: Mapping[str, Any],
    outputs: Mapping[str, Path],
) -> dict[str, Any]:
    """The JSON record of one frame (non-finite numbers still to be made JSON-safe).

    Keys: ``frame`` (the input file), ``name``, ``index``, ``solved``, ``status``, ``failure``,
    ``path`` (``PlannedPath.to_dict``), ``goal_m``, ``start_m``, ``timings_s``, ``parameters``
    (with the cost model), ``costmap`` (shape and shares) and ``outputs``.
    """
    path = result.path
    return {
        "frame": str(source),
        "name": name,
        "index": index,
        "solved": path is not None,
        "status": result.status,
        "failure": result.failure,
        "path": None if path is None else path.to_dict(),
        "goal_m": None if result.goal is None else list(result.goal),
        "start_m": list(start),
        "timings_s": dict(timings),
        "parameters": {**parameters, "cost_model": result.cost_model.to_json()},
        "costmap": {
            "shape": list(result.costmap.shape),
            "known_share": float(result.costmap.known.mean()),
            "lethal_share": float(result.costmap.lethal.mean()),
            "planning_lethal_share": float(result.planning_costmap.lethal.mean()),
        },
        "outputs": {k: str(v) for k, v in outputs.items()},
    }


def summary_row(record: Mapping[str, Any]) -> dict[str, Any]:
    """The ``summary.csv`` row of a frame record (:func:`frame_record`)."""
    path, goal, t = record["path"], record["goal_m"], record["timings_s"]
    row: dict[str, Any] = {
        "frame": record["name"],
        "source": record["frame"],
        "index": record["index"],
        "solved": int(bool(record["solved"])),
        "status": record["status"],
        "J": "" if path is None else path["cost"],
        "length_m": "" if path is None else path["length_m"],
        "goal_x_m": "" if goal is None else goal[0],
        "goal_y_m": "" if goal is None else goal[1],
    }
    for column in SUMMARY_COLUMNS[9:]:
        row[column] = t.get(column, "")
    return row


def write_summary(path: Path, rows: list[dict[str, Any]]) -> None:
    """Write ``summary.csv`` (UTF-8, one row per processed frame) atomically."""
    buffer = io.StringIO(newline="")
    writer = csv.DictWriter(buffer, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    # a source path that is not UTF-8 keeps its own bytes (Python holds them as surrogates)
    write_atomic(path, buffer.getvalue().encode("utf-8", "surrogateescape"))


def lock_outputs(out: Path | None) -> contextlib.AbstractContextManager[Any]:
    """Hold the lock of the ``--out`` folder while a run writes there (nothing without one).

    Two runs on one folder would mix one frame's picture and JSON from different runs: the
    second one exits 2, naming the folder and the process that holds it
    (:func:`sevnav.files.lock_folder`, a ``.sevnav.lock`` file in the folder).
    """
    if out is None or (out.exists() and not out.is_dir()):
        return contextlib.nullcontext()  # a file as --out: the run's own check names it
    return lock_folder(out, what="plan-from-image run")


@dataclass(frozen=True, eq=False)
class WriteJob:
    """One planned frame to render and write.

    Attributes:
        frame: The input frame.
        camera: The camera the frame was planned with (draws the path into the image).
        camera_info: The camera's JSON record.
        result: The pipeline's result.
        timings: Stage times [s] so far (``write_s`` and ``total_s`` are added).
    """

    frame: InputFrame
    camera: CameraModel
    camera_info: dict[str, Any]
    result: FramePlan
    timings: dict[str, float]


class FrameWriter:
    """Writes each frame's picture, Nav2 files and JSON on one background thread, in order.

    Args:
        out: Output folder; None = beside each frame's input file.
        planner: Planner name, for the captions.
        nav2: Also write map_server files of the projected costmap.
        parameters: The run's parameters for the JSON records (the camera is added per frame).
        start: The robot's position (x, y) [m].
        video: Where panels also go, or None.
        report: Called with each frame's summary line and record, in order, on the thread.
        max_pending: Frames queued before :meth:`submit` waits (bounds memory).
    """

    def __init__(
        self,
        *,
        out: Path | None,
        planner: str,
        nav2: bool,
        parameters: Mapping[str, Any],
        start: tuple[float, float],
        video: PanelVideo | None = None,
        report: Callable[[WriteJob, dict[str, Any]], None] | None = None,
        max_pending: int = 2,
    ) -> None:
        self.out = out
        self.planner = planner
        self.nav2 = nav2
        self.parameters = dict(parameters)
        self.start = start
        self.video = video
        self.report = report
        self.max_pending = max_pending
        self.rows: list[dict[str, Any]] = []
        self.unsolved = 0
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="plan-writer")
        self._pending: deque[Future[None]] = deque()

    def submit(self, job: WriteJob) -> None:
        """Queue a frame; re-raises the error of an earlier frame's write."""
        self._pending.append(self._pool.submit(self._write, job))
        while len(self._pending) > self.max_pending:
            self._pending.popleft().result()

    def close(self) -> None:
        """Wait for every queued frame; re-raises the first write error."""
        try:
            while self._pending:
                self._pending.popleft().result()
        finally:
            self._pool.shutdown(wait=True, cancel_futures=False)

    def _write(self, job: WriteJob) -> None:
        import time

        t0 = time.perf_counter()
        frame, result = job.frame, job.result
        out = self.out if self.out is not None else frame.source.parent
        out.mkdir(parents=True, exist_ok=True)
        files = {"png": out / f"{frame.name}_plan.png", "json": out / f"{frame.name}_plan.json"}
        path = result.path
        panel = viz.draw_plan(
            frame.image,
            result.prediction.levels,
            job.camera,
            result.planning_costmap,
            start=self.start,
            goal=result.goal,
            waypoints=None if path is None else path.waypoints,
            caption=[caption(self.planner, result), viz.camera_line(job.camera_info, job.camera)],
            frame_text=viz.frame_line(frame.index, frame.time_s) if frame.in_sequence else "",
        )
        write_atomic(files["png"], encode_png(panel))
        if self.nav2:
            from sevnav.costmap.map_server import save_map_server

            yaml_path = out / f"{frame.name}_costmap.yaml"
            files["nav2_yaml"] = save_map_server(result.costmap, yaml_path, mode="scale")
        timings = dict(job.timings)
        timings["write_s"] = time.perf_counter() - t0
        timings["total_s"] = timings.pop("startup_s", 0.0) + sum(
            v for k, v in timings.items() if k != "load_model_s"
        )
        record = frame_record(
            result,
            source=frame.source,
            name=frame.name,
            index=frame.index,
            start=self.start,
            timings=timings,
            parameters={**self.parameters, "camera": job.camera_info},
            outputs=files,
        )
        text = json.dumps(json_safe(record), indent=2, allow_nan=False)
        write_atomic(files["json"], text.encode("utf-8"))
        if self.video is not None:
            self.video.write(panel)
        self.rows.append(summary_row(record))
        self.unsolved += not result.solved
        if self.report is not None:
            self.report(job, record)
