"""SwiftNet's single-scale decoder and SwaftNet's attention, on the ResNet-18 of `segmentation.resnet`.

Layout (SwiftNet, ResNet-18, one scale): the last stage feeds a spatial pyramid pooling (SPP) module;
three upsampling modules of 128 channels climb back to 1/4 resolution, each joined by a lateral
connection from stage 3, 2 and 1. SwaftNet adds a squeeze-and-excitation (SE) block to every lateral
and a channel attention after the SPP; SwiftNet (attention=False) is the baseline in the same code.

Panoramic adaptation (DS-PASS): the encoder (the feature model) runs on N segments with cross-segment
padding; its feature maps are joined side by side, max-pooled along the width (the unfolding
direction) and fed to the decoder (the fusion model), which holds the SPP. With ring=True the decoder
also pads and resizes circularly along the width, so the prediction has no seam.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from segmentation.padding import PaddedConv2d, join_segments, resize, split_segments
from segmentation.resnet import STAGE_CHANNELS, ResNet18

DECODER_CHANNELS = 128
SPP_GRIDS = (8, 4, 2)
SPP_LEVEL_CHANNELS = 42


class BNReLUConv(nn.Sequential):
    """BN -> ReLU -> k x k convolution (SwiftNet's unit); [B, C_in, H, W] -> [B, C_out, H, W]."""

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int, ring: bool):
        super().__init__(
            nn.BatchNorm2d(in_channels),
            nn.ReLU(inplace=True),
            PaddedConv2d(in_channels, out_channels, kernel_size, segments=1 if ring else None),
        )


class SqueezeExcitation(nn.Module):
    """Channel re-weighting: global average pool -> 1x1 conv C -> C (no reduction) -> sigmoid ->
    multiply. [B, C, H, W] -> [B, C, H, W]."""

    def __init__(self, channels: int):
        super().__init__()
        self.excite = nn.Conv2d(channels, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        weights = torch.sigmoid(self.excite(x.mean(dim=(2, 3), keepdim=True)))
        return x * weights


def grid_columns(target: float, width: int, ring: bool) -> int:
    """Columns of an SPP grid over `width` feature columns, near `target`. On a ring the cells must
    all be equally wide (a divisor of the width), or rolling the panorama would move their borders."""
    if not ring:
        return min(width, max(1, round(target)))
    divisors = [d for d in range(1, width + 1) if width % d == 0]
    return min(divisors, key=lambda d: (abs(d - target), -d))


class SpatialPyramidPooling(nn.Module):
    """SwiftNet's SPP: [B, 512, h, w] -> [B, 128, h, w].

    Bottleneck 512 -> 128; each level average-pools it to a grid of g rows and about g * w / h columns
    (the grid follows the aspect ratio, so on a 4:1 panorama a cell covers as much of the view as on a
    segment; see `grid_columns`), reduces to 42 channels and resizes back; the 128 + 3 x 42 channels
    fuse to 128.
    """

    def __init__(self, in_channels: int, ring: bool):
        super().__init__()
        self.ring = ring
        self.bottleneck = BNReLUConv(in_channels, DECODER_CHANNELS, 1, ring)
        self.levels = nn.ModuleList(
            BNReLUConv(DECODER_CHANNELS, SPP_LEVEL_CHANNELS, 1, ring) for _ in SPP_GRIDS
        )
        self.fuse = BNReLUConv(
            DECODER_CHANNELS + len(SPP_GRIDS) * SPP_LEVEL_CHANNELS, DECODER_CHANNELS, 1, ring
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.bottleneck(x)
        height, width = x.shape[-2:]
        pyramid = [x]
        for grid, level in zip(SPP_GRIDS, self.levels, strict=True):
            rows = min(grid, height)
            columns = grid_columns(grid * width / height, width, self.ring)
            pooled = level(F.adaptive_avg_pool2d(x, (rows, columns)))
            pyramid.append(resize(pooled, (height, width), self.ring))
        return self.fuse(torch.cat(pyramid, dim=1))


class Lateral(nn.Module):
    """An encoder skip [B, C, h, w] -> [B, 128, h, w]: BN-ReLU-1x1 bottleneck, then (SwaftNet) SE."""

    def __init__(self, in_channels: int, attention: bool, ring: bool):
        super().__init__()
        self.bottleneck = BNReLUConv(in_channels, DECODER_CHANNELS, 1, ring)
        self.attention = SqueezeExcitation(DECODER_CHANNELS) if attention else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.attention(self.bottleneck(x))


class UpsampleModule(nn.Module):
    """Upsample the decoder's [B, 128, h, w] to the lateral's size, add it, blend with BN-ReLU-3x3:
    -> [B, 128, H, W]."""

    def __init__(self, skip_channels: int, attention: bool, ring: bool):
        super().__init__()
        self.ring = ring
        self.lateral = Lateral(skip_channels, attention, ring)
        self.blend = BNReLUConv(DECODER_CHANNELS, DECODER_CHANNELS, 3, ring)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        lateral = self.lateral(skip)
        return self.blend(resize(x, lateral.shape[-2:], self.ring) + lateral)


def fusion_pool(x: torch.Tensor, ring: bool) -> torch.Tensor:
    """Max-pool the joined feature map [B, C, h, w] along the width (1 x 3, stride 1): the fusion of
    the segments' features; circular padding for a ring, replicated border columns otherwise (for a
    max that is the same as leaving them out)."""
    padded = F.pad(x, (1, 1, 0, 0), mode="circular" if ring else "replicate")
    return F.max_pool2d(padded, (1, 3), stride=1)


class SwiftNet(nn.Module):
    """SwiftNet / SwaftNet on normalised input: [B, 3, H, W] -> logits [B, K, H / 4, W / 4].

    segments: the encoder runs on N segments with cross-segment padding; 1 with ring=False = zero
    padding on the whole image (no adaptation). ring: the width is a circle in the decoder too
    (circular padding and resizing); with segments=1 the encoder pads circularly as well. H must be a
    multiple of 32, W of 32 N.
    """

    def __init__(self, num_classes: int, attention: bool, segments: int, ring: bool):
        super().__init__()
        self.segments = segments
        self.ring = ring
        self.encoder = ResNet18(segments if segments > 1 or ring else None)
        self.spp = SpatialPyramidPooling(STAGE_CHANNELS[-1], ring)
        self.spp_attention = SqueezeExcitation(DECODER_CHANNELS) if attention else nn.Identity()
        self.upsample = nn.ModuleList(
            UpsampleModule(channels, attention, ring) for channels in reversed(STAGE_CHANNELS[:-1])
        )
        self.head = BNReLUConv(DECODER_CHANNELS, num_classes, 1, ring)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        _, features = self.encoder(split_segments(x, self.segments))
        features = [fusion_pool(join_segments(f, self.segments), self.ring) for f in features]
        x = self.spp_attention(self.spp(features[-1]))
        for module, skip in zip(self.upsample, reversed(features[:-1]), strict=True):
            x = module(x, skip)
        return self.head(x)
