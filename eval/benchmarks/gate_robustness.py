"""Does the semantic gate survive imperfect labels? The gate on corrupted ground-truth labels.

    python eval/benchmarks/gate_robustness.py --seeds 950 951                      # campus-crowd
    python eval/benchmarks/gate_robustness.py --seeds 950 951 --kinds blobs all --frames 100
    python eval/benchmarks/gate_robustness.py --seeds 950 951 --gate-option policy_verifies_motion=true

A network's labels are not ground truth. For each world seed this renders (kept in --cache) the
scenario, writes its gt labels corrupted by each kind of semvo.sim.label_noise (boundaries moved
2-4 px, 5% of the pixels in wrong-class blobs, per-frame flicker, person leaking onto the
ground, all at once; the noise seeded by the world seed; kept in --cache), and runs:

- none: the odometry with the gate off, the reference;
- gt: the whole gate on the sequence's ground-truth labels;
- one variant per corruption kind: the whole gate on those labels (`--semantics files`).

Every variant runs once per RANSAC seed (`--ransac-seeds`, the odometry's `seed`); the figures
are their mean per world seed, then the mean over the world seeds. Runs are always redone (the
gate is being changed; a kept run could be of older code). `--gate-option KEY=VALUE` (repeatable,
VALUE read as YAML: true, 3, [person, car]) sets a field of semantics.gate in every run.

The table has per variant: ATE (% of the path, Sim3) and velocity error std (m/s) with their
change against none; the velocity std along each axis (m/s, in the ground truth's axes); the
share of frames tracked (summary.json's tracked_fraction: frames with a pose), mean and worst
over the runs; the share of tracked features the gate rejected (stats.csv); the share of the
valid pixels the corruption changed; and the share of the gt gain kept, (none - variant) /
(none - gt), for ATE and for velocity error std. Intervals are 90% paired bootstrap intervals
over the world seeds (eval.paired; with few seeds they are too narrow, read them as the least
uncertainty); the gain kept's is that of the mean of none - variant against the mean of
none - gt. A control line shows what the RANSAC seed alone changes. This is a script, not part
of the `eval` package: it runs semvo.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import statistics
import sys
from pathlib import Path

import numpy as np
from odometry import print_table  # this folder's odometry benchmark
from semantic_bound import render  # renders once into the cache

KINDS = ["boundary", "blobs", "flicker", "person-leak", "all"]


def parse_gate_options(options: list[str]) -> dict:
    """{"KEY": value} of `KEY=VALUE` words, each VALUE read as YAML; ValueError names a bad word."""
    import yaml

    parsed = {}
    for option in options:
        key, equals, value = option.partition("=")
        if not equals or not key:
            raise ValueError(f"--gate-option {option!r}: expected KEY=VALUE")
        parsed[key.strip()] = yaml.safe_load(value)
    return parsed


def gate_tag(gate_options: dict) -> str:
    """'' without options, else '-gate' and 8 hex digits of them: the runs' folder names."""
    if not gate_options:
        return ""
    return "-gate" + hashlib.sha1(json.dumps(gate_options, sort_keys=True).encode()).hexdigest()[:8]


def write_noisy_labels(scene: Path, kind: str, seed: int, out: Path) -> tuple[Path, float]:
    """`scene`'s labels corrupted by `kind` (noise seed `seed`) into `out`, kept: written once,
    with the mean share of the valid pixels changed in changed_share.txt, written last."""
    from semvo.io import Sequence
    from semvo.sim.label_noise import write_corrupted_labels

    share_file = out / "changed_share.txt"
    if share_file.is_file():
        return out, float(share_file.read_text())
    print(f"writing {out.name} ...", file=sys.stderr, flush=True)
    share = write_corrupted_labels(Sequence(scene), out, kind, seed)
    share_file.write_text(f"{share!r}\n")
    return out, share


def run_variant(variant: str, scene: Path, labels: Path | None, gate_options: dict, out: Path,
                ransac_seed: int) -> dict:
    """Figures of one run: ATE %, velocity error std, velocity std xyz, tracked and rejected share
    (None where the run gave none)."""
    from semvo.config import make_config, with_semantics
    from semvo.io import Sequence
    from semvo.runner import run_and_evaluate

    base = make_config("default", {"semantics": {"gate": gate_options}}, "--gate-option")
    if variant == "none":
        config = with_semantics(base, "none")
    elif variant == "gt":
        config = with_semantics(base, "gt", "both")
    else:
        config = with_semantics(base, "files", "both", semantics_dir=str(labels))
    config = dataclasses.replace(config, seed=ransac_seed)
    result = run_and_evaluate(Sequence(scene), config, out, quiet=True, overwrite=True)
    metrics = result.metrics or {}
    velocity_std = metrics.get("velocity_std_xyz")
    return {
        "ate": result.summary.get("ape_trans_rmse_pct"),
        "vel err": result.summary.get("velocity_err_std"),
        "vel std": list(velocity_std) if velocity_std is not None else None,
        "tracked": result.summary.get("tracked_fraction"),
        "rejected": metrics.get("semantic_rejection_rate"),
    }


