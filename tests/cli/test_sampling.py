"""--samples / --caution: one Sampling for every command, bounded, messages naming the option."""

import argparse

import pytest

from sevnav.cli.sampling import add_sampling_arguments, caution_from_args, sampling_from_args
from sevnav.costmap import MAX_SAMPLES, Sampling


def _args(*argv):
    parser = argparse.ArgumentParser()
    add_sampling_arguments(parser)
    return parser.parse_args(list(argv))


def test_the_options_give_the_librarys_sampling_and_default():
    assert sampling_from_args(_args()) == Sampling()
    assert sampling_from_args(_args("--samples", "8")) == Sampling(8)  # k = 1, as the library
    assert sampling_from_args(_args("--samples", "8", "--caution", "0")) == Sampling(8, 0.0)
    assert sampling_from_args(_args("--samples", str(MAX_SAMPLES))).samples == 64
    assert caution_from_args(_args()) is None
    assert caution_from_args(_args("--samples", "2", "--caution", "2.5")) == 2.5


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (("--samples", "0"), "--samples must be >= 1 (1 = one pass), got 0"),
        (("--samples", "65"), "--samples must be at most 64, got 65"),
        (("--samples", "100000"), "--samples must be at most 64, got 100000"),
        (("--caution", "1"), "--caution applies with --samples N > 1 only"),
        (("--samples", "2", "--caution", "-1"), "--caution must be a finite number >= 0, got -1"),
        (("--samples", "2", "--caution", "nan"), "--caution must be a finite number >= 0"),
    ],
)
def test_bad_options_name_the_option(argv, message):
    with pytest.raises(ValueError) as info:
        sampling_from_args(_args(*argv))
    assert str(info.value) == message or str(info.value).startswith(message)
