"""Sampling: one frozen value for MC-dropout samples and the caution rule, validated once."""

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from sevnav.costmap import DEFAULT_CAUTION, DEFAULT_SAMPLING, MAX_SAMPLES, Sampling, cautious_probs


def _prediction(spread=True):
    rng = np.random.default_rng(4)
    p = rng.dirichlet((1.0, 2.0, 3.0), size=(5, 7)).transpose(2, 0, 1).astype(np.float32)
    std = rng.uniform(0.0, 0.2, p.shape).astype(np.float32) if spread else None
    return SimpleNamespace(probs=p, std=std)


def test_defaults_are_one_pass_and_the_documented_caution():
    assert DEFAULT_SAMPLING == Sampling() == Sampling(1, DEFAULT_CAUTION)
    assert (Sampling().samples, Sampling().caution, DEFAULT_CAUTION) == (1, 1.0, 1.0)
    assert Sampling().applied_caution is None  # one pass has no spread
    assert Sampling(8).applied_caution == 1.0 and Sampling(8, None).applied_caution is None
    assert Sampling(8, 2).to_json() == {"samples": 8, "caution": 2.0}
    assert Sampling(1, 2.0).to_json() == {"samples": 1, "caution": None}


def test_frozen_hashable_and_normalised():
    s = Sampling(np.int64(4), np.float32(0.5))
    assert type(s.samples) is int and type(s.caution) is float
    assert s == Sampling(4, 0.5) and hash(s) == hash(Sampling(4, 0.5))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.samples = 2  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"samples": 0}, "samples must be an int in \\[1, 64\\]"),
        ({"samples": MAX_SAMPLES + 1}, "got 65"),
        ({"samples": 100000}, "samples must be an int"),
        ({"samples": 2.0}, "samples must be an int"),
        ({"samples": True}, "samples must be an int"),
        ({"samples": "8"}, "samples must be an int"),
        ({"caution": -0.1}, "caution must be a finite number >= 0 or None"),
        ({"caution": math.inf}, "caution must be a finite number"),
        ({"caution": math.nan}, "caution must be a finite number"),
        ({"caution": True}, "caution must be a finite number"),
        ({"caution": "1"}, "caution must be a finite number"),
    ],
)
def test_bad_values_are_refused_on_construction(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        Sampling(**kwargs)


def test_probabilities_apply_the_caution_only_to_samples():
    d = _prediction()
    np.testing.assert_array_equal(Sampling().probabilities(d), d.probs)  # one pass: as given
    np.testing.assert_array_equal(Sampling(8, None).probabilities(d), d.probs)  # the mean
    cautious = Sampling(8, 1.5).probabilities(d)
    np.testing.assert_array_equal(cautious, cautious_probs(d.probs, d.std, 1.5))
    assert (cautious[0] >= d.probs[0]).all() and (cautious[0] > d.probs[0]).any()
    with pytest.raises(ValueError, match="needs the MC-dropout spread"):
        Sampling(8).probabilities(_prediction(spread=False))
    assert Sampling(1).probabilities(_prediction(spread=False)).dtype == np.float32