def _mean(values) -> float | None:
    """Mean of `values`, None if any is None."""
    values = list(values)
    return None if any(v is None for v in values) else statistics.mean(values)


def gain_kept(variant: list[float], gt: list[float], none: list[float]) -> str:
    """'72% [40%, 95%]': (mean(none) - mean(variant)) / (mean(none) - mean(gt)) over the world
    seeds, with a 90% paired interval from 2 seeds on; n/a when gt gains nothing on average."""
    from eval.paired import change_of_means

    lost_by_variant = np.subtract(none, variant)
    lost_by_gt = np.subtract(none, gt)
    if not lost_by_gt.mean() > 0:
        return "n/a (gt gains nothing)"
    kept = lost_by_variant.mean() / lost_by_gt.mean()
    if len(none) < 2:
        return f"{100 * kept:.0f}%"
    paired = change_of_means(lost_by_variant, lost_by_gt)  # change + 1 is the ratio of the means
    return f"{100 * kept:.0f}% [{100 * (1 + paired.low):.0f}%, {100 * (1 + paired.high):.0f}%]"


def summary_rows(variants: list[str], figures: dict, shares: dict) -> list[dict]:
    """One row per variant of the table (module docstring); `figures[variant]` holds, per world
    seed, the figures averaged over its RANSAC seeds, plus "worst tracked"."""
    from eval.paired import format_change

    def series(variant, key):
        return [seed_figures[key] for seed_figures in figures[variant]]

    rows = []
    for variant in variants:
        changed = {"none": "", "gt": 0.0}.get(variant, shares.get(variant))
        row = {"variant": variant, "labels changed": changed,
               "ATE % gain kept": "", "vel err std gain kept": ""}
        for key, name in (("ate", "ATE %"), ("vel err", "vel err std")):
            values, reference = series(variant, key), series("none", key)
            complete = None not in values and None not in reference
            row[name] = _mean(values)
            compared = complete and variant != "none"
            row[f"{name} vs none"] = format_change(values, reference) if compared else ""
            if variant not in ("none", "gt"):
                gt = series("gt", key)
                row[f"{name} gain kept"] = (gain_kept(values, gt, reference)
                                            if complete and None not in gt else "n/a")
        velocity_std = series(variant, "vel std")
        if None not in velocity_std:
            means = np.mean(velocity_std, axis=0)
            row["vel std x/y/z"] = "/".join(f"{value:.3f}" for value in means)
        row["tracked"] = _mean(series(variant, "tracked"))
        row["worst tracked"] = min(series(variant, "worst tracked"))
        row["rejected"] = _mean(series(variant, "rejected"))
        rows.append(row)
    return rows


def per_seed_rows(seeds: list[int], variants: list[str], figures: dict) -> list[dict]:
    """One row per world seed: 'ATE / velocity error std / worst tracked' of every variant."""

    def show(seed_figures: dict) -> str:
        cells = [(seed_figures["ate"], 3), (seed_figures["vel err"], 4), (seed_figures["worst tracked"], 2)]
        return " / ".join("n/a" if value is None else f"{value:.{digits}f}" for value, digits in cells)

    return [{"seed": seed, **{variant: show(figures[variant][i]) for variant in variants}}
            for i, seed in enumerate(seeds)]


