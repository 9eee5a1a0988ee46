"""On-disk layouts of the road-scene datasets: which files make a split, and frame names.

Each function takes the dataset root and a split name and returns the split's samples, sorted
by label path. Frame names: camvid the file stem; idd-lite ``<seq>_<frame>``; the others the
label's path inside the split's label folder with ``"/"`` → ``"_"`` and the suffix dropped
(ACDC prefixes the condition, whose folder lies above the split).
"""

from __future__ import annotations

from pathlib import Path

from sevnav.errors import InputError

from .frame import Sample
from .pairing import (
    available_splits,
    label_name,
    pair_labels,
    require_dir,
    require_split,
    strip_end,
)

__all__ = [
    "acdc_samples",
    "bdd_samples",
    "camvid_samples",
    "cityscapes_samples",
    "idd_lite_samples",
    "idd_samples",
    "kitti_samples",
    "mapillary_samples",
    "wilddash_samples",
]


def camvid_samples(root: Path, split: str) -> list[Sample]:
    """CamVid, SegNet layout: ``<split>/*.png`` images, ``<split>annot/*.png`` labels."""
    image_dir, label_dir = root / split, root / f"{split}annot"
    if not (image_dir.is_dir() and label_dir.is_dir()):
        found = sorted(
            p.name[: -len("annot")]
            for p in root.glob("*annot")
            if p.is_dir() and (root / p.name[: -len("annot")]).is_dir()
        )
        raise FileNotFoundError(
            f"camvid: split {split!r} needs the folders {image_dir} and {label_dir}; "
            f"available splits: {found or 'none'}"
        )
    return pair_labels(
        "camvid", label_dir, "*.png", lambda p: [image_dir / p.stem], lambda p: p.stem
    )


def idd_lite_samples(root: Path, split: str) -> list[Sample]:
    """IDD-Lite: ``leftImg8bit/<split>/<seq>/<frame>_image.jpg`` images.

    Labels ``gtFine/<split>/<seq>/<frame>_label.png``; names ``<seq>_<frame>``.
    """
    label_dir = require_split(
        require_dir(root / "gtFine", "idd-lite", "label folder"), split, "idd-lite"
    )
    image_dir = root / "leftImg8bit" / split

    def bases(p: Path) -> list[Path]:
        return [image_dir / p.parent.name / (strip_end(p.stem, "_label") + "_image")]

    return pair_labels(
        "idd-lite",
        label_dir,
        "*/*_label.png",
        bases,
        lambda p: f"{p.parent.name}_{strip_end(p.stem, '_label')}",
    )


def _cityscapes_like(
    dataset: str, image_dir: Path, label_dir: Path, label_end: str, image_end: str
) -> list[Sample]:
    def bases(p: Path) -> list[Path]:
        return [image_dir / p.parent.name / (strip_end(p.stem, label_end) + image_end)]

    return pair_labels(dataset, label_dir, f"*/*{label_end}.png", bases)


def cityscapes_samples(root: Path, split: str) -> list[Sample]:
    """Cityscapes: ``leftImg8bit/<split>/<city>/<stem>_leftImg8bit.png`` images.

    Labels ``gtFine/<split>/<city>/<stem>_gtFine_labelIds.png``.
    """
    label_dir = require_split(
        require_dir(root / "gtFine", "cityscapes", "label folder"), split, "cityscapes"
    )
    return _cityscapes_like(
        "cityscapes", root / "leftImg8bit" / split, label_dir, "_gtFine_labelIds", "_leftImg8bit"
    )


def idd_samples(root: Path, split: str) -> list[Sample]:
    """IDD: ``leftImg8bit/<split>/<seq>/<stem>_leftImg8bit.{png,jpg}`` images.

    Labels ``gtFine/<split>/<seq>/<stem>_gtFine_labelColors.png`` (colour-coded).
    """
    label_dir = require_split(require_dir(root / "gtFine", "idd", "label folder"), split, "idd")
    return _cityscapes_like(
        "idd", root / "leftImg8bit" / split, label_dir, "_gtFine_labelColors", "_leftImg8bit"
    )


