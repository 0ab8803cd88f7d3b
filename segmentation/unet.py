"""U-Net with a ResNet-18 encoder: the practitioner's peer of the CamVid race and the speed benchmark.

Laid out as segmentation-models-pytorch's Unet('resnet18'): decoder blocks of 256 / 128 / 64 / 32 / 16
channels, each = nearest 2x upsampling, concatenation with the encoder's skip (stages 3, 2, 1 and the
stem; none for the last), two 3x3 conv-BN-ReLU; a 3x3 convolution to the classes at full resolution.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from segmentation.padding import PaddedConv2d, join_segments, split_segments
from segmentation.resnet import STAGE_CHANNELS, ResNet18

DECODER_CHANNELS = (256, 128, 64, 32, 16)


class ConvBNReLU(nn.Sequential):
    """3x3 conv -> BN -> ReLU; [B, C_in, H, W] -> [B, C_out, H, W]."""

    def __init__(self, in_channels: int, out_channels: int, ring: bool):
        super().__init__(
            PaddedConv2d(in_channels, out_channels, 3, segments=1 if ring else None),
            nn.BatchNorm2d(out_channels),
            nn.ReLU(inplace=True),
        )


class DecoderBlock(nn.Module):
    """[B, C_in, h, w] (+ skip [B, C_skip, 2h, 2w]) -> [B, C_out, 2h, 2w]."""

    def __init__(self, in_channels: int, skip_channels: int, out_channels: int, ring: bool):
        super().__init__()
        self.convs = nn.Sequential(
            ConvBNReLU(in_channels + skip_channels, out_channels, ring),
            ConvBNReLU(out_channels, out_channels, ring),
        )

    def forward(self, x: torch.Tensor, skip: torch.Tensor | None) -> torch.Tensor:
        x = F.interpolate(x, scale_factor=2.0, mode="nearest")
        if skip is not None:
            x = torch.cat([x, skip], dim=1)
        return self.convs(x)


class UNetR18(nn.Module):
    """U-Net-R18 on normalised input: [B, 3, H, W] -> logits [B, K, H, W]; segments and ring as in
    `segmentation.swiftnet.SwiftNet` (the segments' features are joined, without the fusion pool)."""

    def __init__(self, num_classes: int, segments: int, ring: bool):
        super().__init__()
        self.segments = segments
        self.encoder = ResNet18(segments if segments > 1 or ring else None)
        skips = (STAGE_CHANNELS[2], STAGE_CHANNELS[1], STAGE_CHANNELS[0], 64, 0)
        in_channels = (STAGE_CHANNELS[3],) + DECODER_CHANNELS[:-1]
        self.blocks = nn.ModuleList(
            DecoderBlock(i, s, o, ring) for i, s, o in zip(in_channels, skips, DECODER_CHANNELS, strict=True)
        )
        self.head = PaddedConv2d(
            DECODER_CHANNELS[-1], num_classes, 3, bias=True, segments=1 if ring else None
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        stem, features = self.encoder(split_segments(x, self.segments))
        # smp's encoder hands on each stage's output after its ReLU
        stages = [F.relu(f) for f in features]
        x, *skips = [
            join_segments(f, self.segments) for f in [stages[3], stages[2], stages[1], stages[0], stem]
        ]
        for block, skip in zip(self.blocks, skips + [None], strict=True):
            x = block(x, skip)
        return self.head(x)