COLUMNS = ["variant", "labels changed", "ATE %", "ATE % vs none", "ATE % gain kept", "vel err std",
           "vel err std vs none", "vel err std gain kept", "vel std x/y/z", "tracked", "worst tracked",
           "rejected"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, nargs="+", required=True,
                        help="world seeds to render and run (also the label noise's seeds)")
    parser.add_argument("--scenario", default="campus-crowd", help="a scenario with moving agents")
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--resolution", type=int, nargs=2, default=[640, 480], metavar=("W", "H"))
    parser.add_argument("--cache", type=Path, default=Path("runs/gate_robustness"),
                        help="where sequences, corrupted labels and runs are kept")
    parser.add_argument("--kinds", nargs="+", default=KINDS, choices=KINDS, metavar="KIND",
                        help=f"label corruptions to run the gate on (default: all of {', '.join(KINDS)})")
    parser.add_argument("--ransac-seeds", type=int, nargs="+", default=[0, 1], metavar="SEED",
                        help="run every variant with each of these RANSAC seeds and average the "
                        "figures per world seed; 2 or more also print the chance control (default: 0 1)")
    parser.add_argument("--gate-option", action="append", default=[], metavar="KEY=VALUE",
                        help="a field of semantics.gate for every run (VALUE as YAML), repeatable")
    args = parser.parse_args(argv)
    if len(set(args.ransac_seeds)) != len(args.ransac_seeds):
        parser.error("--ransac-seeds must not repeat a seed")
    if len(set(args.kinds)) != len(args.kinds):
        parser.error("--kinds must not repeat a kind")

    from eval.paired import format_change
    from semvo.config import make_config
    from semvo.errors import SemvoError
    from semvo.sim.scenarios import get_scenario

    try:
        gate_options = parse_gate_options(args.gate_option)
        make_config("default", {"semantics": {"gate": gate_options}}, "--gate-option")  # checked up front
        scenario = get_scenario(args.scenario)
    except (ValueError, SemvoError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    resolution = (args.resolution[0], args.resolution[1])
    variants = ["none", "gt", *args.kinds]
    figures = {variant: [] for variant in variants}
    shares: dict[str, list[float]] = {kind: [] for kind in args.kinds}
    none_by_ransac_seed: list[list[dict]] = []  # [world seed][RANSAC seed] -> figures
    for seed in args.seeds:
        tag = f"{scenario.name}-{seed}-{args.frames}-{resolution[0]}x{resolution[1]}"
        scene = render(scenario, seed, args.frames, resolution, args.cache / tag)
        for variant in variants:
            labels = None
            if variant in args.kinds:
                labels_dir = args.cache / f"{tag}-labels-{variant}"
                labels, share = write_noisy_labels(scene, variant, seed, labels_dir)
                shares[variant].append(share)
            runs = []
            for ransac_seed in args.ransac_seeds:
                print(f"seed {seed}: {variant} (RANSAC seed {ransac_seed}) ...", file=sys.stderr, flush=True)
                out = args.cache / "runs" / f"{tag}-{variant}{gate_tag(gate_options)}-ransac{ransac_seed}"
                runs.append(run_variant(variant, scene, labels, gate_options, out, ransac_seed))
            if variant == "none":
                none_by_ransac_seed.append(runs)
            seed_figures = {key: _mean(run[key] for run in runs)
                            for key in ("ate", "vel err", "tracked", "rejected")}
            velocity_std = [run["vel std"] for run in runs]
            seed_figures["vel std"] = (None if None in velocity_std
                                       else list(np.mean(velocity_std, axis=0)))
            seed_figures["worst tracked"] = min(run["tracked"] for run in runs)
            figures[variant].append(seed_figures)
    options = ", ".join(f"{key}={value}" for key, value in gate_options.items()) or "defaults"
    print(f"{scenario.name}, seeds {' '.join(map(str, args.seeds))}, {args.frames} frames at "
          f"{resolution[0]}x{resolution[1]}, RANSAC seeds {' '.join(map(str, args.ransac_seeds))}, "
          f"gate options: {options}")
    print_table(per_seed_rows(args.seeds, variants, figures), ["seed", *variants])
    print("(per seed: ATE % / velocity error std m/s / worst tracked share over the RANSAC seeds)")
    print()
    print_table(summary_rows(variants, figures, {k: statistics.mean(v) for k, v in shares.items()}), COLUMNS)
    if len(args.seeds) > 1:
        print("(vs none: change of the mean over the world seeds; gain kept: (none - variant) / "
              "(none - gt); [90% paired bootstrap interval over the world seeds])")
    for k in range(1, len(args.ransac_seeds)):
        changes = []
        for key in ("ate", "vel err"):
            values = [runs[k][key] for runs in none_by_ransac_seed]
            reference = [runs[0][key] for runs in none_by_ransac_seed]
            changes.append("n/a" if None in values or None in reference else format_change(values, reference))
        print(f"control, chance alone: none with RANSAC seed {args.ransac_seeds[k]} against seed "
              f"{args.ransac_seeds[0]}: ATE {changes[0]}, velocity error std {changes[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
