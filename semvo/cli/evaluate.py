"""`semvo eval`: handed whole to eval's own command line (eval.cli), which has its own options,
help and error messages (eval never imports semvo)."""

from __future__ import annotations

import argparse

from semvo.cli.common import Commands


def add_commands(commands: Commands) -> None:
    """Add `eval`."""
    parser = commands.add_parser(
        "eval",
        evaluate,
        help="trajectory accuracy and smoothness against ground truth",
        add_help=False,
        # No word after `eval` starts with NUL, so none is taken as an option here: all of them,
        # --help included, go to eval's parser.
        prefix_chars="\0",
    )
    parser.add_argument("args", nargs=argparse.REMAINDER)


def evaluate(args: argparse.Namespace, quiet: bool = False) -> int:
    from eval.cli import main

    return main(args.args)
