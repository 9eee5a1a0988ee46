"""The paper's SegNet variant: 20 convolutions, pooling indices, dropout in the deepest blocks.

Architecture (the paper's, from ``trypag/pytorch-unet-segnet``): every conv
is 3×3, stride 1, padding 1, with bias, followed by BatchNorm and ReLU (except the classifier).
Each encoder block ends with a 2×2 max-pool that keeps its indices; each decoder block starts
with a max-unpool to the pre-pool size, so odd sizes (60 → 30 → 15 → 7 → 3 → 1) round-trip.

==========  ======================  ========
block       convs (in → out)        dropout
==========  ======================  ========
enc1        1→64, 64→64             –
enc2        64→128, 128→128         –
enc3        128→256, 256→256        0.5
enc4        256→512, 512→512        0.5
enc5        512→512, 512→512        0.5
dec1        512→512, 512→512        0.5
dec2        512→512, 512→256        0.5
dec3        256→256, 256→128        0.5
dec4        128→128, 128→64         –
dec5        64→64                   –
classifier  64→num_classes          –
==========  ======================  ========

The input is the raw 0..255 pixel values as float, without normalisation (the first BatchNorm
does the scaling), as in the paper.

MC dropout: everything before the first dropout (enc1, enc2 and enc3's convolutions, a third of
the FLOPs) is deterministic, so :meth:`SegNet.forward_stem` runs it once and
:meth:`SegNet.forward_tail` runs the rest on N copies batched in one forward, the stem's pooling
indices shared by the copies; :class:`SampledDropout` draws the masks from random bits.
``forward(x)`` is ``forward_tail(forward_stem(x), copies=1)``.
"""

from __future__ import annotations

from typing import cast

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from sevnav.errors import InputError
from sevnav.perception.mc_dropout import (
    SampledDropout,
    SharedUnpool,
    Stem,
    dropout_index,
    is_channels_last,
)

__all__ = [
    "FILTER_CONFIG",
    "MIN_INPUT_SIZE",
    "SampledDropout",
    "SegNet",
    "Stem",
    "build_segnet",
    "conv_flops",
    "segnet_channels",
    "widen_segnet",
]

FILTER_CONFIG: tuple[int, ...] = (64, 128, 256, 512, 512)
"""Channels of the five encoder blocks at width 1."""

MIN_INPUT_SIZE = 2 ** len(FILTER_CONFIG)
"""Smallest input height and width [px]: five 2×2 poolings must leave at least one pixel."""

_DROPOUT_BLOCKS = 3  # dropout after the 3 deepest encoder and the 3 deepest decoder blocks


def segnet_channels(width: float) -> tuple[int, ...]:
    """Channels of the five encoder blocks for a width multiplier.

    Args:
        width: Multiplier of :data:`FILTER_CONFIG`; each product is rounded to an int, at least 1.

    Returns:
        Five channel counts.

    Raises:
        ValueError: ``width`` is not a positive finite number.

    Example:
        >>> segnet_channels(0.25)
        (16, 32, 64, 128, 128)
    """
    if not (isinstance(width, (int, float)) and 0.0 < float(width) < float("inf")):
        raise InputError(f"width must be a positive finite number, got {width!r}")
    return tuple(max(1, int(round(c * width))) for c in FILTER_CONFIG)


def _conv_bn_relu(n_in: int, n_out: int) -> list[nn.Module]:
    return [nn.Conv2d(n_in, n_out, 3, padding=1), nn.BatchNorm2d(n_out), nn.ReLU(inplace=True)]


class _Encoder(nn.Module):
    """Two conv-BN-ReLU layers (+ dropout), then a 2×2 max-pool that returns its indices."""

    def __init__(self, n_in: int, n_out: int, drop_rate: float | None) -> None:
        super().__init__()
        layers = _conv_bn_relu(n_in, n_out) + _conv_bn_relu(n_out, n_out)
        if drop_rate is not None:
            layers.append(SampledDropout(drop_rate))
        self.features = nn.Sequential(*layers)

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor, tuple[int, int]]:
        out = self.features(x)
        pooled, indices = F.max_pool2d(out, 2, 2, return_indices=True)
        return pooled, indices, (int(out.shape[-2]), int(out.shape[-1]))


class _Decoder(nn.Module):
    """A max-unpool to the pre-pool size, then conv(n_in→n_in) [+ conv(n_in→n_out) + dropout]."""

    def __init__(self, n_in: int, n_out: int, n_convs: int, drop_rate: float | None) -> None:
        super().__init__()
        layers = _conv_bn_relu(n_in, n_in)
        if n_convs == 2:
            layers += _conv_bn_relu(n_in, n_out)
        if drop_rate is not None:
            layers.append(SampledDropout(drop_rate))
        self.features = nn.Sequential(*layers)

    def forward(self, x: Tensor, indices: Tensor, size: tuple[int, int]) -> Tensor:
        if x.device.type == "cpu" and torch.is_autocast_enabled("cpu"):
            # CPU autocast runs max_unpool2d in fp32 (two extra conversions of the largest
            # tensors); it only moves values, so in x's own dtype the result is the same.
            with torch.autocast("cpu", enabled=False):
                up = _max_unpool(x, indices, size)
        else:
            up = _max_unpool(x, indices, size)
        return self.features(up)


