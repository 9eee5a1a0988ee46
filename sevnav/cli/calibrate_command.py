r"""``sevnav calibrate``: fit a model file's softmax temperature on held-out labelled frames.

Example::

    sevnav calibrate --weights runs/lw/best.pt --out model.pt \
        --datasets camvid:DATA/camvid:val,ycor:DATA/yamaha_v0:train --holdout 0.1

Writes a copy of the model file whose ``meta`` holds ``temperature`` (used by
``Segmenter.load``) and the fit's numbers; prints them. See :mod:`sevnav.perception.calibration`.
With ``--batchnorm-frames N`` it first re-estimates the BatchNorm running statistics with
dropout off on up to N frames of each split (:mod:`sevnav.perception.batchnorm`): with
``--holdout``, frames the training run trained on, so the hold-out stays unseen; without it,
the same frames the temperature is fitted on.

``--objective costmap`` keeps the NLL fit as the centre of a ladder of temperatures (0.5× to 8×
in steps of 2^(1/4)) and writes the one whose costmaps best trade the two grid metrics on the
same frames (:mod:`sevnav.sim_env.operating_point`): a temperature for the costmap's lethal
rule rather than for the probabilities' likelihood. The argmax levels do not change.
``--temperature T`` writes T instead of the fitted temperature (e.g. a more cautious point of the
costmap table); the report keeps the fit as ``fitted_temperature``.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from typing import Any

from sevnav.cli.errors import EXIT_OK, setup_logging
from sevnav.errors import InputError

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``calibrate`` options to ``parser``."""
    parser.add_argument("--weights", required=True, metavar="FILE", help="model file to calibrate")
    parser.add_argument("--out", required=True, metavar="FILE", help="calibrated model file")
    parser.add_argument(
        "--datasets",
        action="append",
        required=True,
        metavar="NAME:ROOT:SPLIT[,...]",
        help="labelled splits to fit on (comma-separated or repeated)",
    )
    parser.add_argument(
        "--holdout",
        type=float,
        default=None,
        metavar="F",
        help="use only the frames `sevnav train --val-fraction F` held out of each split",
    )
    parser.add_argument("--pixels-per-frame", type=int, default=4000, metavar="N")
    parser.add_argument(
        "--half-weights",
        action="store_true",
        help="store the parameters as float16 (half the file; BatchNorm statistics stay float32)",
    )
    parser.add_argument(
        "--batchnorm-frames",
        type=int,
        default=0,
        metavar="N",
        help="first re-estimate the BatchNorm statistics, dropout off, on up to N frames per "
        "split (with --holdout: of the frames not held out), evenly spaced (default 0: keep)",
    )
    parser.add_argument(
        "--objective",
        choices=("nll", "costmap"),
        default="nll",
        help="what the temperature minimises: the level NLL (default), or the grid metrics' "
        "errors of the costmaps (far_lethal / FAR + near_missed / NEAR, mean over splits)",
    )
    parser.add_argument(
        "--tolerances",
        type=float,
        nargs=2,
        default=(0.10, 0.20),
        metavar=("FAR", "NEAR"),
        help="scales of far_lethal and near_missed in --objective costmap (default 0.10 0.20)",
    )
    parser.add_argument(
        "--temperature",
        type=float,
        default=None,
        metavar="T",
        help="write this temperature instead of the fitted one (e.g. another point of the "
        "--objective costmap table); the report still gives the fit",
    )
    parser.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> int:
    """Run ``sevnav calibrate`` with parsed arguments; returns the exit code."""
    import numpy as np

    from sevnav.files import json_safe
    from sevnav.perception import Frame, Segmenter, open_dataset
    from sevnav.perception.calibration import (
        collect_logits,
        fit_temperature,
        lethal_recall,
        level_nll,
    )
    from sevnav.perception.checkpoint import load_model, save_model
    from sevnav.perception.training.data import holdout_frames, parse_dataset_specs

    setup_logging()
    if args.pixels_per_frame < 1:
        raise InputError(f"--pixels-per-frame must be >= 1, got {args.pixels_per_frame}")
    if args.batchnorm_frames < 0:
        raise InputError(f"--batchnorm-frames must be >= 0, got {args.batchnorm_frames}")
    if args.temperature is not None and not (
        math.isfinite(args.temperature) and args.temperature > 0
    ):
        raise InputError(f"--temperature must be a finite number > 0, got {args.temperature}")
    if not all(math.isfinite(t) and t > 0 for t in args.tolerances):
        raise InputError(
            "--tolerances must be finite numbers > 0, got " + " ".join(map(str, args.tolerances))
        )
    specs = parse_dataset_specs(args.datasets)
    model, info = load_model(args.weights)
    input_size = tuple(info["config"]["input_size"])
    batchnorm = None
    if args.batchnorm_frames:
        model, batchnorm = _reestimate_batchnorm(model, input_size, specs, args)
    segmenter = Segmenter.from_model(model, (int(input_size[0]), int(input_size[1])))
    logits, targets = [], []
    fitted: list[tuple[str, str, Sequence[Frame]]] = []
    for spec in specs:
        frames: Sequence[Frame] = open_dataset(spec.name, spec.root, split=spec.split)
        if args.holdout is not None:
            frames = holdout_frames(frames, args.holdout, dataset=spec.name, split=spec.split)
        fitted.append((str(spec), spec.name, frames))
        z, t = collect_logits(
            segmenter, frames, pixels_per_frame=args.pixels_per_frame, seed=args.seed
        )
        if not np.isfinite(z).all():
            raise InputError(
                f"--weights {args.weights}: the model gives NaN or infinite logits on {spec}"
            )
        logits.append(z)
        targets.append(t)
    z, t = np.concatenate(logits), np.concatenate(targets)
    temperature = nll_temperature = fit_temperature(z, t)
    if not (math.isfinite(nll_temperature) and nll_temperature > 0):
        raise InputError(f"--weights {args.weights}: no temperature fits (got {nll_temperature!r})")
    costmap_fit = None
    if args.objective == "costmap":
        from sevnav.sim_env.operating_point import fit_costmap_temperature, temperature_ladder

        costmap_fit = fit_costmap_temperature(
            segmenter,
            fitted,
            temperatures=temperature_ladder(nll_temperature),
            tolerances=tuple(args.tolerances),
        )
        temperature = costmap_fit.temperature
    fitted_temperature = temperature
    if args.temperature is not None:
        temperature = float(args.temperature)

    report = {
        "temperature": temperature,
        "objective": args.objective,
        **({} if args.temperature is None else {"fitted_temperature": fitted_temperature}),
        "nll_temperature": nll_temperature,
        "pixels": int(len(t)),
        "nll_before": level_nll(z, t, 1.0),
        "nll_after": level_nll(z, t, temperature),
        "impossible_p_ge_0.5_before": lethal_recall(z, t, 1.0),
        "impossible_p_ge_0.5_after": lethal_recall(z, t, temperature),
        "datasets": [str(s) for s in specs],
        "holdout": args.holdout,
        **({} if batchnorm is None else {"batchnorm": batchnorm}),
    }
    if costmap_fit is not None:
        report["costmap_fit"] = {
            "tolerances": list(args.tolerances),
            "objective": costmap_fit.objective,
            "table": costmap_fit.table,
        }
    report = json_safe(report)  # NaN (an empty grid band) → null
    meta = dict(info.get("meta") or {})
    meta["temperature"] = temperature
    meta["calibration"] = report
    save_model(args.out, model, input_size=input_size, meta=meta, half_weights=args.half_weights)
    print(json.dumps(report, indent=2, allow_nan=False))
    return EXIT_OK


