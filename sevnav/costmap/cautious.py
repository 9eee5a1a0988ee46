"""A cautious costmap from the model's predictive uncertainty (Monte-Carlo dropout), and Sampling.

MC dropout gives, per pixel, the mean ``p̄`` and the standard deviation ``σ`` over the samples
of the probabilities [impossible, possible, preferable]. The cautious rule moves probability
towards the worse levels by ``k`` standard deviations, on the cumulative probabilities
``F1 = P(level ≤ 1) = p1`` and ``F2 = P(level ≤ 2) = p1 + p2``:

* ``F1* = min(1, p̄1 + k·σ1)``: an upper bound of P(impossible);
* ``F2* = min(1, max(F1*, p̄1 + p̄2 + k·σ3))`` (each sample sums to 1, so the standard deviation
  of ``p1 + p2`` is that of ``p3``);
* cautious probabilities ``q = (F1*, F2* − F1*, 1 − F2*)``: a distribution again.

:meth:`GroundProjector.costmap` of ``q`` then applies its ordinary rules, which gives:

* **lethal** where the upper bound ``p̄1 + k·σ1`` reaches the lethal probability (on the share
  of a cell's pixels as always);
* **cost** ``c(q) = (F1* + F2*) / 2``, that is (before the clip to 1) the mean severity
  ``c̄ = (3 − E[p̄]) / 2`` plus ``k·(σ1 + σ3) / 2``, which is at least ``k`` times the MC standard
  deviation of the severity (``c = (F1 + F2) / 2`` per sample, and the standard deviation of a
  sum is at most the sum of the standard deviations).

With ``σ = 0`` (or ``k = 0``) ``q = p̄``: without uncertainty the costmap is the ordinary one.
The rule works per pixel, before the projection; a cell's value is the mean of its pixels'
cautious values, which is at least as cautious as the rule applied to the cell's mean.

A :class:`Sampling` is how a frame's probabilities are made before they are projected, one
frozen value with one default for every entry point:

* ``samples``: forward passes of the model, 1 = one deterministic pass, ``N > 1`` = N
  Monte-Carlo dropout passes, at most :data:`MAX_SAMPLES`;
* ``caution``: with ``samples > 1``, ``k`` of the rule above, default :data:`DEFAULT_CAUTION`
  (1); ``None`` projects the mean of the samples instead. One pass has no spread, so the rule
  does not apply to it.

:func:`sevnav.pipeline.plan_from_frame`, :func:`sevnav.pipeline.costmap_from_frame`, the replay
environment's model predictor and the commands' ``--samples N [--caution K]`` all take it, so
the same frame gives the same costmap whichever entry point it takes.

Convention:
    ``(3, H, W)`` float arrays ordered [impossible, possible, preferable], image-aligned.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.errors import InputError

__all__ = ["DEFAULT_CAUTION", "DEFAULT_SAMPLING", "MAX_SAMPLES", "Sampling", "cautious_probs"]

DEFAULT_CAUTION = 1.0
"""Default ``k``: standard deviations of caution (a one-sided 84 % bound for a normal spread)."""


def _check(name: str, a: ArrayLike) -> NDArray[np.float32]:
    arr = np.asarray(a, dtype=np.float32)
    if arr.ndim != 3 or arr.shape[0] != 3:
        raise InputError(
            f"{name} must be (3, H, W) [impossible, possible, preferable], got shape {arr.shape}"
        )
    if not np.isfinite(arr).all() or arr.min() < -1e-4:
        raise InputError(f"{name} must be finite and >= 0")
    return arr


def cautious_probs(
    probs: ArrayLike, std: ArrayLike, k: float = DEFAULT_CAUTION
) -> NDArray[np.float32]:
    """Cautious probabilities of MC-dropout samples, for ``GroundProjector.costmap``.

    Args:
        probs: ``(3, H, W)`` mean probabilities over the samples (they sum to 1 per pixel).
        std: ``(3, H, W)`` standard deviations over the samples (``Driveability.std``).
        k: Standard deviations of caution, ≥ 0.

    Returns:
        ``(3, H, W)`` float32 probabilities summing to 1 per pixel (see the module docstring).

    Raises:
        ValueError: Shapes that are not ``(3, H, W)`` alike, negative or non-finite values, or
            a bad ``k``.

    Example:
        >>> q = cautious_probs([[[0.3]], [[0.3]], [[0.4]]], [[[0.25]], [[0.1]], [[0.2]]], k=1.0)
        >>> [round(float(v), 3) for v in q[:, 0, 0]]  # F1* = 0.55, F2* = 0.6 + 0.2 = 0.8
        [0.55, 0.25, 0.2]
    """
    p = _check("probs", probs)
    s = _check("std", std)
    if s.shape != p.shape:
        raise InputError(f"std has shape {s.shape}, probs {p.shape}: they must match")
    if not (isinstance(k, int | float) and math.isfinite(k) and k >= 0):
        raise InputError(f"k must be a finite number >= 0, got {k!r}")
    f1 = np.minimum(p[0] + k * s[0], 1.0)
    f2 = np.minimum(np.maximum(p[0] + p[1] + k * s[2], f1), 1.0)
    return np.stack((f1, f2 - f1, 1.0 - f2)).astype(np.float32)


MAX_SAMPLES = 64
"""Most MC-dropout samples of one frame: the bound that keeps ``--samples`` from hanging a
command. Perception of the demo frame with the bundled model took 0.3 s for 1 sample, 0.9 s
for 8 and 4.2 s for 64 on 2 shared CPU cores (``plan-from-image examples/demo_frame.png
--samples N``, ``perception_s`` of the plan JSON)."""


@dataclass(frozen=True)
class Sampling:
    """How a frame's probabilities are sampled and turned cautious (see the module docstring).

    Attributes:
        samples: Forward passes, an int in [1, :data:`MAX_SAMPLES`].
        caution: ``k`` of the cautious rule (standard deviations, finite, ≥ 0) with
            ``samples > 1``; None = the mean of the samples.

    ``samples > 1`` is MC dropout, which runs on torch only: the segmenter must be loaded with
    ``Segmenter.load(..., backend="torch")`` (the default ONNX Runtime backend raises an
    :class:`~sevnav.errors.InputError` saying so). The command-line tools switch by themselves.

    Raises:
        ValueError: ``samples`` not an int in range, or a negative or non-finite caution (an
            :class:`~sevnav.errors.InputError`).
    """

    samples: int = 1
    caution: float | None = DEFAULT_CAUTION

    def __post_init__(self) -> None:
        n = self.samples
        try:
            count = operator.index(n)
        except TypeError:
            count = None
        if isinstance(n, bool) or count is None or not 1 <= count <= MAX_SAMPLES:
            raise InputError(
                f"samples must be an int in [1, {MAX_SAMPLES}] (1 = one pass), got {n!r}"
            )
        object.__setattr__(self, "samples", count)
        k = self.caution
        if k is not None:
            ok = isinstance(k, int | float | np.floating) and not isinstance(k, bool)
            if not (ok and math.isfinite(k) and k >= 0):
                raise InputError(f"caution must be a finite number >= 0 or None, got {k!r}")
            object.__setattr__(self, "caution", float(k))

    @property
    def applied_caution(self) -> float | None:
        """The ``k`` that is applied: None for one pass or for the mean of the samples."""
        return None if self.samples == 1 else self.caution

    def probabilities(self, prediction: Any) -> NDArray[np.float32]:
        """The probabilities a frame's costmap is projected from.

        Args:
            prediction: The segmenter's result, made with these ``samples``: ``probs``
                ``(3, H, W)`` (the MC mean with ``samples > 1``) and, with ``samples > 1``,
                ``std`` ``(3, H, W)``.

        Returns:
            ``(3, H, W)`` float32 probabilities [impossible, possible, preferable]: the
            cautious ones of :func:`cautious_probs` when
            :attr:`applied_caution` is set, else ``prediction.probs``.

        Raises:
            ValueError: A caution applies but the prediction has no ``std``.
        """
        k = self.applied_caution
        if k is None:
            return np.asarray(prediction.probs, dtype=np.float32)
        std = getattr(prediction, "std", None)
        if std is None:
            raise InputError(
                f"caution {k!r} needs the MC-dropout spread (prediction.std); the prediction "
                "has none"
            )
        return cautious_probs(prediction.probs, std, k)

    def to_json(self) -> dict[str, Any]:
        """``{"samples": N, "caution": k}`` as the commands record it (k null for one pass)."""
        return {"samples": self.samples, "caution": self.applied_caution}


DEFAULT_SAMPLING = Sampling()
"""One deterministic pass (``Sampling(1, caution=1.0)``)."""
