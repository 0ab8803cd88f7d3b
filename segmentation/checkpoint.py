"""Checkpoints: the weights with the network's configuration and the class table it predicts.

A checkpoint is a torch file holding a plain dict: format, config (the `NetworkConfig` fields),
classes (semvo's `classes:` list), family (the table's family), weights, and optionally training
(optimizer state, step, images seen, elapsed seconds: what --resume needs).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import torch

from segmentation.classes import ClassTable
from segmentation.errors import SegmentationError
from segmentation.models import NetworkConfig, SegmentationNetwork, build_from_config

FORMAT = "segmentation-checkpoint-1"


@dataclass
class Checkpoint:
    network: SegmentationNetwork
    classes: ClassTable
    training: dict | None
    """what training stored for --resume (None for a checkpoint without it)"""


def save(
    path: str | Path, network: SegmentationNetwork, classes: ClassTable, training: dict | None = None
) -> None:
    """Write `network`'s weights, configuration and class table (and `training`) to `path`, atomically."""
    if len(classes) != network.config.num_classes:
        raise ValueError(
            f"the class table has {len(classes)} classes, the network {network.config.num_classes}"
        )
    payload = {
        "format": FORMAT,
        "config": dataclasses.asdict(network.config),
        "classes": classes.to_list(),
        "family": classes.family,
        "weights": network.state_dict(),
        "training": training,
    }
    path = Path(path)
    partial = path.with_name(path.name + ".partial")
    torch.save(payload, partial)
    partial.replace(path)


def load(path: str | Path, **overrides) -> Checkpoint:
    """Read a checkpoint. overrides: `NetworkConfig` fields to change (segments, ring, bf16: the weights
    do not depend on them), e.g. a network trained on single images run on panoramas."""
    path = Path(path)
    if not path.is_file():
        raise SegmentationError(f"{path}: no such checkpoint")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises many kinds for a file that is not a checkpoint
        raise SegmentationError(f"{path}: not a readable checkpoint ({type(error).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise SegmentationError(f"{path}: not a {FORMAT} file")
    fixed = {"name", "num_classes"} & set(overrides)
    if fixed:
        raise ValueError(f"a checkpoint's {', '.join(sorted(fixed))} cannot be overridden")
    config = NetworkConfig(**{**payload["config"], **overrides})
    network = build_from_config(config)
    network.load_state_dict(payload["weights"])
    classes = ClassTable.from_list(payload["classes"], payload["family"], str(path))
    return Checkpoint(network, classes, payload["training"])
