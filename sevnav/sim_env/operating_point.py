"""The costmap's operating point: a softmax temperature chosen for the lethal rule.

``sevnav calibrate`` fits the temperature ``T`` by the negative log-likelihood of the true
level (:mod:`sevnav.perception.calibration`). That makes the pixel probabilities calibrated on
average, but the costmap uses them through a threshold (a cell is lethal when a share of its
pixels has ``P(impossible) ≥ 0.5``), and where that threshold falls is a trade between two
errors the planner feels: free road far ahead turned into a wall (``far_lethal``) and obstacles
near by left passable (``near_missed``, both :mod:`sevnav.sim_env.grid_metrics`). A single
positive ``T`` moves that trade without changing any pixel's argmax at the input size, so the
pixel metrics (R, P, MS, RMSE) stay as they are.

:func:`fit_costmap_temperature` evaluates both grid metrics on labelled frames for a geometric
ladder of temperatures around a starting one and keeps the ``T`` minimising

    mean over the splits of ( far_lethal / far_tolerance + near_missed / near_tolerance ),

each error scaled by what the project accepts of it (defaults 0.10 and 0.20, the targets of
the model issue), so each split counts the same and a split whose band holds no cell drops that
term. The network runs once per frame (:meth:`Segmenter.logits`); each temperature re-uses the
logits (:meth:`Segmenter.from_logits`), so the ladder costs projections, not forward passes.

:class:`CostmapObjectiveScorer` computes the same objective during training, at the model's
input size, for every checkpoint at its own best temperature of a fixed ladder: ``sevnav train
--select costmap`` picks ``best.pt`` by it, so a checkpoint is judged at the operating point
calibration will give it rather than at ``T = 1``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError
from sevnav.sim_env.cameras import DATASET_CAMERAS, default_camera
from sevnav.sim_env.grid_metrics import GridMetrics, ProjectedGridMetrics

if TYPE_CHECKING:
    from sevnav.perception.datasets import Frame
    from sevnav.perception.segmenter import Segmenter

__all__ = [
    "DEFAULT_TOLERANCES",
    "SELECTION_TEMPERATURES",
    "CostmapObjectiveScorer",
    "CostmapTemperatureFit",
    "costmap_objective",
    "fit_costmap_temperature",
    "temperature_ladder",
]

DEFAULT_TOLERANCES = (0.10, 0.20)
"""``(far_lethal, near_missed)`` the project accepts: the targets of the model issue."""


@dataclass(frozen=True)
class CostmapTemperatureFit:
    """Result of :func:`fit_costmap_temperature`.

    Attributes:
        temperature: The chosen ``T``.
        objective: Its objective value (lower is better).
        table: One row per temperature tried, in increasing ``T``: ``{"temperature",
            "objective", "splits": {label: {"far_lethal", "near_missed"}}}`` (NaN for an
            empty band).
    """

    temperature: float
    objective: float
    table: list[dict[str, Any]]


def temperature_ladder(
    around: float, *, low: float = 0.5, high: float = 8.0, steps_per_doubling: int = 4
) -> list[float]:
    """Temperatures ``around · 2^(k / steps_per_doubling)`` from ``low·around`` to ``high·around``.

    Example:
        >>> [round(t, 3) for t in temperature_ladder(0.2, low=1, high=4, steps_per_doubling=2)]
        [0.2, 0.283, 0.4, 0.566, 0.8]
    """
    if not (math.isfinite(around) and around > 0):
        raise InputError(f"the ladder's centre temperature must be > 0, got {around!r}")
    if not (0 < low <= 1 <= high) or steps_per_doubling < 1:
        raise InputError(
            f"need 0 < low <= 1 <= high and steps_per_doubling >= 1, got {low}, {high}, "
            f"{steps_per_doubling}"
        )
    first = math.floor(math.log2(low) * steps_per_doubling + 1e-9)
    last = math.ceil(math.log2(high) * steps_per_doubling - 1e-9)
    return [around * 2.0 ** (k / steps_per_doubling) for k in range(first, last + 1)]


def _checked_tolerances(tolerances: tuple[float, float]) -> tuple[float, float]:
    tol_far, tol_near = tolerances
    if not (tol_far > 0 and tol_near > 0):
        raise InputError(f"tolerances must be > 0, got {tolerances}")
    return tol_far, tol_near


def costmap_objective(
    per_split: dict[str, dict[str, float]], tolerances: tuple[float, float] = DEFAULT_TOLERANCES
) -> float:
    """Mean over splits of ``far_lethal / tol_far + near_missed / tol_near`` (NaN terms dropped).

    Example:
        >>> costmap_objective({"a": {"far_lethal": 0.2, "near_missed": 0.1},
        ...                    "b": {"far_lethal": float("nan"), "near_missed": 0.4}})
        2.25
    """
    tol_far, tol_near = _checked_tolerances(tolerances)
    scores = []
    for metrics in per_split.values():
        terms = [
            value / tol
            for value, tol in ((metrics["far_lethal"], tol_far), (metrics["near_missed"], tol_near))
            if math.isfinite(value)
        ]
        if terms:
            scores.append(sum(terms))
    if not scores:
        raise InputError("no split has a ground-truth cell in either grid metric's band")
    return float(np.mean(scores))


SELECTION_TEMPERATURES = tuple(temperature_ladder(1.0, low=0.125, high=2.0, steps_per_doubling=4))
"""Temperatures :class:`CostmapObjectiveScorer` tries by default: 0.125 to 2, four per doubling.
At the model's input size the campaign's models score best near 0.25–0.3, sharper than the
0.4–0.6 that calibration at frame size gives them, and above about 1.2 nothing is lethal."""


def _softmax(logits: NDArray[np.float32], temperature: float) -> NDArray[np.float32]:
    z = logits / np.float32(temperature)
    z = z - z.max(axis=0, keepdims=True)
    e = np.exp(z)
    return (e / e.sum(axis=0, keepdims=True)).astype(np.float32)


class CostmapObjectiveScorer:
    """:func:`costmap_objective` of validation frames, at the best of a temperature ladder.

    A :class:`~sevnav.perception.training.validation.ValidationScorer`: training validation
    feeds it every frame of the splits whose dataset has a documented camera
    (:data:`~sevnav.sim_env.cameras.DATASET_CAMERAS`), as levels and logits at the model's
    input size. Each frame is projected with that camera for its size on the default grid
    (0.1 m, x 0–20 m, y ±10 m): ground truth by ``project_labels``, prediction by ``costmap``
    of ``softmax(logits / T)`` for every ``T`` of the ladder. :meth:`compute` returns the
    ``T`` of the lowest objective (the lowest ``T`` on ties) with its objective and per-split
    grid metrics, and every temperature's row.

    Args:
        temperatures: The ladder (> 0).
        tolerances: ``(far_lethal, near_missed)`` scales of :func:`costmap_objective`.

    Example:
        >>> scorer = CostmapObjectiveScorer(temperatures=(0.5, 1.0))
        >>> scorer.covers("camvid"), scorer.covers("nosuch")
        (True, False)
    """

    def __init__(
        self,
        *,
        temperatures: Sequence[float] = SELECTION_TEMPERATURES,
        tolerances: tuple[float, float] = DEFAULT_TOLERANCES,
    ) -> None:
        ladder = sorted(float(t) for t in temperatures)
        if not ladder or not all(math.isfinite(t) and t > 0 for t in ladder):
            raise InputError(f"temperatures must be positive numbers, got {list(temperatures)}")
        self.temperatures = ladder
        self.tolerances = _checked_tolerances(tolerances)
        self._projected: dict[str, ProjectedGridMetrics] = {}
        self._metrics: dict[float, dict[str, GridMetrics]] = {}
        self.reset()

    def covers(self, dataset: str) -> bool:
        """Whether ``dataset`` has a documented camera."""
        return dataset in DATASET_CAMERAS

    def reset(self) -> None:
        """Forget every frame added so far (the projectors are kept)."""
        self._metrics = {t: {} for t in self.temperatures}

    def update(
        self, split: str, dataset: str, levels: NDArray[np.uint8], logits: NDArray[np.float32]
    ) -> None:
        """Add one frame of split ``split``.

        Args:
            split: Label of the validation split (the key of the result's ``"splits"``).
            dataset: Its dataset name; must be covered.
            levels: ``(h, w)`` uint8 ground-truth levels (0 void, 1..3).
            logits: ``(3, h, w)`` float logits at the same size.

        Raises:
            ValueError: A dataset without a camera, or shapes that do not match.
        """
        lg = np.asarray(logits, dtype=np.float32)
        if lg.ndim != 3 or lg.shape[0] != 3 or lg.shape[1:] != np.shape(levels):
            raise InputError(
                f"logits must be (3, h, w) at the levels' size {np.shape(levels)}, got {lg.shape}"
            )
        self.add(split, dataset, levels, lambda t: _softmax(lg, t))

    def add(
        self,
        split: str,
        dataset: str,
        levels: NDArray[np.uint8],
        probs_at: Callable[[float], NDArray[np.float32]],
    ) -> None:
        """Add one frame whose ``(3, h, w)`` probabilities at temperature ``T`` are ``probs_at(T)``.

        :meth:`update` is this with ``softmax(logits / T)``; :func:`fit_costmap_temperature`
        passes the segmenter's probabilities at frame size.

        Raises:
            ValueError: A dataset without a camera.
        """
        if not self.covers(dataset):
            raise InputError(
                f"no camera assumption for dataset {dataset!r}; known: {', '.join(DATASET_CAMERAS)}"
            )
        if dataset not in self._projected:
            self._projected[dataset] = ProjectedGridMetrics(
                functools.partial(default_camera, dataset)
            )
        projector = self._projected[dataset].projector(np.shape(levels))
        truth = projector.project_labels(levels)
        for t in self.temperatures:
            grid = self._metrics[t].setdefault(split, GridMetrics())
            grid.update(truth, projector.costmap(probs_at(t)))

    def table(self) -> list[dict[str, Any]]:
        """One row per temperature, increasing: ``{"temperature", "objective", "splits"}``.

        ``"splits"`` maps each split to its ``{"far_lethal", "near_missed"}`` (NaN for an
        empty band), as :attr:`CostmapTemperatureFit.table`.

        Raises:
            ValueError: No frame was added, or no band of any split held a cell.
        """
        if not any(self._metrics[t] for t in self.temperatures):
            raise InputError("the costmap objective needs at least one validated frame")
        rows = []
        for t in self.temperatures:
            per_split = {label: m.compute() for label, m in self._metrics[t].items()}
            rows.append(
                {
                    "temperature": t,
                    "objective": costmap_objective(per_split, self.tolerances),
                    "splits": per_split,
                }
            )
        return rows

    def compute(self) -> dict[str, Any]:
        """The best temperature's row, and the rows of every temperature.

        Returns:
            ``{"temperature", "objective", "splits": {split: {"far_lethal", "near_missed"}},
            "ladder": [rows of the same three keys, in increasing temperature]}``.

        Shares are fractions in [0, 1], None where a band held no cell (JSON-ready), so any
        subset of the splits can be re-scored from ``"ladder"`` afterwards.

        Raises:
            ValueError: No frame was added, or no band of any split held a cell.
        """
        ladder = [
            {
                **row,
                "splits": {
                    label: {k: (None if math.isnan(v) else v) for k, v in m.items()}
                    for label, m in row["splits"].items()
                },
            }
            for row in self.table()
        ]
        best = min(ladder, key=lambda row: float(row["objective"]))  # the first: lowest T on ties
        return {**best, "ladder": ladder}


def fit_costmap_temperature(
    segmenter: Segmenter,
    splits: Sequence[tuple[str, str, Sequence[Frame]]],
    *,
    temperatures: Sequence[float],
    tolerances: tuple[float, float] = DEFAULT_TOLERANCES,
) -> CostmapTemperatureFit:
    """The temperature of ``temperatures`` whose costmaps minimise :func:`costmap_objective`.

    Each frame is projected with its dataset's documented camera for its size
    (:func:`~sevnav.sim_env.cameras.default_camera`) on the default grid (0.1 m, x 0–20 m,
    y ±10 m), as ``sevnav evaluate`` computes the grid metrics.

    Args:
        segmenter: The model; its own temperature is ignored.
        splits: ``(label, dataset name, frames)`` per labelled split.
        temperatures: Candidate temperatures (> 0), e.g. :func:`temperature_ladder`.
        tolerances: ``(far_lethal, near_missed)`` scales of :func:`costmap_objective`.

    Returns:
        The chosen temperature (the lowest on ties), its objective and the whole table.

    Raises:
        ValueError: No split, no frames, a bad temperature, or a dataset without a camera.
    """
    scorer = CostmapObjectiveScorer(temperatures=temperatures, tolerances=tolerances)
    if not splits:
        raise InputError("fitting a costmap temperature needs at least one labelled split")
    for label, dataset, frames in splits:
        if not scorer.covers(dataset):
            raise InputError(
                f"no camera assumption for dataset {dataset!r}; known: {', '.join(DATASET_CAMERAS)}"
            )
        if len(frames) == 0:
            raise InputError(f"split {label} has no frames")
        for frame in frames:
            logits = segmenter.logits(frame.image)  # once per frame; each T re-uses it
            size = (int(frame.levels.shape[0]), int(frame.levels.shape[1]))

            def probs_at(
                t: float, z: NDArray[np.float32] = logits, hw: tuple[int, int] = size
            ) -> NDArray[np.float32]:
                return segmenter.from_logits(z, hw, temperature=t).probs

            scorer.add(label, dataset, frame.levels, probs_at)
    table = scorer.table()
    best = min(table, key=lambda row: float(row["objective"]))  # the first: lowest T on ties
    return CostmapTemperatureFit(best["temperature"], best["objective"], table)
