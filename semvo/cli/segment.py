"""`semvo train-seg`: the segmentation network's training (segmentation.train), handed its own
options, help and errors; torch is imported only when the command runs."""

from __future__ import annotations

import argparse

from semvo.cli.common import Commands, add_forwarding


def add_commands(commands: Commands) -> None:
    """Add `train-seg`."""
    add_forwarding(
        commands,
        "train-seg",
        train_segmentation,
        "train the segmentation network (SwaftNet, DS-PASS) on CamVid, simulated or other label folders",
    )


def train_segmentation(args: argparse.Namespace, quiet: bool = False) -> int:
    from segmentation import train

    parser = argparse.ArgumentParser(prog="semvo train-seg", description=train.__doc__.splitlines()[0])
    train.add_arguments(parser)
    options = parser.parse_args(args.args)
    if quiet:
        options.no_progress = True
    return train.main(options)
