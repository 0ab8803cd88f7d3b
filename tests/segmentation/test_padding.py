"""Cross-segment padding, the ring convolution and the ring resize."""

import torch
import torch.nn.functional as F

from segmentation.padding import (
    PaddedConv2d,
    cross_segment_pad,
    join_segments,
    resize,
    split_segments,
)
from segmentation.resnet import ResNet18


def test_split_and_join_are_inverse():
    strip = torch.rand(2, 3, 4, 24)
    segments = split_segments(strip, 4)
    assert segments.shape == (8, 3, 4, 6)
    assert torch.equal(segments[5], strip[1, :, :, 6:12])
    assert torch.equal(join_segments(segments, 4), strip)


def test_each_segment_pads_from_its_neighbours_ring_wise():
    strip = torch.rand(2, 3, 5, 32)
    padded = cross_segment_pad(split_segments(strip, 4), 4, rows=1, columns=2)
    assert padded.shape == (8, 3, 7, 12)
    for image in range(2):
        for k in range(4):
            left_neighbour = strip[image, :, :, ((k - 1) % 4) * 8 : ((k - 1) % 4) * 8 + 8]
            right_neighbour = strip[image, :, :, ((k + 1) % 4) * 8 : ((k + 1) % 4) * 8 + 8]
            segment = padded[image * 4 + k]
            assert torch.equal(segment[:, 1:-1, :2], left_neighbour[..., -2:])
            assert torch.equal(segment[:, 1:-1, -2:], right_neighbour[..., :2])
            assert torch.equal(segment[:, 1:-1, 2:-2], strip[image, :, :, k * 8 : k * 8 + 8])
            assert not segment[:, [0, -1]].any()  # rows are zero-padded


def test_ring_padded_conv_over_segments_is_a_circular_conv_over_the_strip():
    torch.manual_seed(0)
    strip = torch.rand(2, 4, 8, 64)
    for stride in (1, 2):
        conv = PaddedConv2d(4, 5, 3, stride, segments=4)
        by_segments = join_segments(conv(split_segments(strip, 4)), 4)
        circular = F.conv2d(
            F.pad(F.pad(strip, (1, 1, 0, 0), mode="circular"), (0, 0, 1, 1)), conv.weight, stride=stride
        )
        torch.testing.assert_close(by_segments, circular)


def test_segmented_encoder_equals_the_encoder_on_the_ring():
    torch.manual_seed(0)
    segmented, whole = ResNet18(segments=4).eval(), ResNet18(segments=1).eval()
    whole.load_state_dict(segmented.state_dict())
    strip = torch.rand(1, 3, 32, 512)
    with torch.no_grad():
        _, by_segments = segmented(split_segments(strip, 4))
        _, on_ring = whole(strip)
    for a, b in zip(by_segments, on_ring, strict=True):
        torch.testing.assert_close(join_segments(a, 4), b, atol=1e-4, rtol=1e-4)


def test_ring_resize_commutes_with_rolling():
    x = torch.rand(1, 2, 3, 8)
    up = resize(x, (6, 32), ring=True)
    torch.testing.assert_close(resize(x.roll(3, -1), (6, 32), ring=True), up.roll(12, -1))
    # the plain resize clamps at the borders instead
    assert not torch.allclose(resize(x.roll(3, -1), (6, 32), ring=False), up.roll(12, -1))
