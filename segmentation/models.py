"""The network registry: `names()` and `build(name, num_classes, segments=4, **conf)`.

Every network takes [B, 3, H, W] float RGB in [0, 1] and returns logits [B, num_classes, H, W] (float32).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from segmentation.padding import resize
from segmentation.swiftnet import SwiftNet
from segmentation.unet import UNetR18

# ImageNet statistics, the usual input normalisation of a ResNet
RGB_MEAN = (0.485, 0.456, 0.406)
RGB_STD = (0.229, 0.224, 0.225)
STRIDE = 32  # the encoder's total stride: H and every segment's width are padded to a multiple of it


@dataclass(frozen=True)
class NetworkConfig:
    """What `build` needs to rebuild a network (a checkpoint stores it)."""

    name: str
    """registry name: see `names()`"""
    num_classes: int
    """K, the number of output channels (class ids 0 .. K - 1)"""
    segments: int = 4
    """N segments of the panoramic adaptation framework (about 360 / N deg each); 1 = one image"""
    ring: bool | None = None
    """treat the width as a circle (panoramas): cross-segment padding wraps around and the decoder
    pads and resizes circularly; None = True when segments > 1"""
    bf16: bool = True
    """run under bf16 autocast on the CPU (the logits come back as float32)"""

    def __post_init__(self):
        if self.name not in _REGISTRY:
            raise ValueError(f"unknown network {self.name!r}; known: {', '.join(names())}")
        if self.num_classes < 1 or self.segments < 1:
            raise ValueError(
                f"num_classes and segments must be >= 1, got {self.num_classes}, {self.segments}"
            )

    @property
    def wraps(self) -> bool:
        """Whether the width is treated as a circle."""
        return self.segments > 1 if self.ring is None else self.ring


class SegmentationNetwork(nn.Module):
    """Normalisation, padding to the stride, the core network, resizing the logits to the input.

    forward: [B, 3, H, W] RGB in [0, 1] -> logits [B, K, H, W] float32. Rows are padded at the bottom
    to a multiple of 32; one image without a ring (segments=1, ring=False) is padded on the right as
    well; otherwise the width must be a multiple of 32 N (padding it would break the ring).
    """

    def __init__(self, config: NetworkConfig, core: nn.Module):
        super().__init__()
        self.config = config
        self.core = core
        self.register_buffer("mean", torch.tensor(RGB_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(RGB_STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        if rgb.ndim != 4 or rgb.shape[1] != 3:
            raise ValueError(f"expected RGB [B, 3, H, W], got {list(rgb.shape)}")
        height, width = rgb.shape[-2:]
        config = self.config
        column_unit = STRIDE * config.segments
        if (config.segments > 1 or config.wraps) and width % column_unit:
            raise ValueError(
                f"a panorama's width must be a multiple of {column_unit} ({config.segments} "
                f"segments x {STRIDE}), got {width}"
            )
        x = (rgb - self.mean) / self.std
        x = F.pad(x, (0, -width % column_unit, 0, -height % STRIDE))
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=config.bf16 and rgb.device.type == "cpu"):
            logits = self.core(x)
            if logits.shape[-2:] != x.shape[-2:]:
                logits = resize(logits, x.shape[-2:], config.wraps)
        return logits[..., :height, :width].float()


def _swaftnet(config: NetworkConfig) -> nn.Module:
    return SwiftNet(config.num_classes, attention=True, segments=config.segments, ring=config.wraps)


def _swiftnet(config: NetworkConfig) -> nn.Module:
    return SwiftNet(config.num_classes, attention=False, segments=config.segments, ring=config.wraps)


def _unet_r18(config: NetworkConfig) -> nn.Module:
    return UNetR18(config.num_classes, segments=config.segments, ring=config.wraps)


_REGISTRY: dict[str, Callable[[NetworkConfig], nn.Module]] = {
    "swaftnet": _swaftnet,
    "swiftnet": _swiftnet,
    "unet-r18": _unet_r18,
}


def names() -> list[str]:
    """The registered network names."""
    return list(_REGISTRY)


def build(name: str, num_classes: int, segments: int = 4, **conf) -> SegmentationNetwork:
    """A new network with random weights: [B, 3, H, W] RGB in [0, 1] -> logits [B, num_classes, H, W].

    conf: the other fields of `NetworkConfig` (ring, bf16); an unknown key is an error.
    """
    fields = {f.name for f in dataclasses.fields(NetworkConfig)} - {"name", "num_classes", "segments"}
    unknown = sorted(set(conf) - fields)
    if unknown:
        raise ValueError(
            f"unknown network option(s) {', '.join(unknown)}; known: {', '.join(sorted(fields))}"
        )
    return build_from_config(NetworkConfig(name, num_classes, segments, **conf))


def build_from_config(config: NetworkConfig) -> SegmentationNetwork:
    """A new network with random weights for `config`."""
    return SegmentationNetwork(config, _REGISTRY[config.name](config))
