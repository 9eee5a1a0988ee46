r"""Evaluate model files on the validation splits and print the paper's metrics as Markdown.

Validation splits (as the bundled model and the ablation were trained): CamVid ``val``,
the 10 % hold-outs of IDD-Lite ``train`` and YCOR ``train`` (``sevnav train --val-fraction
0.1``; the same frames as ``sevnav evaluate --holdout 0.1``), and the synthetic ``val`` split
written by ``examples/make_examples.py --dataset``.

Usage::

    python benchmarks/evaluate_models.py --data ../shared/data --synthetic runs/synthetic \
        --model bundled=sevnav/perception/weights/default.pt --model onehot=runs/a/best.pt

``--max-frames N`` evaluates the first N frames of each set only (a quick check).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from sevnav.perception import Segmenter, open_dataset
from sevnav.perception.evaluation import evaluate
from sevnav.perception.training.data import holdout_frames

KEYS = ("R", "Rw", "P", "Pw", "MS", "RMSE")


def validation_sets(data: Path, synthetic: Path | None) -> dict[str, object]:
    """The validation frames by label, read lazily."""
    sets: dict[str, object] = {"camvid val": open_dataset("camvid", data / "camvid", "val")}
    for name, folder in (("idd-lite", "idd20k_lite"), ("ycor", "yamaha_v0")):
        frames = open_dataset(name, data / folder, "train")
        sets[f"{name} train hold-out"] = holdout_frames(frames, 0.1, dataset=name, split="train")
    if synthetic is not None:
        sets["synthetic val"] = open_dataset("folder", synthetic, "val")
    return sets


def main() -> None:
    """Evaluate every ``--model`` on every validation set."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="folder of the real datasets")
    parser.add_argument("--synthetic", type=Path, help="synthetic folder dataset")
    parser.add_argument("--model", action="append", required=True, metavar="LABEL=FILE")
    parser.add_argument("--json", type=Path, help="also write all metrics here")
    parser.add_argument(
        "--max-frames", type=int, default=None, metavar="N", help="first N frames of each set"
    )
    args = parser.parse_args()
    sets = validation_sets(args.data, args.synthetic)
    results: dict[str, dict[str, dict[str, float]]] = {}
    print("| model | validation set | images | " + " | ".join(KEYS) + " |")
    print("|---|---|---|" + "---|" * len(KEYS))
    for spec in args.model:
        label, _, path = spec.partition("=")
        segmenter = Segmenter.load(path)
        for set_name, frames in sets.items():
            m = evaluate(segmenter, frames, limit=args.max_frames, progress=False)
            results.setdefault(label, {})[set_name] = m
            cells = [
                "n/a" if math.isnan(m[k]) else (f"{m[k]:.3f}" if k == "RMSE" else f"{m[k]:.1%}")
                for k in KEYS
            ]
            print(f"| {label} | {set_name} | {m['n_images']} | " + " | ".join(cells) + " |")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, default=float) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