def _reestimate_batchnorm(
    model: Any, input_size: tuple[int, ...], specs: Sequence[Any], args: argparse.Namespace
) -> tuple[Any, dict[str, Any]]:
    """A copy of ``model`` with BatchNorm statistics re-estimated on frames of ``specs``.

    Returns the model and a record of the frames used.
    """
    from sevnav.perception import Segmenter, open_dataset
    from sevnav.perception.batchnorm import evenly_spaced, interleave, reestimate_batchnorm
    from sevnav.perception.training.data import trained_frames

    splits, picks = [], []
    for spec in specs:
        frames: Sequence[Any] = open_dataset(spec.name, spec.root, split=spec.split)
        if args.holdout is not None:
            frames = trained_frames(frames, args.holdout, dataset=spec.name, split=spec.split)
        keep = evenly_spaced(len(frames), args.batchnorm_frames)  # deterministic
        splits.append(frames)
        picks.append([(len(splits) - 1, i) for i in keep])
    segmenter = Segmenter.from_model(model, (int(input_size[0]), int(input_size[1])), bf16=False)
    images = (splits[k][i].image for k, i in interleave(*picks))  # read as they are used
    used = reestimate_batchnorm(segmenter, images)  # updates the segmenter's own copy
    return segmenter.model, {
        "frames": used,
        "frames_per_split": {str(s): len(p) for s, p in zip(specs, picks, strict=True)},
        "frames_from": "not held out" if args.holdout is not None else "the fitted frames",
        "dropout": "off",
    }
