"""Folding batch norms into the convolutions before them, for inference."""

from __future__ import annotations

import torch
from torch import nn


def _fold(conv: nn.Conv2d, norm: nn.BatchNorm2d) -> None:
    """conv <- norm(conv(.)) with the norm's running statistics (eval-mode arithmetic)."""
    scale = norm.weight / torch.sqrt(norm.running_var + norm.eps)
    bias = conv.bias if conv.bias is not None else torch.zeros_like(norm.running_mean)
    conv.weight = nn.Parameter(conv.weight * scale.view(-1, 1, 1, 1))
    conv.bias = nn.Parameter(norm.bias + (bias - norm.running_mean) * scale)


@torch.no_grad()
def fuse_batch_norms(network: nn.Module) -> nn.Module:
    """Fold every BN that directly follows a convolution into it (in place; for inference only).

    Covers the encoder (stem, blocks, shortcuts) and the U-Net's conv-BN-ReLU; SwiftNet's decoder
    units are BN-ReLU-conv, whose BN comes before the conv and stays.
    """
    for module in network.modules():
        for conv_name, norm_name in (("conv1", "bn1"), ("conv2", "bn2")):
            conv, norm = getattr(module, conv_name, None), getattr(module, norm_name, None)
            if isinstance(conv, nn.Conv2d) and isinstance(norm, nn.BatchNorm2d):
                _fold(conv, norm)
                setattr(module, norm_name, nn.Identity())
        if isinstance(module, nn.Sequential):
            for index in range(len(module) - 1):
                if isinstance(module[index], nn.Conv2d) and isinstance(module[index + 1], nn.BatchNorm2d):
                    _fold(module[index], module[index + 1])
                    module[index + 1] = nn.Identity()
    return network
