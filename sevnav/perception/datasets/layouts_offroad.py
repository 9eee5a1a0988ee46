"""On-disk layouts of the off-road datasets: which files make a split, and frame names.

Each function takes the dataset root and a split name and returns the split's samples, sorted
by label path. Frame names: ycor the frame folder (``iid000839``); rugd the file stem
(``creek_00001``); the others the label's path inside the split's label folder (RELLIS-3D: inside
the root) with ``"/"`` → ``"_"`` and the suffix dropped.
"""

from __future__ import annotations

from pathlib import Path

from sevnav.errors import InputError

from .frame import Sample
from .pairing import label_name, pair_labels, require_dir, require_split, strip_end

__all__ = [
    "RUGD_SPLITS",
    "freiburg_samples",
    "rellis_samples",
    "rugd_samples",
    "tas500_samples",
    "ycor_samples",
]

# RUGD's sequence split, hard-coded in the paper's loader.
RUGD_SPLITS: dict[str, tuple[str, ...]] = {
    "train": (
        "park-2",
        "trail",
        "trail-3",
        "trail-4",
        "trail-6",
        "trail-9",
        "trail-10",
        "trail-11",
        "trail-12",
        "trail-14",
        "trail-15",
        "village",
    ),
    "val": ("park-8", "trail-5"),
    "test": ("creek", "park-1", "trail-7", "trail-13"),
}


def ycor_samples(root: Path, split: str) -> list[Sample]:
    """YCOR (``yamaha_v0``): ``<split>/iidNNNNNN/rgb.jpg`` + ``<split>/iidNNNNNN/labels.png``."""
    split_dir = require_split(root, split, "ycor")
    return pair_labels(
        "ycor", split_dir, "*/labels.png", lambda p: [p.parent / "rgb"], lambda p: p.parent.name
    )


def rugd_samples(root: Path, split: str) -> list[Sample]:
    """RUGD: ``RUGD_frames-with-annotations/<seq>/<stem>.png`` images.

    Labels ``RUGD_annotations/<seq>/<stem>.png`` (colour-coded). Splits: the paper's sequence
    split ``train`` / ``val`` / ``test`` (``RUGD_SPLITS``) and ``all`` (every sequence present).
    """
    label_root = require_dir(root / "RUGD_annotations", "rugd", "label folder")
    image_root = root / "RUGD_frames-with-annotations"
    if split == "all":
        sequences = [p.name for p in sorted(label_root.iterdir()) if p.is_dir()]
    elif split in RUGD_SPLITS:
        sequences = sorted(RUGD_SPLITS[split])
        missing = [s for s in sequences if not (label_root / s).is_dir()]
        if missing:
            raise FileNotFoundError(
                f"rugd: split {split!r} needs the sequence folders {missing} in {label_root}"
            )
    else:
        raise InputError(
            f"rugd: split must be one of {[*RUGD_SPLITS, 'all']} (the paper's sequence split), "
            f"got {split!r}"
        )
    if not sequences:
        raise InputError(f"rugd: no sequence folders in {label_root}")
    samples: list[Sample] = []
    for seq in sequences:

        def image_bases(p: Path, seq: str = seq) -> list[Path]:
            return [image_root / seq / p.stem]

        samples += pair_labels("rugd", label_root / seq, "*.png", image_bases, lambda p: p.stem)
    return samples


def tas500_samples(root: Path, split: str) -> list[Sample]:
    """TAS500 v1.1: ``<split>/*.png`` images + ``<split>_labels_ids/*.png`` labels."""
    label_dir = root / f"{split}_labels_ids"
    if not label_dir.is_dir():
        found = sorted(p.name[: -len("_labels_ids")] for p in root.glob("*_labels_ids"))
        raise FileNotFoundError(
            f"tas500: expected the label folder {label_dir}, found no such folder; "
            f"available splits: {found or 'none'}"
        )
    return pair_labels("tas500", label_dir, "*.png", lambda p: [root / split / p.stem])


def freiburg_samples(root: Path, split: str) -> list[Sample]:
    """Freiburg Forest: ``<split>/rgb/<stem>.jpg`` images + ``<split>/GT_color/*.png`` labels.

    A label ``<x>_mask.png`` pairs with the image ``<x>_Clipped.jpg`` when no ``<x>_mask``
    image exists.
    """
    split_dir = require_split(root, split, "freiburg")
    label_dir = require_dir(split_dir / "GT_color", "freiburg", "GT_color label folder")

    def bases(p: Path) -> list[Path]:
        rgb = split_dir / "rgb"
        return [rgb / p.stem, rgb / (strip_end(p.stem, "_mask") + "_Clipped")]

    return pair_labels("freiburg", label_dir, "*.png", bases)


def _rellis_list(root: Path, split: str) -> list[Sample]:
    lst = root / f"{split}.lst"
    if not lst.is_file():
        found = sorted(p.stem for p in root.glob("*.lst"))
        raise FileNotFoundError(
            f"rellis: expected the split list {lst} (lines 'IMAGE LABEL' relative to the root) "
            f"or split 'all'; available lists: {found or 'none'}"
        )
    samples: list[Sample] = []
    for n, line in enumerate(lst.read_text(encoding="utf-8").splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != 2:
            raise InputError(f"{lst}:{n}: expected 'IMAGE LABEL' paths, got {line.strip()!r}")
        image, label = root / parts[0], root / parts[1]
        for path in (image, label):
            if not path.is_file():
                raise FileNotFoundError(f"{lst}:{n}: expected a file at {path}, found none")
        samples.append(Sample(image, label, label_name(Path(parts[1]))))
    if not samples:
        raise InputError(f"rellis: split list {lst} names no frames")
    return sorted(samples, key=lambda s: s.label.relative_to(root).as_posix())


def rellis_samples(root: Path, split: str) -> list[Sample]:
    """RELLIS-3D (root ``Rellis-3D``): ``<seq>/pylon_camera_node/<stem>.jpg`` images.

    Labels ``<seq>/pylon_camera_node_label_id/<stem>.png``. Splits: the official image split
    lists ``<split>.lst`` at the root (``train``, ``val``, ``test``) and ``all`` (every sequence).
    """
    if split != "all":
        return _rellis_list(root, split)
    return pair_labels(
        "rellis",
        root,
        "*/pylon_camera_node_label_id/*.png",
        lambda p: [p.parent.parent / "pylon_camera_node" / p.stem],
    )
