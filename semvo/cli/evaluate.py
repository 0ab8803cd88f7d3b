"""`semvo eval`: handed whole to eval's own command line (eval.cli), which has its own options,
help and error messages (eval never imports semvo)."""

from __future__ import annotations

import argparse

from semvo.cli.common import Commands, add_forwarding


def add_commands(commands: Commands) -> None:
    """Add `eval`."""
    add_forwarding(commands, "eval", evaluate, "trajectory accuracy and smoothness against ground truth")


def evaluate(args: argparse.Namespace, quiet: bool = False) -> int:
    from eval.cli import main

    return main(args.args)
