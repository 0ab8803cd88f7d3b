"""How much could any semantic gate gain on a simulated scenario? Bounds from the same worlds.

    python eval/benchmarks/semantic_bound.py --seeds 51 52 53          # campus-dynamic, 500 frames
    python eval/benchmarks/semantic_bound.py --seeds 1 --frames 100 --resolution 640 480
    python eval/benchmarks/semantic_bound.py --seeds 51 52 53 --ransac-seeds 0 1
    python eval/benchmarks/semantic_bound.py --seeds 51 52 53 --agent-density 3   # 3x the traffic

For each seed it renders (kept in --cache) the scenario and its *static twin*: the same
scenario without agents, so the same world, camera path and sensor noise. From the two depth
maps it writes *oracle* labels: the ground-truth labels with every pixel of a moving agent
relabelled `person` (where the scenario's render is nearer than the twin's). Then it runs:

- none, consistency, policy, both: the odometry with the gate off, each part, and `--semantics gt`;
- oracle: `--semantics files` on the oracle labels with the whole gate and only `person` dropped,
  i.e. perfect knowledge of what moves (parked cars are kept);
- static twin: the twin with the gate off, as if every agent were removed from the world;
- on request (`--variants`), the whole gate with one opt-in option: `verify`
  (semantics.gate.policy_verifies_motion) or `guided` (semantics.gate.policy_guides_detection).

It prints ATE % (Sim3, of the path length) and velocity error std (m/s) per seed, and their
means with the change against none and its 90% paired bootstrap interval over the seeds
(eval.paired; with 3-6 seeds it is still too narrow, so read it as the least uncertainty).

ATE on these runs is dominated by a slow scale drift whose size each run decides by chance: on
18 seeds, changing only the seed of the RANSAC draws moved the mean ATE of `none` by 39%. So
`--ransac-seeds A B ...` runs every variant once per RANSAC seed (the odometry's `seed`), uses
the mean over them per world seed, and prints a control line: `none` with each further RANSAC
seed against the first, the change that chance alone makes.
When the static twin is hardly better than none, the agents do not limit the accuracy and no
gate can gain much there. This is a script, not part of the `eval` package: it runs semvo.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
from pathlib import Path

import numpy as np
from odometry import print_table  # this folder's odometry benchmark

VARIANTS = ["none", "consistency", "policy", "both", "oracle", "static twin"]
GATE_OPTIONS = {"verify": "policy_verifies_motion", "guided": "policy_guides_detection"}
"""Extra variants: `--semantics gt` with the whole gate and this opt-in gate option on."""


def moving_agent_mask(depth_scene_m: np.ndarray, depth_twin_m: np.ndarray) -> np.ndarray:
    """bool [H, W]: pixels where the scene is nearer than its agent-free twin (NaN = nothing),
    by more than 5 cm or 2% of the twin's range."""
    twin = np.nan_to_num(depth_twin_m, nan=np.inf)
    margin = np.maximum(0.05, 0.02 * np.where(np.isfinite(twin), twin, 0.0))
    return np.isfinite(depth_scene_m) & (depth_scene_m < twin - margin)


def render(scenario, seed: int, frames: int, resolution: tuple[int, int], out: Path) -> Path:
    from semvo.sim.simulate import simulate_sequence

    if not (out / "times.txt").is_file():
        print(f"rendering {out.name} ...", file=sys.stderr, flush=True)
        simulate_sequence(scenario, out, frames, seed, resolution)
    return out


def write_oracle_labels(scene: Path, twin: Path, out: Path) -> tuple[Path, float]:
    """Oracle label PNGs for `scene` into `out` (kept: written once, with the mean moving share
    in moving_share.txt, written last); returns the folder and that share."""
    from semvo.io import Sequence
    from semvo.io.images import write_labels

    share_file = out / "moving_share.txt"
    if share_file.is_file():
        return out, float(share_file.read_text())
    scene_seq, twin_seq = Sequence(scene), Sequence(twin)
    person = scene_seq.classes["person"].id
    out.mkdir(parents=True, exist_ok=True)
    shares = []
    for index, image_path in enumerate(scene_seq.image_paths):
        moving = moving_agent_mask(scene_seq.read_depth(index), twin_seq.read_depth(index))
        labels = scene_seq.read_semantics(index).copy()
        labels[moving] = person
        write_labels(out / f"{image_path.stem}.png", labels)
        shares.append(float(moving.mean()))
    share = float(np.mean(shares))
    share_file.write_text(f"{share!r}\n")
    return out, share


