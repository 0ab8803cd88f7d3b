"""`semvo simulate`: its arguments and its work are in semvo.sim.cli; this adds the command."""

from __future__ import annotations

from semvo.cli.common import Commands
from semvo.sim.cli import add_arguments, run


def add_commands(commands: Commands) -> None:
    """Add `simulate`."""
    parser = commands.add(
        "simulate",
        "render a synthetic PAL sequence with ground truth, labels and depth",
        "semvo simulate runs/sim --scenario campus-dynamic --frames 300",
        run,
    )
    add_arguments(parser)
