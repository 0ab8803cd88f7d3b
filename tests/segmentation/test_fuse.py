"""Folding batch norms into convolutions leaves the prediction unchanged."""

import pytest
import torch
from torch import nn

from segmentation import models
from segmentation.fuse import fuse_batch_norms


@pytest.mark.parametrize("name", ["swaftnet", "unet-r18"])
def test_fused_network_gives_the_same_logits(name):
    torch.manual_seed(0)
    network = models.build(name, 4, segments=1, bf16=False).eval()
    for module in network.modules():  # statistics as after training, not the initial 0 / 1
        if isinstance(module, nn.BatchNorm2d):
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.5, 2.0)
            module.weight.data.uniform_(0.5, 1.5)
    image = torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        expected = network(image)
        norms_before = sum(isinstance(m, nn.BatchNorm2d) for m in network.modules())
        fuse_batch_norms(network)
        norms_after = sum(isinstance(m, nn.BatchNorm2d) for m in network.modules())
        torch.testing.assert_close(network(image), expected, atol=1e-4, rtol=1e-4)
    assert norms_after < norms_before