def _max_unpool(x: Tensor, indices: Tensor, size: tuple[int, int]) -> Tensor:
    """``F.max_unpool2d(x, indices, 2, 2, output_size=size)`` without its Python-side checks.

    The size is the pre-pool size, valid by construction. ``F.max_unpool2d`` checks it with
    ``torch._check``, whose first call imports ``torch.fx.experimental.symbolic_shapes``
    (0.6–1.2 s measured on 2 loaded cores, once per process, on the first frame of every
    command); the operator itself checks sizes and indices as well. Python ints for the size:
    tensor sizes break ONNX export.
    """
    return torch.ops.aten.max_unpool2d(x, indices, [int(size[0]), int(size[1])])


_GRAY_WEIGHTS = (0.299, 0.587, 0.114)
"""OpenCV's RGB → gray weights (``cv2.COLOR_RGB2GRAY``)."""


class SegNet(nn.Module):
    """The paper's 20-conv SegNet; see the module docstring for the layer table.

    Attributes:
        num_classes: Output channels of the classifier.
        width: Width multiplier of the filter config (64, 128, 256, 512, 512).
        in_channels: Input channels (1 gray, 3 RGB).
        drop_rate: Dropout probability of the six deepest blocks.
        channels: The five encoder channel counts after applying ``width``.
    """

    def __init__(
        self, num_classes: int = 3, width: float = 1.0, in_channels: int = 1, drop_rate: float = 0.5
    ) -> None:
        super().__init__()
        for name, value in (("num_classes", num_classes), ("in_channels", in_channels)):
            if not isinstance(value, int) or value < 1:
                raise InputError(f"{name} must be a positive int, got {value!r}")
        if not 0.0 <= drop_rate < 1.0:
            raise InputError(f"drop_rate must be in [0, 1), got {drop_rate!r}")
        self.num_classes = num_classes
        self.width = float(width)
        self.in_channels = in_channels
        self.drop_rate = float(drop_rate)
        self.channels = segnet_channels(width)
        c = self.channels
        n_blocks = len(c)
        deep = n_blocks - _DROPOUT_BLOCKS
        enc_in = (in_channels, *c[:-1])
        self.encoders = nn.ModuleList(
            _Encoder(enc_in[i], c[i], drop_rate if i >= deep else None) for i in range(n_blocks)
        )
        # Decoder i mirrors encoder n_blocks-1-i: 512→512, 512→256, 256→128, 128→64, 64 (1 conv).
        dec_in = c[::-1]
        dec_out = (*c[::-1][1:], c[0])
        self.decoders = nn.ModuleList(
            _Decoder(
                dec_in[i],
                dec_out[i],
                n_convs=1 if i == n_blocks - 1 else 2,
                drop_rate=drop_rate if i < _DROPOUT_BLOCKS else None,
            )
            for i in range(n_blocks)
        )
        self.classifier = nn.Conv2d(c[0], num_classes, 3, padding=1)

    def forward(self, x: Tensor) -> Tensor:
        """Per-pixel class logits.

        Args:
            x: ``(B, in_channels, H, W)`` float, raw 0..255 pixel values; ``H, W ≥ 32``.

        Returns:
            ``(B, num_classes, H, W)`` logits, in the dtype the layers compute in.

        Raises:
            ValueError: Wrong rank, channel count, or a side below 32 px.
        """
        return self.forward_tail(self.forward_stem(x), copies=1)

    def forward_stem(self, x: Tensor) -> Stem:
        """The layers before the first dropout: every input's deterministic part, run once.

        That is the encoder blocks without dropout and the convolutions of the first block
        with dropout. :meth:`forward_tail` runs the rest; ``forward(x)`` is
        ``forward_tail(forward_stem(x), copies=1)``.

        Args:
            x: ``(B, in_channels, H, W)`` float, as in :meth:`forward`.

        Returns:
            The :class:`Stem`: features before the first dropout and the pooling indices.
        """
        if x.ndim != 4 or x.shape[1] != self.in_channels:
            raise InputError(
                f"SegNet expects input (B, {self.in_channels}, H, W), got shape {tuple(x.shape)}"
            )
        if x.shape[-2] < MIN_INPUT_SIZE or x.shape[-1] < MIN_INPUT_SIZE:
            raise InputError(
                f"SegNet needs H, W >= {MIN_INPUT_SIZE} px (five 2x2 poolings), "
                f"got {tuple(x.shape[-2:])}"
            )
        skips: list[tuple[Tensor, tuple[int, int]]] = []
        feat = x
        first = self._first_dropout_block()
        for encoder in self.encoders[:first]:
            feat, indices, size = encoder(feat)
            skips.append((indices, size))
        if first < len(self.encoders):
            layers = cast(_Encoder, self.encoders[first]).features
            feat = layers[: dropout_index(layers)](feat)
        return Stem(feat, tuple(skips))

    def forward_tail(self, stem: Stem, copies: int = 1) -> Tensor:
        """The layers from the first dropout on, on ``copies`` copies of each input at once.

        With dropout sampling (MC dropout) each copy draws its own masks, so one call gives
        ``copies`` samples per input while the stem ran once.

        Args:
            stem: :meth:`forward_stem` of a batch of ``B`` inputs.
            copies: Copies of each input, ≥ 1.

        Returns:
            ``(copies·B, num_classes, H, W)`` logits, copy-major: row ``k·B + b`` is copy ``k``
            of input ``b``.
        """
        if not isinstance(copies, int) or copies < 1:
            raise InputError(f"copies must be an int >= 1, got {copies!r}")

        feat = stem.features
        if copies > 1:
            fmt = torch.channels_last if is_channels_last(feat) else torch.contiguous_format
            feat = feat.repeat(copies, 1, 1, 1).contiguous(memory_format=fmt)
        # The stem's skips serve every copy: unpooled by a mask shared by the copies rather
        # than by repeated indices (the repeat cost more than the unpooling).
        skips: list[tuple[Tensor, tuple[int, int]] | SharedUnpool] = [
            (indices, size) if copies == 1 else SharedUnpool(indices, size, copies)
            for indices, size in stem.skips
        ]
        first = len(stem.skips)
        if first < len(self.encoders):
            layers = cast(_Encoder, self.encoders[first]).features
            out = layers[dropout_index(layers) :](feat)
            feat, indices = F.max_pool2d(out, 2, 2, return_indices=True)
            skips.append((indices, (int(out.shape[-2]), int(out.shape[-1]))))
            for encoder in self.encoders[first + 1 :]:
                feat, indices, size = encoder(feat)
                skips.append((indices, size))
        for decoder in self.decoders:
            skip = skips.pop()
            if isinstance(skip, SharedUnpool):
                feat = cast(_Decoder, decoder).features(skip(feat))
            else:
                feat = decoder(feat, *skip)
        return self.classifier(feat)

    def _first_dropout_block(self) -> int:
        """Index of the first encoder block with a dropout layer (``len`` if none)."""
        for i, encoder in enumerate(self.encoders):
            if any(isinstance(m, nn.Dropout) for m in cast(_Encoder, encoder).features):
                return i
        return len(self.encoders)

    def replace_head(self, num_classes: int) -> None:
        """Swap the classifier for a freshly initialised one (stage-2 transfer).

        The new conv sits on the old one's device and dtype; all other layers are kept.

        Args:
            num_classes: Output channels of the new classifier.

        Raises:
            ValueError: ``num_classes`` is not a positive int.
        """
        if not isinstance(num_classes, int) or num_classes < 1:
            raise InputError(f"num_classes must be a positive int, got {num_classes!r}")
        old = self.classifier
        self.classifier = nn.Conv2d(old.in_channels, num_classes, 3, padding=1).to(
            device=old.weight.device, dtype=old.weight.dtype
        )
        self.num_classes = num_classes

    def expand_gray_to_rgb(self) -> None:
        """Turn a gray-input model into an RGB-input one that computes the same function.

        The first conv's weights ``w`` (one input channel) become ``(0.299·w, 0.587·w,
        0.114·w)`` over (R, G, B): OpenCV's RGB→gray weights, so on any RGB image the new
        model's output equals the old model's on that image's gray version (up to the
        rounding of the gray conversion). Training from there can then learn colour.

        Raises:
            ValueError: The model does not take one gray channel.
        """
        if self.in_channels != 1:
            raise InputError(f"expand_gray_to_rgb needs a 1-channel model, got {self.in_channels}")
        stem_block = cast(_Encoder, self.encoders[0])
        first = stem_block.features[0]
        assert isinstance(first, nn.Conv2d)
        new = nn.Conv2d(3, first.out_channels, 3, padding=1).to(
            device=first.weight.device, dtype=first.weight.dtype
        )
        coef = torch.tensor(_GRAY_WEIGHTS, dtype=first.weight.dtype, device=first.weight.device)
        with torch.no_grad():
            new.weight.copy_(first.weight * coef.view(1, 3, 1, 1))
            assert first.bias is not None and new.bias is not None
            new.bias.copy_(first.bias)
        stem_block.features[0] = new
        self.in_channels = 3

    def extra_repr(self) -> str:
        """The constructor arguments, shown by ``repr(model)``."""
        return (
            f"num_classes={self.num_classes}, width={self.width}, "
            f"in_channels={self.in_channels}, drop_rate={self.drop_rate}"
        )


