"""Augmentation pipelines for training and validation (albumentations).

The training recipe is the paper's: every random transform fires
with probability 0.5 —

1. ``Resize`` to the input size (always);
2. photometric: ``RandomToneCurve(scale=0.1)`` and, for gray models,
   ``RandomBrightnessContrast(0.4, 0.4, brightness_by_max=False)``; for RGB models
   ``ColorJitter(0.4, 0.4, 0.4, 0.4)`` instead;
3. geometric: ``GridDistortion(num_steps=3)``, ``Perspective(scale=(0.05, 0.15))``,
   ``Rotate(limit=10)``, a random crop of ``r·H × r·W`` with ``r ~ U(0.8, 0.9)`` (resized back),
   ``HorizontalFlip``;
4. ``ToGray`` for gray models (always: it is the input format, not an augmentation, so a gray model
   never sees a raw red channel);
5. ``Resize`` to the input size again (always).

Masks (level maps or class maps) are transformed with nearest-neighbour interpolation, and every
pixel a geometric transform brings in from outside the image is filled with the mask's *void*
value (0 in level maps, 255 in class maps) — never with a real class, which was a bug of the
original code (Perspective padded BDD and TAS500 masks with a real class id). Image padding is 0.

Validation and test use ``Resize`` (+ ``ToGray``) only.
"""

from __future__ import annotations

import albumentations as A
import cv2
import numpy as np
from numpy.typing import NDArray

from sevnav.errors import InputError

__all__ = ["apply_transform", "train_transform", "val_transform"]

#: Crop side ratio range of the paper's random crop.
CROP_RATIO = (0.8, 0.9)


def _check_size(input_size: tuple[int, int]) -> tuple[int, int]:
    if len(input_size) != 2 or min(int(s) for s in input_size) < 8:
        raise InputError(f"input_size must be (height, width) of at least 8 px, got {input_size!r}")
    return int(input_size[0]), int(input_size[1])


def _check_void(void: int) -> int:
    if not 0 <= int(void) <= 255:
        raise InputError(f"void must be a uint8 mask value in 0..255, got {void!r}")
    return int(void)


def train_transform(
    *, input_size: tuple[int, int] = (240, 480), rgb: bool = False, void: int = 0
) -> A.Compose:
    """Build the paper's training augmentation.

    Args:
        input_size: Model input ``(height, width)`` [px]; the output size of every sample.
        rgb: Keep 3 colour channels (``ColorJitter``); otherwise convert to one gray channel
            (``RandomBrightnessContrast`` + ``ToGray``).
        void: Mask value used for pixels brought in from outside the image (0 for level maps,
            255 for class maps).

    Returns:
        A ``Compose`` taking ``image`` (H, W, 3) uint8 RGB and ``mask`` (H, W) uint8; it returns
        ``image`` (h, w, 3) uint8 (rgb) or (h, w) uint8 (gray) and ``mask`` (h, w) uint8 at
        ``input_size``.

    Raises:
        ValueError: If ``input_size`` or ``void`` is out of range.
    """
    height, width = _check_size(input_size)
    void = _check_void(void)
    nearest = cv2.INTER_NEAREST
    pad = {"border_mode": cv2.BORDER_CONSTANT, "fill": 0, "fill_mask": void}
    photometric: list[A.BasicTransform] = [A.RandomToneCurve(scale=0.1, p=0.5)]
    if rgb:
        photometric.append(A.ColorJitter(0.4, 0.4, 0.4, 0.4, p=0.5))
    else:
        photometric.append(A.RandomBrightnessContrast(0.4, 0.4, brightness_by_max=False, p=0.5))
    low, high = (int(round(r * height)) for r in CROP_RATIO)
    geometric: list[A.BasicTransform] = [
        A.GridDistortion(num_steps=3, mask_interpolation=nearest, p=0.5, **pad),
        A.Perspective(scale=(0.05, 0.15), mask_interpolation=nearest, p=0.5, **pad),
        A.Rotate(limit=10, mask_interpolation=nearest, p=0.5, **pad),
        A.RandomSizedCrop(
            min_max_height=(low, high),
            size=(height, width),
            w2h_ratio=width / height,
            mask_interpolation=nearest,
            p=0.5,
        ),
        A.HorizontalFlip(p=0.5),
    ]
    color = [] if rgb else [A.ToGray(num_output_channels=1, p=1.0)]
    return A.Compose(
        [
            A.Resize(height, width, mask_interpolation=nearest),
            *photometric,
            *geometric,
            *color,
            A.Resize(height, width, mask_interpolation=nearest),
        ]
    )


def val_transform(*, input_size: tuple[int, int] = (240, 480), rgb: bool = False) -> A.Compose:
    """Build the validation / test transform: ``Resize`` (+ ``ToGray``).

    Args:
        input_size: Model input ``(height, width)`` [px].
        rgb: Keep 3 colour channels; otherwise convert to one gray channel.

    Returns:
        A ``Compose`` with the same input and output conventions as :func:`train_transform`.

    Raises:
        ValueError: If ``input_size`` is out of range.
    """
    height, width = _check_size(input_size)
    color = [] if rgb else [A.ToGray(num_output_channels=1, p=1.0)]
    return A.Compose([*color, A.Resize(height, width, mask_interpolation=cv2.INTER_NEAREST)])


def apply_transform(
    transform: A.Compose,
    image: NDArray[np.uint8],
    mask: NDArray[np.uint8],
    *,
    seed: int | None = None,
) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """Apply a pipeline to one image and its mask, reproducibly when ``seed`` is given.

    Args:
        transform: A pipeline from :func:`train_transform` or :func:`val_transform`.
        image: (H, W, 3) uint8 RGB.
        mask: (H, W) uint8 label map (levels or classes) at the image's size, or
            (H, W, C) with C ≤ 4 maps warped alike (e.g. the levels and a teacher's
            quantized probabilities), every channel with nearest-neighbour interpolation
            and the same fill.
        seed: Seed of the transform's random draws for this sample (``None``: keep the
            pipeline's current random state).

    Returns:
        ``(image, mask)``: (h, w, 3) or (h, w) uint8 and (h, w) (or (h, w, C)) uint8.

    Raises:
        ValueError: If the arrays have the wrong shape or dtype.
    """
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InputError(
            f"image must be (H, W, 3) uint8 RGB, got shape {image.shape} dtype {image.dtype}"
        )
    stacked = mask.ndim == 3 and 1 <= mask.shape[2] <= 4
    if mask.shape[:2] != image.shape[:2] or not (mask.ndim == 2 or stacked):
        raise InputError(
            f"mask must be (H, W) or (H, W, C <= 4) of the image's size {image.shape[:2]}, "
            f"got shape {mask.shape}"
        )
    if mask.dtype != np.uint8:
        raise InputError(f"mask must be uint8, got dtype {mask.dtype}")
    if seed is not None:
        transform.set_random_seed(seed)
    out = transform(image=image, mask=mask)
    out_image = np.ascontiguousarray(out["image"])
    if out_image.ndim == 3 and out_image.shape[2] == 1:
        out_image = out_image[:, :, 0]
    return out_image, np.ascontiguousarray(out["mask"])
