"""ResNet-18, written out (no torchvision), with the horizontal padding of `segmentation.padding`.

Every 3x3 / 7x7 convolution and the stem's max-pool pad their width from the neighbouring segments
(segments=N) or with zeros (segments=None), so one set of weights serves plain images and panoramas.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from segmentation.padding import PaddedConv2d, cross_segment_pad

STAGE_CHANNELS = (64, 128, 256, 512)


class BasicBlock(nn.Module):
    """Two 3x3 conv-BN with a residual; [B', C_in, H, W] -> [B', C_out, H / stride, W / stride].

    forward returns (output after the final ReLU, the sum before it): SwiftNet's laterals take the
    features before the last ReLU.
    """

    def __init__(self, in_channels: int, out_channels: int, stride: int, segments: int | None):
        super().__init__()
        self.conv1 = PaddedConv2d(in_channels, out_channels, 3, stride, segments=segments)
        self.bn1 = nn.BatchNorm2d(out_channels)
        self.conv2 = PaddedConv2d(out_channels, out_channels, 3, 1, segments=segments)
        self.bn2 = nn.BatchNorm2d(out_channels)
        self.shortcut = None
        if stride != 1 or in_channels != out_channels:
            self.shortcut = nn.Sequential(
                nn.Conv2d(in_channels, out_channels, 1, stride, bias=False), nn.BatchNorm2d(out_channels)
            )

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = F.relu(self.bn1(self.conv1(x)), inplace=True)
        out = self.bn2(self.conv2(out))
        summed = out + (x if self.shortcut is None else self.shortcut(x))
        return F.relu(summed), summed


class ResNet18(nn.Module):
    """ResNet-18 feature extractor.

    forward: [B', 3, H, W] (normalised) -> (stem [B', 64, H/2, W/2] after its ReLU, and the four
    stages' pre-ReLU outputs [B', 64, H/4, W/4], [B', 128, H/8, W/8], [B', 256, H/16, W/16],
    [B', 512, H/32, W/32]). H and W must be multiples of 32.
    """

    def __init__(self, segments: int | None = None):
        super().__init__()
        self.segments = segments
        self.conv1 = PaddedConv2d(3, 64, 7, 2, segments=segments)
        self.bn1 = nn.BatchNorm2d(64)
        stages = []
        in_channels = 64
        for index, channels in enumerate(STAGE_CHANNELS):
            stride = 1 if index == 0 else 2
            stages.append(
                nn.ModuleList(
                    [
                        BasicBlock(in_channels, channels, stride, segments),
                        BasicBlock(channels, channels, 1, segments),
                    ]
                )
            )
            in_channels = channels
        self.stages = nn.ModuleList(stages)
        for module in self.modules():
            if isinstance(module, nn.Conv2d):
                nn.init.kaiming_normal_(module.weight, mode="fan_out", nonlinearity="relu")
        # zero-init the last BN of each residual branch: every block starts as the identity
        for stage in self.stages:
            for block in stage:
                nn.init.zeros_(block.bn2.weight)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        stem = F.relu(self.bn1(self.conv1(x)), inplace=True)
        if self.segments is None:
            x = F.max_pool2d(stem, 3, 2, padding=1)
        else:
            x = F.max_pool2d(cross_segment_pad(stem, self.segments, 0, 1), 3, 2, padding=(1, 0))
        features = []
        for stage in self.stages:
            for block in stage:
                x, before_relu = block(x)
            features.append(before_relu)
        return stem, features