def build_segnet(
    num_classes: int = 3, width: float = 1.0, in_channels: int = 1, drop_rate: float = 0.5
) -> SegNet:
    """Build the paper's SegNet with random (PyTorch default) weights.

    Args:
        num_classes: Output classes (3 driveability levels; 30 for object pretraining).
        width: Width multiplier of the filter config (64, 128, 256, 512, 512).
        in_channels: 1 for gray (the paper's choice), 3 for RGB.
        drop_rate: Dropout probability of the three deepest encoder and decoder blocks.

    Returns:
        The model, in train mode (as ``nn.Module`` constructs it).

    Example:
        >>> sum(p.numel() for p in build_segnet().parameters())
        18819075
    """
    return SegNet(num_classes, width=width, in_channels=in_channels, drop_rate=drop_rate)


@torch.no_grad()
def widen_segnet(model: SegNet, width: float) -> SegNet:
    """A wider SegNet that computes the same function as ``model`` (Net2Net-style widening).

    Every conv of the wider network holds the old kernel in its first ``(out, in)`` channels;
    the kernels from the new input channels into the old output channels are zero, so each old
    channel sees exactly what it saw before, and the new channels (PyTorch's default random
    init, fresh BatchNorm) add nothing to the old ones or to the classifier until training
    moves those zero kernels. Max-pool indices and unpooling act per channel, so the old
    channels' indices are the old ones. In eval mode the output equals the old model's (up to
    float summation order); training from there can use the extra capacity.

    Args:
        model: The model to widen (any mode; it is not changed).
        width: The new width multiplier; every block's channel count must not shrink.

    Returns:
        A new model with ``model``'s classes, input channels and drop rate at ``width``, on
        ``model``'s device and dtype, in ``model``'s train/eval mode.

    Raises:
        ValueError: ``width`` would give some block fewer channels than ``model`` has.
    """
    new_channels = segnet_channels(width)
    if any(n < o for n, o in zip(new_channels, model.channels, strict=True)):
        raise InputError(
            f"cannot widen a width-{model.width} SegNet {model.channels} to width {width} "
            f"{new_channels}: that narrows it"
        )
    reference = next(model.parameters())
    wide = SegNet(model.num_classes, width, model.in_channels, model.drop_rate).to(
        device=reference.device, dtype=reference.dtype
    )
    wide_state = wide.state_dict()
    for key, old in model.state_dict().items():
        target = wide_state[key]
        if old.ndim == 0:  # BatchNorm's num_batches_tracked
            target.copy_(old)
            continue
        if old.ndim == 4:  # conv kernel (out, in, kh, kw)
            n_out, n_in = old.shape[:2]
            target[:n_out, n_in:] = 0.0
            target[:n_out, :n_in] = old
            continue
        target[: old.shape[0]] = old  # conv bias, BatchNorm weight, bias, running stats
    wide.load_state_dict(wide_state)
    return wide.train(model.training)


