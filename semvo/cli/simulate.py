"""`semvo simulate` (its arguments and its work are in semvo.sim.cli) and `semvo corrupt-labels`."""

from __future__ import annotations

import argparse
from pathlib import Path

from semvo.cli.common import Commands
from semvo.errors import SemvoError
from semvo.sim.cli import add_arguments, run


def add_commands(commands: Commands) -> None:
    """Add `simulate` and `corrupt-labels`."""
    parser = commands.add(
        "simulate",
        "render a synthetic PAL sequence with ground truth, labels and depth",
        "semvo simulate runs/sim --scenario campus-dynamic --frames 300",
        run,
    )
    add_arguments(parser)
    _add_corrupt_labels(commands)


NOISE_KINDS = ("boundary", "blobs", "flicker", "person-leak", "all")
"""semvo.sim.label_noise.NoiseKind's values, named here so that building the parser imports no numpy."""


def _add_corrupt_labels(commands: Commands) -> None:
    parser = commands.add(
        "corrupt-labels",
        "write a sequence's semantics/ labels with a segmentation network's kinds of error "
        "(docs/simulator.md, section Imperfect labels), for --semantics files",
        "semvo corrupt-labels runs/sim runs/sim-labels-all --kind all --seed 1\n"
        "  semvo run runs/sim --semantics files --semantics-dir runs/sim-labels-all",
        corrupt_labels,
    )
    parser.add_argument("sequence", type=Path, help="sequence folder with a semantics/ folder")
    parser.add_argument("out_dir", type=Path, metavar="OUT_DIR", help="new or empty folder for the PNGs")
    parser.add_argument("--kind", choices=NOISE_KINDS, default="all",
                        help="which corruption (default: all of them at once)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the corruption (default 0)")


def corrupt_labels(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.io import Sequence
    from semvo.sim.label_noise import write_corrupted_labels

    sequence = Sequence(args.sequence)
    if args.out_dir.exists() and (not args.out_dir.is_dir() or any(args.out_dir.iterdir())):
        raise SemvoError(f"{args.out_dir}: exists and is not an empty folder (choose a new one)")
    progress = None
    if not quiet:
        from tqdm import tqdm

        def progress(iterable, total):
            return tqdm(iterable, total=total, desc=f"corrupt-labels {args.kind}", unit="frame")

    share = write_corrupted_labels(sequence, args.out_dir, args.kind, args.seed, progress)
    print(f"{sequence.name}: {len(sequence)} label maps ({args.kind}, seed {args.seed}, "
          f"{100 * share:.1f}% of the valid pixels changed) -> {args.out_dir}")
    return 0
