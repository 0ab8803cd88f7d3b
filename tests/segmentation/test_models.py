"""The registry, the networks' shapes and the panorama's roll equivariance."""

import pytest
import torch

from segmentation import models
from segmentation.padding import resize
from segmentation.swiftnet import grid_columns


def test_registry_lists_the_networks():
    assert {"swaftnet", "swiftnet", "unet-r18"} <= set(models.names())


@pytest.mark.parametrize("name", ["swaftnet", "swiftnet", "unet-r18"])
@pytest.mark.parametrize("segments", [1, 4])
def test_logits_have_the_input_size(name, segments):
    network = models.build(name, 5, segments=segments).eval()
    with torch.no_grad():
        logits = network(torch.rand(2, 3, 64, 128))
    assert logits.shape == (2, 5, 64, 128)
    assert logits.dtype == torch.float32


def test_a_single_image_of_any_size_is_padded_and_cropped():
    network = models.build("swaftnet", 3, segments=1, bf16=False).eval()
    with torch.no_grad():
        assert network(torch.rand(1, 3, 45, 70)).shape == (1, 3, 45, 70)


def test_a_panorama_width_that_cannot_be_split_is_refused():
    network = models.build("swaftnet", 3, segments=4)
    with pytest.raises(ValueError, match="multiple of 128"):
        network(torch.rand(1, 3, 64, 160))


def test_unknown_options_are_refused():
    with pytest.raises(ValueError, match="unknown network option"):
        models.build("swaftnet", 3, rign=True)
    with pytest.raises(ValueError, match="unknown network"):
        models.build("segnet", 3)


def test_swaftnet_has_the_attention_swiftnet_lacks():
    count = lambda n: sum(p.numel() for p in models.build(n, 19, segments=1).parameters())  # noqa: E731
    # 3 lateral SE blocks + 1 after the SPP, each a 1x1 conv 128 -> 128 with bias
    assert count("swaftnet") - count("swiftnet") == 4 * (128 * 128 + 128)
    assert 11.5e6 < count("swaftnet") < 12.2e6  # DS-PASS: 11.9 M parameters


def smooth_panorama(height: int, width: int) -> torch.Tensor:
    """A low-frequency random RGB strip [1, 3, H, W] that is periodic along the width."""
    torch.manual_seed(1)
    coarse = torch.rand(1, 3, height // 8, width // 8)
    return resize(coarse, (height, width), ring=True).clamp(0, 1)


def roll_agreement(ring: bool, width: int, height: int = 64) -> tuple[float, torch.Tensor]:
    """Share of pixels whose class is the same when the panorama is rolled by one of 4 segments
    (random weights), and the prediction [1, H, W]."""
    torch.manual_seed(0)
    network = models.build("swaftnet", 6, segments=4, ring=ring).eval()
    panorama = smooth_panorama(height, width)
    with torch.no_grad():
        predicted = network(panorama).argmax(1)
        rolled = network(panorama.roll(width // 4, -1)).argmax(1)
    return (rolled == predicted.roll(width // 4, -1)).float().mean().item(), predicted


def test_rolling_a_panorama_by_one_segment_rolls_the_prediction():
    agreement, predicted = roll_agreement(ring=True, width=512)
    assert agreement >= 0.97
    assert predicted.unique().numel() > 1  # not a constant prediction, which would agree trivially


def test_the_ring_prediction_rolls_exactly_even_where_the_spp_grid_would_be_uneven():
    # 96 rows: 3 x 16 feature cells, where the aspect ratio asks for an SPP grid of 11 columns; the
    # ring takes 8, a divisor, so that no cell border moves with the roll (11 gave 99.7% here)
    agreement, _ = roll_agreement(ring=True, width=512, height=96)
    assert agreement == 1.0


@pytest.mark.slow
def test_without_the_ring_decoder_only_a_seam_disagrees():
    # the paper's setting: cross-segment padding in the encoder, zero padding in the decoder, whose
    # borders move with the roll (measured: 96.8% agree at 512 columns, 98.7% at 1024)
    agreement, _ = roll_agreement(ring=False, width=1024)
    assert 0.97 <= agreement < 1.0


def test_spp_grid_columns_divide_the_width_on_a_ring():
    assert grid_columns(23.3, 32, ring=True) == 16
    assert grid_columns(11.0, 16, ring=True) == 8
    assert grid_columns(11.0, 16, ring=False) == 11
    assert grid_columns(40.0, 16, ring=False) == 16