@torch.no_grad()
def conv_flops(model: SegNet, input_size: tuple[int, int]) -> int:
    """Conv FLOPs (2 × multiply-accumulates) of one forward pass, counted analytically.

    Each 3×3 conv at resolution ``h × w`` costs ``2·h·w·C_in·C_out·9``; BN, ReLU, pooling,
    unpooling and biases are not counted (as in the reference measurements).

    Args:
        model: The network.
        input_size: ``(H, W)`` [px] of the input.

    Returns:
        FLOPs for batch 1.

    Example:
        >>> conv_flops(build_segnet(width=0.125), (32, 32))
        14745600
    """
    h, w = input_size
    sizes = [(h, w)]
    for _ in model.channels:
        h, w = h // 2, w // 2
        sizes.append((h, w))
    total = 0
    for level, encoder in enumerate(model.encoders):
        total += _block_flops(cast(_Encoder, encoder).features, sizes[level])
    for i, decoder in enumerate(model.decoders):
        total += _block_flops(cast(_Decoder, decoder).features, sizes[len(model.decoders) - 1 - i])
    total += _block_flops(nn.Sequential(model.classifier), sizes[0])
    return total


def _block_flops(block: nn.Sequential, size: tuple[int, int]) -> int:
    convs = [m for m in block if isinstance(m, nn.Conv2d)]
    return sum(2 * size[0] * size[1] * c.in_channels * c.out_channels * 9 for c in convs)
