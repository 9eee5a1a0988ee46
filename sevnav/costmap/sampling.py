"""MC-dropout sampling and its caution rule: one frozen value, one default, for every entry point.

A :class:`Sampling` says how a frame's probabilities are made before they are projected:

* ``samples``: forward passes of the model, 1 = one deterministic pass, ``N > 1`` = N
  Monte-Carlo dropout passes, at most :data:`MAX_SAMPLES`;
* ``caution``: with ``samples > 1``, ``k`` of the cautious rule
  (:func:`~sevnav.costmap.cautious.cautious_probs`: lethal where ``p̄1 + k·σ1`` reaches the
  lethal probability), default :data:`~sevnav.costmap.cautious.DEFAULT_CAUTION` (1); ``None``
  projects the mean of the samples instead. One pass has no spread, so the rule does not
  apply to it.

:func:`sevnav.pipeline.plan_from_frame`, :func:`sevnav.pipeline.costmap_from_frame`, the replay
environment's model predictor and the commands' ``--samples N [--caution K]`` all take this
value with this default, so the same frame gives the same costmap whichever entry point it
takes.

Example:
    >>> Sampling(8).caution, Sampling().applied_caution
    (1.0, None)
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sevnav.costmap.cautious import DEFAULT_CAUTION, cautious_probs
from sevnav.errors import InputError

__all__ = ["DEFAULT_SAMPLING", "MAX_SAMPLES", "Sampling"]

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
            cautious ones of :func:`~sevnav.costmap.cautious.cautious_probs` when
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