def run_variant(variant: str, scene: Path, twin: Path, oracle: Path, out: Path,
                ransac_seed: int = 0) -> dict:
    from semvo.config import make_config, with_semantics
    from semvo.io import Sequence
    from semvo.runner import run_sequence

    if variant == "none":
        path, config = scene, with_semantics(make_config(), "none")
    elif variant == "static twin":
        path, config = twin, with_semantics(make_config(), "none")
    elif variant in GATE_OPTIONS:
        option = make_config("default", {"semantics": {"gate": {GATE_OPTIONS[variant]: True}}})
        path, config = scene, with_semantics(option, "gt", "both")
    elif variant == "oracle":
        only_movers = make_config("default", {"semantics": {"gate": {"drop_classes": ["person"]}}})
        path, config = scene, with_semantics(only_movers, "files", "both", semantics_dir=str(oracle))
    else:
        path, config = scene, with_semantics(make_config(), "gt", variant)
    config = dataclasses.replace(config, seed=ransac_seed)
    return run_sequence(Sequence(path), config, out, quiet=True, overwrite=True)  # the study owns its runs


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, nargs="+", required=True, help="world seeds to render and run")
    parser.add_argument("--scenario", default="campus-dynamic", help="a scenario with moving agents")
    parser.add_argument("--frames", type=int, default=500)
    parser.add_argument("--agent-density", type=float, default=1.0, metavar="F",
                        help="F times the scenario's moving agents (as semvo simulate --agent-density; "
                        "the static twin is the same for every F)")
    parser.add_argument("--resolution", type=int, nargs=2, default=[1280, 960], metavar=("W", "H"))
    parser.add_argument("--cache", type=Path, default=Path("runs/semantic_bound"),
                        help="where sequences, oracle labels and runs are kept")
    parser.add_argument("--variants", nargs="+", default=VARIANTS, choices=[*VARIANTS, *GATE_OPTIONS],
                        metavar="VARIANT", help=f"what to run (default: all of {', '.join(VARIANTS)}; "
                        f"also {', '.join(GATE_OPTIONS)}); none is always run, as the reference")
    parser.add_argument("--ransac-seeds", type=int, nargs="+", default=[0], metavar="SEED",
                        help="run every variant with each of these RANSAC seeds and average the "
                        "figures per world seed; 2 or more also print the chance control (default: 0)")
    args = parser.parse_args(argv)
    if len(set(args.ransac_seeds)) != len(args.ransac_seeds):
        parser.error("--ransac-seeds must not repeat a seed")

    from eval.paired import format_change
    from semvo.errors import SemvoError
    from semvo.sim.scenarios import get_scenario, with_agent_density
    from semvo.sim.traffic import AgentDensity

    try:
        base_scenario = get_scenario(args.scenario)
        scenario = with_agent_density(base_scenario, args.agent_density)
    except SemvoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    if scenario.agents == AgentDensity():
        print(f"error: scenario {scenario.name} has no moving agents: nothing to bound", file=sys.stderr)
        return 1
    twin_scenario = dataclasses.replace(base_scenario, name=f"{scenario.name}-static-twin",
                                        agents=AgentDensity())
    resolution = (args.resolution[0], args.resolution[1])
    variants = ["none", *(v for v in args.variants if v != "none")]
    rows, figures = [], {variant: [] for variant in variants}
    none_by_ransac_seed: list[list[tuple]] = []  # [world seed][RANSAC seed] -> (ATE, vel, tracked)
    for seed in args.seeds:
        base_tag = f"{scenario.name}-{seed}-{args.frames}-{resolution[0]}x{resolution[1]}"
        tag = base_tag if args.agent_density == 1 else f"{base_tag}-agents{args.agent_density:g}x"
        scene = render(scenario, seed, args.frames, resolution, args.cache / tag)
        twin = render(twin_scenario, seed, args.frames, resolution, args.cache / f"{base_tag}-static-twin")
        oracle, share = write_oracle_labels(scene, twin, args.cache / f"{tag}-oracle-labels")
        row = {"seed": seed, "moving share": share}
        for variant in variants:
            runs = []
            for ransac_seed in args.ransac_seeds:
                print(f"seed {seed}: {variant} (RANSAC seed {ransac_seed}) ...", file=sys.stderr, flush=True)
                suffix = f"-ransac{ransac_seed}" if ransac_seed else ""  # seed 0: the older cache names
                summary = run_variant(variant, scene, twin, oracle,
                                      args.cache / "runs" / f"{tag}-{variant}{suffix}", ransac_seed)
                runs.append((summary["ape_trans_rmse_pct"], summary["velocity_err_std"],
                             summary["tracked_fraction"]))
            if variant == "none":
                none_by_ransac_seed.append(runs)
            ate, velocity = (statistics.mean(run[k] for run in runs) for k in (0, 1))
            figures[variant].append((ate, velocity, min(run[2] for run in runs)))
            row[variant] = f"{ate:.3f} / {velocity:.4f}"
        rows.append(row)
    density = "" if args.agent_density == 1 else f" with {args.agent_density:g}x its moving agents"
    print(f"{scenario.name}{density}, {args.frames} frames at {resolution[0]}x{resolution[1]}: "
          "ATE % / velocity error std m/s (moving share: of the image's pixels)"
          + (f", each the mean over RANSAC seeds {' '.join(map(str, args.ransac_seeds))}"
             if len(args.ransac_seeds) > 1 else ""))
    print_table(rows, ["seed", "moving share", *variants])
    print()
    means = []
    for variant in variants:
        row = {"variant": variant, "worst tracked": min(f[2] for f in figures[variant])}
        for k, name in ((0, "ATE %"), (1, "vel err std")):
            row[f"mean {name}"] = statistics.mean(f[k] for f in figures[variant])
            row[f"{name} vs none"] = format_change(
                [f[k] for f in figures[variant]], [f[k] for f in figures["none"]])
        means.append(row)
    print_table(means, ["variant", "mean ATE %", "ATE % vs none", "mean vel err std",
                        "vel err std vs none", "worst tracked"])
    if len(args.seeds) > 1:
        print("(vs none: change of the mean, and its 90% paired bootstrap interval over the seeds)")
    for k in range(1, len(args.ransac_seeds)):
        first, other = args.ransac_seeds[0], args.ransac_seeds[k]
        changes = [format_change([runs[k][i] for runs in none_by_ransac_seed],
                                 [runs[0][i] for runs in none_by_ransac_seed]) for i in (0, 1)]
        print(f"control, chance alone: none with RANSAC seed {other} against seed {first}: "
              f"ATE {changes[0]}, velocity error std {changes[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
