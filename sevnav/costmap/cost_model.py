"""The cost model: one value that projection, planning, scoring and the commands agree on.

A :class:`CostModel` holds every number that turns driveability into a path cost:

* ``level_costs``: severity cost of [impossible, possible, preferable], so a cell's cost is
  ``c = Σ p·cost`` of its projected probabilities (``(3 − E) / 2`` with the defaults);
* the lethal rule of the ground projection: a cell that aggregates image pixels is lethal when
  at least ``lethal_share`` of them have ``P(impossible) ≥ lethal_probability``; a cell finer
  than a pixel when its interpolated ``P(impossible) ≥ lethal_probability``;
* the path cost ``J = ∫ (length_weight + c(s)) ds`` [m], with unknown cells at
  ``unknown_cost`` (``None`` forbids them) and lethal cells forbidden.

It is frozen and validated on construction; :meth:`CostModel.to_json` and
:meth:`CostModel.from_json` round-trip it through the JSON the commands write.

Example:
    >>> model = CostModel(length_weight=0.2, unknown_cost=None)
    >>> CostModel.from_json(model.to_json()) == model
    True
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from numbers import Real
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sevnav.errors import InputError
from sevnav.levels import DEFAULT_LEVEL_COSTS, LEVEL_NAMES, cost_from_levels, level_bins
from sevnav.levels import severity_cost as _severity_cost

__all__ = ["DEFAULT_COST_MODEL", "CostModel", "resolve_cost_model"]


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, Real | np.floating | np.integer):
        raise InputError(f"{name} must be a number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise InputError(f"{name} must be finite, got {value!r}")
    return out


@dataclass(frozen=True)
class CostModel:
    """How driveability becomes cost, which cells are lethal, and what a path costs.

    Attributes:
        length_weight: Cost per metre added everywhere in J [1/m · m], finite, ≥ 0.
        unknown_cost: Severity cost of unknown cells in J, finite, ≥ 0; ``None`` forbids them.
        level_costs: Severity cost of [impossible, possible, preferable], each in [0, 1] and
            non-increasing (a more driveable level never costs more).
        lethal_share: Share of a cell's pixels with ``P(impossible) ≥ lethal_probability``
            that makes it lethal, in (0, 1].
        lethal_probability: Per-pixel ``P(impossible)`` threshold of the lethal rule, in (0, 1].

    Raises:
        ValueError: A field that is not a finite number in its range.
    """

    length_weight: float = 0.1
    unknown_cost: float | None = 1.0
    level_costs: tuple[float, float, float] = DEFAULT_LEVEL_COSTS
    lethal_share: float = 0.25
    lethal_probability: float = 0.5

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        weight = _number("length_weight", self.length_weight)
        if weight < 0.0:
            raise InputError(f"length_weight must be >= 0, got {self.length_weight!r}")
        set_(self, "length_weight", weight)
        if self.unknown_cost is not None:
            unknown = _number("unknown_cost", self.unknown_cost)
            if unknown < 0.0:
                raise InputError(
                    f"unknown_cost must be >= 0 or None (forbidden), got {self.unknown_cost!r}"
                )
            set_(self, "unknown_cost", unknown)
        costs = self.level_costs
        if isinstance(costs, str | bytes | Mapping) or not isinstance(costs, Sequence):
            raise InputError(f"level_costs must be 3 numbers, got {costs!r}")
        if len(costs) != 3:
            raise InputError(f"level_costs must be 3 numbers {LEVEL_NAMES}, got {costs!r}")
        values = tuple(
            _number(f"level_costs[{n}]", c) for n, c in zip(LEVEL_NAMES, costs, strict=True)
        )
        if not all(0.0 <= c <= 1.0 for c in values):
            raise InputError(f"level_costs must lie in [0, 1], got {costs!r}")
        if not values[0] >= values[1] >= values[2]:
            raise InputError(
                "level_costs must not increase from impossible to preferable, got "
                f"{dict(zip(LEVEL_NAMES, values, strict=True))}"
            )
        set_(self, "level_costs", values)
        for name in ("lethal_share", "lethal_probability"):
            value = _number(name, getattr(self, name))
            if not 0.0 < value <= 1.0:
                raise InputError(f"{name} must be in (0, 1], got {getattr(self, name)!r}")
            set_(self, name, value)

    # -- what the model computes ----------------------------------------------------------------

    def severity(self, probs: ArrayLike) -> NDArray[np.float32]:
        """Severity cost ``Σ p·cost`` of ``(3, ...)`` probabilities, in [0, 1]; NaN stays NaN."""
        return _severity_cost(probs, self.level_costs)

    def level_cost_map(self, levels: ArrayLike) -> NDArray[np.float32]:
        """Severity cost of a uint8 level map, 0 → NaN (:func:`sevnav.levels.cost_from_levels`)."""
        return cost_from_levels(levels, self.level_costs)

    @property
    def level_bins(self) -> tuple[tuple[str, float, float], ...]:
        """``(name, low, high)`` bins of the nearest level (:func:`sevnav.levels.level_bins`)."""
        return level_bins(self.level_costs)

    # -- JSON -----------------------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (``json.dumps`` it as is); ``unknown_cost`` None is JSON ``null``.

        Example:
            >>> CostModel().to_json()["level_costs"]
            {'impossible': 1.0, 'possible': 0.5, 'preferable': 0.0}
        """
        return {
            "length_weight": self.length_weight,
            "unknown_cost": self.unknown_cost,
            "level_costs": dict(zip(LEVEL_NAMES, self.level_costs, strict=True)),
            "lethal_share": self.lethal_share,
            "lethal_probability": self.lethal_probability,
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any] | str) -> CostModel:
        """Read what :meth:`to_json` wrote (a dict, or its JSON text); missing keys default.

        Raises:
            ValueError: Not a JSON object, an unknown key, or an invalid value.
        """
        if isinstance(data, str):
            try:
                data = json.loads(data)
            except json.JSONDecodeError as exc:
                raise InputError(f"cost model is not valid JSON: {exc}") from None
            except RecursionError:
                raise InputError("cost model JSON is nested too deeply") from None
        if not isinstance(data, Mapping):
            raise InputError(f"cost model must be a JSON object, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InputError(
                f"unknown cost model key(s) {', '.join(map(repr, unknown))}; "
                f"valid keys: {', '.join(sorted(known))}"
            )
        kwargs = dict(data)
        costs = kwargs.get("level_costs")
        if isinstance(costs, Mapping):
            extra = sorted(set(costs) - set(LEVEL_NAMES))
            if extra or len(costs) != 3:
                raise InputError(
                    f"level_costs must name the levels {', '.join(LEVEL_NAMES)}, got {list(costs)}"
                )
            kwargs["level_costs"] = tuple(costs[name] for name in LEVEL_NAMES)
        elif isinstance(costs, list):
            kwargs["level_costs"] = tuple(costs)
        return cls(**kwargs)


DEFAULT_COST_MODEL = CostModel()
"""The defaults: length weight 0.1, unknown cost 1, level costs (1, 0.5, 0), lethal 25 % / 0.5."""


def resolve_cost_model(cost_model: CostModel | None = None) -> CostModel:
    """The cost model of a call that accepts ``cost_model=``: the given one, or the default.

    Args:
        cost_model: The caller's model; None = :data:`DEFAULT_COST_MODEL`.

    Returns:
        The model (validated on its construction).

    Raises:
        ValueError: ``cost_model`` is not a :class:`CostModel`.

    Example:
        >>> resolve_cost_model() is DEFAULT_COST_MODEL
        True
    """
    if cost_model is None:
        return DEFAULT_COST_MODEL
    if not isinstance(cost_model, CostModel):
        raise InputError(f"cost_model must be a CostModel, got {type(cost_model).__name__}")
    return cost_model