def kitti_samples(root: Path, split: str) -> list[Sample]:
    """KITTI semantics (root ``data_semantics``): ``<split>/image_2/*.png`` images.

    Labels ``<split>/semantic/*.png`` (Cityscapes labelIds); the split is ``training``.
    """
    split_dir = require_split(root, split, "kitti")
    label_dir = require_dir(split_dir / "semantic", "kitti", "labelId folder")
    return pair_labels("kitti", label_dir, "*.png", lambda p: [split_dir / "image_2" / p.stem])


def acdc_samples(root: Path, split: str) -> list[Sample]:
    """ACDC, all conditions: ``rgb_anon/<cond>/<split>/<seq>/<stem>_rgb_anon.png`` images.

    Labels ``gt/<cond>/<split>/<seq>/<stem>_gt_labelIds.png``; names
    ``<cond>_<seq>_<stem>_gt_labelIds``.
    """
    gt = require_dir(root / "gt", "acdc", "label folder")
    conditions = [c for c in sorted(gt.iterdir()) if (c / split).is_dir()]
    if not conditions:
        found = sorted(
            {s.name for c in gt.iterdir() if c.is_dir() for s in c.iterdir() if s.is_dir()}
        )
        raise FileNotFoundError(
            f"acdc: no condition under {gt} has a split folder {split!r}; "
            f"available: {found or 'none'}"
        )
    samples: list[Sample] = []
    for cond in conditions:
        label_dir = cond / split
        image_dir = root / "rgb_anon" / cond.name / split

        def bases(p: Path, image_dir: Path = image_dir) -> list[Path]:
            return [image_dir / p.parent.name / (strip_end(p.stem, "_gt_labelIds") + "_rgb_anon")]

        def name(p: Path, label_dir: Path = label_dir, cond: str = cond.name) -> str:
            return f"{cond}_{label_name(p.relative_to(label_dir))}"

        samples += pair_labels("acdc", label_dir, "*/*_gt_labelIds.png", bases, name)
    return samples


def bdd_samples(root: Path, split: str) -> list[Sample]:
    """BDD100K 10k: ``labels/sem_seg/masks/<split>/*.png`` + ``images/10k/<split>/*.jpg``.

    The older release layout ``seg/labels/<split>/*_train_id.png`` + ``seg/images/<split>/*.jpg``
    is read too.
    """
    new, old = root / "labels" / "sem_seg" / "masks", root / "seg" / "labels"
    if (new / split).is_dir():
        image_dir = root / "images" / "10k" / split
        return pair_labels("bdd", new / split, "*.png", lambda p: [image_dir / p.stem])
    if (old / split).is_dir():
        image_dir = root / "seg" / "images" / split
        return pair_labels(
            "bdd",
            old / split,
            "*_train_id.png",
            lambda p: [image_dir / strip_end(p.stem, "_train_id")],
        )
    found = sorted({*available_splits(new), *available_splits(old)})
    raise FileNotFoundError(
        f"bdd: expected split folder {new / split} (or, older release, {old / split}), "
        f"found neither; available: {found or 'none'}"
    )


def mapillary_samples(root: Path, split: str) -> list[Sample]:
    """Mapillary Vistas v2.0: ``<split>/images/*.jpg`` + ``<split>/v2.0/labels/*.png``."""
    split_dir = require_split(root, split, "mapillary")
    label_dir = require_dir(split_dir / "v2.0" / "labels", "mapillary", "v2.0 label folder")
    return pair_labels("mapillary", label_dir, "*.png", lambda p: [split_dir / "images" / p.stem])


def wilddash_samples(root: Path, split: str) -> list[Sample]:
    """WildDash 2 (``wd_public_02``): ``images/*.jpg`` + ``labels/*.png``; one split, ``all``."""
    if split != "all":
        raise InputError(
            f"wilddash: the public WildDash 2 set has one split, 'all' (every labelled frame), "
            f"got {split!r}"
        )
    label_dir = require_dir(root / "labels", "wilddash", "label folder")
    return pair_labels("wilddash", label_dir, "*.png", lambda p: [root / "images" / p.stem])
