"""Padding along the panorama's width: cross-segment padding, ring padding, and the layers built on them.

The panoramic adaptation framework splits an unfolded panorama [B, C, H, W] into N segments stacked
in the batch, [B * N, C, H, W / N] (segment k covers columns k W / N .. (k + 1) W / N). Before every
convolution each segment is padded on the left with its left neighbour's last columns and on the right
with its right neighbour's first columns; segment 0's left neighbour is segment N - 1 (360 deg has no
border). One segment padded from itself is the circular (ring) padding of the whole strip. Rows are
always zero-padded: the panorama's top and bottom are real borders.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def split_segments(x: torch.Tensor, segments: int) -> torch.Tensor:
    """[B, C, H, W] -> [B * N, C, H, W / N], segment k of image b at index b * N + k."""
    batch, channels, height, width = x.shape
    if width % segments:
        raise ValueError(f"width {width} is not divisible into {segments} segments")
    x = x.reshape(batch, channels, height, segments, width // segments)
    return x.permute(0, 3, 1, 2, 4).reshape(batch * segments, channels, height, width // segments)


def join_segments(x: torch.Tensor, segments: int) -> torch.Tensor:
    """[B * N, C, H, w] -> [B, C, H, N * w]: the segments side by side again (inverse of split)."""
    stacked, channels, height, width = x.shape
    x = x.reshape(stacked // segments, segments, channels, height, width)
    return x.permute(0, 2, 3, 1, 4).reshape(stacked // segments, channels, height, segments * width)


def cross_segment_pad(x: torch.Tensor, segments: int, rows: int, columns: int) -> torch.Tensor:
    """Pad stacked segments [B * N, C, H, w] to [B * N, C, H + 2 rows, w + 2 columns].

    Columns come from the neighbouring segments of the same image (ring-wise); rows are zeros.
    segments=1 is circular padding of each image.
    """
    if columns:
        if columns > x.shape[-1]:
            raise ValueError(f"cannot pad {columns} columns from segments {x.shape[-1]} wide")
        stacked, channels, height, width = x.shape
        ring = x.reshape(stacked // segments, segments, channels, height, width)
        # slice first, then pick the neighbours: only the padding columns are copied
        left = ring[..., width - columns :][:, [(k - 1) % segments for k in range(segments)]]
        right = ring[..., :columns][:, [(k + 1) % segments for k in range(segments)]]
        x = torch.cat([left, ring, right], dim=-1).reshape(stacked, channels, height, width + 2 * columns)
    if rows:
        x = F.pad(x, (0, 0, rows, rows))
    return x


class PaddedConv2d(nn.Conv2d):
    """A convolution whose horizontal padding is zeros (segments=None) or cross-segment / ring
    padding (segments=N: its input is N stacked segments of each image; 1 = a ring).

    Input [B', C_in, H, W] -> output [B', C_out, H', W'], with the sizes of an ordinary padded conv.
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        kernel_size: int,
        stride: int = 1,
        bias: bool = False,
        segments: int | None = None,
    ):
        side = kernel_size // 2
        # the convolution zero-pads the rows itself (and the columns too, without segments); only the
        # columns from the neighbours are copied in
        padding = (side, side) if segments is None else (side, 0)
        super().__init__(in_channels, out_channels, kernel_size, stride=stride, padding=padding, bias=bias)
        self.segments = segments
        self.side = side

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.segments is not None and self.side:
            x = cross_segment_pad(x, self.segments, 0, self.side)
        return super().forward(x)


def resize(x: torch.Tensor, size: tuple[int, int], ring: bool) -> torch.Tensor:
    """Bilinear resize of [B, C, h, w] to [B, C, H, W] (align_corners=False).

    ring=True treats the width as a circle: the input is padded circularly by one column before the
    resize and the extra output columns are cropped, so the left and right borders blend into each
    other (exact when W / w is a whole number, as for every resize in these networks).
    """
    if not ring:
        return F.interpolate(x, size=size, mode="bilinear", align_corners=False)
    height, width = size
    # integer arithmetic only: torch.compile's inductor fails on float scalars taken from shapes
    margin = max(1, width // x.shape[-1])
    padded = F.pad(x, (1, 1, 0, 0), mode="circular")
    wide = F.interpolate(padded, size=(height, width + 2 * margin), mode="bilinear", align_corners=False)
    return wide[..., margin : margin + width]
