"""`semvo simulate`: argument definitions and entry point (thin: the work is in semvo.sim.simulate)."""

from __future__ import annotations

import argparse
from pathlib import Path

from semvo.errors import SemvoError

EXAMPLES = """examples:
  semvo simulate --list
  semvo simulate runs/sim --scenario campus-dynamic --frames 300 --resolution 640x480
  semvo simulate runs/car --scenario street-vehicle --seed 3 --panoramas --pinhole-views 50
  semvo simulate runs/crowd --scenario campus-dynamic --agent-density 3"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add `semvo simulate`'s arguments to `parser`."""
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = ((parser.epilog + "\n\n") if parser.epilog else "") + EXAMPLES
    parser.add_argument("out_dir", nargs="?", type=Path, metavar="OUT_DIR",
                        help="output sequence folder (must not exist or be empty)")
    parser.add_argument("--list", action="store_true", help="list the scenarios and exit")
    parser.add_argument("--scenario", default="campus-dynamic",
                        help="scenario name (see --list; default campus-dynamic)")
    parser.add_argument("--frames", type=int, default=None, help="number of frames (default: the scenario's)")
    parser.add_argument("--seed", type=int, default=1, help="world/agent/path seed (default 1)")
    parser.add_argument("--resolution", default=None, metavar="WxH",
                        help="image size, 4:3 (default: the scenario's, 1280x960; e.g. 640x480)")
    parser.add_argument("--panoramas", action="store_true",
                        help="also write panoramas/ and panorama_labels/ (unfolded)")
    parser.add_argument("--pinhole-views", type=int, default=0, metavar="N",
                        help="also render N perspective views (512x256, 90 deg) with labels into "
                             "pinhole_views/")
    parser.add_argument("--agent-density", type=float, default=1.0, metavar="F",
                        help="F times the scenario's moving agents (pedestrians, cyclists, cars): 0 = "
                             "none, i.e. the static twin of the same world, path and noise; 2 = twice "
                             "the traffic (default 1)")
    parser.add_argument("--no-depth", action="store_true", help="do not write depth/")
    parser.add_argument("--png", action="store_true", help="write images as PNG (default JPEG quality 95)")
    parser.add_argument("--jpeg-quality", type=int, default=95, metavar="Q",
                        help="JPEG quality of the images (default 95)")
    parser.add_argument("--workers", type=int, default=None,
                        help="rendering processes (default: one per CPU, at most 4; 1 = in this process)")


def run(args: argparse.Namespace, quiet: bool = False) -> int:
    """Run `semvo simulate`; raises SemvoError for bad input."""
    from semvo.sim.scenarios import SCENARIOS, get_scenario, with_agent_density

    if args.list:
        width = max(len(s.name) for s in SCENARIOS)
        for scenario in SCENARIOS:
            print(f"{scenario.name:<{width}}  {scenario.description}")
        return 0
    if args.out_dir is None:
        raise SemvoError("semvo simulate needs OUT_DIR (or --list)")
    from semvo.sim.simulate import parse_resolution, simulate_sequence

    scenario = with_agent_density(get_scenario(args.scenario), args.agent_density)
    resolution = parse_resolution(args.resolution) if args.resolution else scenario.resolution
    frames = scenario.frames if args.frames is None else args.frames
    progress = None
    if not quiet:
        from tqdm import tqdm

        def progress(iterable, total):
            return tqdm(iterable, total=total, desc=f"simulate {scenario.name}", unit="frame")

    written = simulate_sequence(scenario, args.out_dir, frames, args.seed, resolution, args.panoramas,
                                args.pinhole_views, not args.no_depth, "png" if args.png else "jpg", progress,
                                args.workers, args.jpeg_quality)
    if not quiet:
        print(f"wrote {written} frames to {args.out_dir}")
    return 0
