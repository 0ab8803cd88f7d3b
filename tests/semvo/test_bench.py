"""`semvo compare` and the sample / KITTI runs end to end."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from semvo.bench import machine_description

REPO_ROOT = Path(__file__).resolve().parents[2]
SAMPLE = REPO_ROOT / "sequences" / "sample"


def semvo(*args) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "semvo.cli", *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, cwd=REPO_ROOT)


def test_run_on_the_bundled_sample_with_semantics(tmp_path):
    result = semvo("run", SAMPLE, "--semantics", "gt", "--out", tmp_path / "run", "-q")
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["semantics"] == "gt" and summary["tracked_fraction"] >= 0.95
    assert summary["ape_trans_rmse_pct"] < 2.0
    rows = (tmp_path / "run" / "stats.csv").read_text().splitlines()[1:]
    assert sum(int(row.split(",")[4]) for row in rows) > 0, "the gate rejects tracks on the sample"


@pytest.mark.slow
def test_compare_writes_report_metrics_and_plots(tmp_path):
    result = semvo("compare", SAMPLE, "--out", tmp_path / "cmp", "-q")
    assert result.returncode == 0, result.stderr
    metrics = json.loads((tmp_path / "cmp" / "metrics.json").read_text())
    runs = metrics["sequences"]["campus-dynamic-1"]
    assert set(runs) == {"none", "consistency", "policy", "both"}
    assert runs["none"]["semantic_rejection_rate"] == 0 and runs["both"]["semantic_rejection_rate"] > 0
    # two RANSAC seeds by default: the figures are their mean, and the seed's own effect is shown
    assert runs["both"]["ransac_seeds"] == [0, 1]
    seed_ates = [runs["both"]["runs"][seed]["ape_trans_rmse"] for seed in ("0", "1")]
    assert runs["both"]["ape_trans_rmse"] == pytest.approx(sum(seed_ates) / 2)
    assert (tmp_path / "cmp" / "runs" / "campus-dynamic-1-none-ransac1" / "summary.json").is_file()
    report = (tmp_path / "cmp" / "report.md").read_text()
    assert "change both vs none" in report and "| chance: none seed 1 vs seed 0 |" in report
    assert "## Mean over" not in report  # one sequence: its table is the mean
    for kind in ("topview", "velocity", "error"):
        assert (tmp_path / "cmp" / "plots" / f"campus-dynamic-1_{kind}.png").stat().st_size > 1000
    again = semvo("compare", *(tmp_path / "cmp" / "runs").iterdir(), "--out", tmp_path / "collected", "-q")
    assert again.returncode == 0, again.stderr
    collected = json.loads((tmp_path / "collected" / "metrics.json").read_text())["sequences"]
    assert collected["campus-dynamic-1"]["both"]["ape_trans_rmse"] == runs["both"]["ape_trans_rmse"]
    assert collected["campus-dynamic-1"]["both"]["ransac_seeds"] == [0, 1]


@pytest.mark.shared_data
@pytest.mark.slow
def test_kitti_excerpt_accuracy(shared_data_dir, tmp_path):
    assert semvo("from-kitti", shared_data_dir / "kitti_excerpt" / "seq1", tmp_path / "seq").returncode == 0
    result = semvo("run", tmp_path / "seq", "--out", tmp_path / "run", "-q")
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["tracked_fraction"] >= 0.95
    assert summary["ape_trans_rmse_pct"] <= 0.5


def test_results_mean_over_dynamic_sequences_with_paired_intervals():
    """The summary of `semvo bench`: means over the sequences with moving agents that every variant
    tracked, and each change against none with its paired interval."""
    from semvo.bench import format_results

    rows = []
    for sequence, none_ate in (("dyn-a", 0.1), ("dyn-b", 0.3), ("dyn-c", 0.2)):
        for variant, factor in (("none", 1.0), ("both", 0.5)):
            rows.append({"sequence": sequence, "variant": variant, "dynamic": True, "tracked_fraction": 1.0,
                         "ape_trans_rmse_pct": none_ate * factor, "velocity_err_std": 0.02})
    rows.append({"sequence": "static", "variant": "none", "dynamic": False, "tracked_fraction": 1.0,
                 "ape_trans_rmse_pct": 5.0, "velocity_err_std": 1.0})
    rows += [{"sequence": "lost", "variant": variant, "dynamic": True, "tracked_fraction": fraction,
              "ape_trans_rmse_pct": 9.0, "velocity_err_std": 1.0}
             for variant, fraction in (("none", 1.0), ("both", 0.5))]
    report = format_results(rows)
    assert "left out of the mean below" in report and "lost" in report
    lines = {line.split(" | ")[0]: line for line in report.splitlines() if line.startswith("| none |")
             or line.startswith("| both |")}
    assert lines["| none"] == "| none | 0.200 | 0.0200 | +0.0% [+0%, +0%] | +0.0% [+0%, +0%] |"
    # Halved on every sequence: -50%, and the interval has no width (the factor never varies).
    assert lines["| both"] == "| both | 0.100 | 0.0200 | -50.0% [-50%, -50%] | +0.0% [+0%, +0%] |"
    assert "90% paired bootstrap interval" in report and "3 sequences" in report


def test_compare_report_over_several_sequences_gives_paired_intervals():
    from semvo.bench import _means, format_report
    from semvo.config import SemanticsMode

    results = {
        name: {"none": {"ape_trans_rmse_pct": ate, "velocity_err_std": 0.02},
               "both": {"ape_trans_rmse_pct": 0.5 * ate, "velocity_err_std": None}}
        for name, ate in (("a", 0.1), ("b", 0.4))
    }
    report = format_report(results, _means(results), SemanticsMode.GT, {})
    assert "| both | -50.0% [-50%, -50%] | n/a |" in report  # a missing figure gives no interval
    single = {"a": results["a"]}
    assert "paired bootstrap" not in format_report(single, _means(single), SemanticsMode.GT, {})


def test_compare_report_shows_what_the_ransac_seed_alone_changes():
    """With two seeds a sequence's table gives each variant's seed mean and a `chance` row
    (none, seed 1 against seed 0); with one seed the report says that a change may be chance."""
    from semvo.bench import _averaged_runs, _means, format_report
    from semvo.config import SemanticsMode

    def metrics(ate):
        return {"ape_trans_rmse_pct": ate, "velocity_err_std": 0.02, "run_dir": f"run-{ate}"}

    runs = {"none": _averaged_runs({0: metrics(0.2), 1: metrics(0.3)}),
            "both": _averaged_runs({0: metrics(0.1), 1: metrics(0.15)})}
    assert runs["none"]["ape_trans_rmse_pct"] == pytest.approx(0.25) and runs["none"]["run_dir"] == "run-0.2"
    report = format_report({"a": runs}, {}, SemanticsMode.GT, {})
    rows = {line.split(" | ")[0]: line.split(" | ") for line in report.splitlines() if line.startswith("| ")}
    assert rows["| change both vs none"][1] == "-50.0%"  # 0.125 against 0.25
    assert rows["| chance: none seed 1 vs seed 0"][1] == "+50.0%"
    assert "RANSAC seeds 0, 1" in report and "## Mean over" not in report
    # over two sequences the mean's paired table has the chance row too
    other = {"none": _averaged_runs({0: metrics(0.4), 1: metrics(0.6)}),
             "both": _averaged_runs({0: metrics(0.2), 1: metrics(0.3)})}
    report = format_report({"a": runs, "b": other}, _means({"a": runs, "b": other}), SemanticsMode.GT, {})
    paired = report[report.index("paired bootstrap interval over the sequences"):]
    assert "| both | -50.0% [-50%, -50%] |" in paired
    assert "| chance: none seed 1 vs seed 0 | +50.0% [+50%, +50%] |" in paired
    single = {"a": {name: _averaged_runs({0: run["runs"]["0"]}) for name, run in runs.items()}}
    report = format_report(single, {}, SemanticsMode.GT, {})
    assert "chance:" not in report and "may be chance" in report


def test_results_average_the_ransac_seeds_and_show_the_chance_control():
    """Two RANSAC seeds per run: the means average them per sequence first, and `none` with seed
    1 against seed 0 is reported as the change chance alone makes."""
    from semvo.bench import format_results

    rows = []
    for sequence, none_ate in (("dyn-a", 0.1), ("dyn-b", 0.3)):
        for ransac_seed, chance in ((0, 1.0), (1, 1.5)):
            for variant, factor in (("none", 1.0), ("both", 0.8)):
                rows.append({"sequence": sequence, "variant": variant, "dynamic": True,
                             "ransac_seed": ransac_seed, "tracked_fraction": 1.0,
                             "ape_trans_rmse_pct": none_ate * chance * factor, "velocity_err_std": 0.02})
    report = format_results(rows)
    assert "RANSAC seeds 0, 1" in report and "| dyn-a | none | 1 |" in report
    lines = {line.split(" | ")[0]: line for line in report.splitlines()
             if line.startswith(("| none |", "| both |"))}
    # none: (0.1 + 0.15) / 2 and (0.3 + 0.45) / 2, mean 0.25; both 0.8 of that on every sequence
    assert lines["| none"].startswith("| none | 0.250 | 0.0200 |")
    assert lines["| both"] == "| both | 0.200 | 0.0200 | -20.0% [-20%, -20%] | +0.0% [+0%, +0%] |"
    assert ("`none` with RANSAC seed 1 against seed 0 changes the mean ATE by +50.0% [+50%, +50%]"
            in report)
    assert "Chance alone" not in format_results([row for row in rows if row["ransac_seed"] == 0])


def test_results_name_the_machine_and_libraries():
    """Frames/s figures compare only on the same CPU and library versions: RESULTS.md says which."""
    import numpy

    description = machine_description()
    assert f"{os.cpu_count()} cores" in description and f"numpy {numpy.__version__}" in description
    assert "gtsam" in description and "OpenCV" in description


def test_compare_without_ground_truth_compares_smoothness_in_no_scale(tmp_path):
    """A recording of one's own: labels but no groundtruth.txt. compare runs every variant and
    reports scale-free smoothness (each monocular run has its own scale), not accuracy."""
    recording = shutil.copytree(SAMPLE, tmp_path / "recording")
    (recording / "groundtruth.txt").unlink()
    result = semvo("compare", recording, "--out", tmp_path / "cmp", "--ransac-seeds", "0", "-q")
    assert result.returncode == 0, result.stderr
    report = (tmp_path / "cmp" / "report.md").read_text()
    assert "only smoothness is compared" in report and "ATE %" not in report
    assert "| variant | speed std / mean speed |" in report and "change both vs none" in report
    runs = json.loads((tmp_path / "cmp" / "metrics.json").read_text())["sequences"]["campus-dynamic-1"]
    assert set(runs) == {"none", "consistency", "policy", "both"}
    for metrics in runs.values():
        assert metrics["ape_trans_rmse_pct"] is None and 0 < metrics["relative_speed_std"] < 1
    assert runs["both"]["semantic_rejection_rate"] > 0 == runs["none"]["semantic_rejection_rate"]
    assert (tmp_path / "cmp" / "plots" / "campus-dynamic-1_speed.png").stat().st_size > 1000


def test_the_gate_reads_label_ids_through_the_sequences_own_class_table(tmp_path):
    """meta.yaml may number the classes its own way: the same labels under permuted ids give
    the very same run with the gate on as the original numbering."""
    import cv2
    import numpy as np
    import yaml

    renumbered = shutil.copytree(SAMPLE, tmp_path / "renumbered")
    meta = yaml.safe_load((renumbered / "meta.yaml").read_text())
    new_id = {entry["id"]: 100 + (7 * k) % len(meta["classes"]) for k, entry in enumerate(meta["classes"])}
    for entry in meta["classes"]:
        entry["id"] = new_id[entry["id"]]
    (renumbered / "meta.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    lookup = np.full(256, 255, np.uint8)
    for old, new in new_id.items():
        lookup[old] = new
    for path in (renumbered / "semantics").glob("*.png"):
        cv2.imwrite(str(path), lookup[cv2.imread(str(path), cv2.IMREAD_UNCHANGED)])
    for name, folder in (("original", SAMPLE), ("renumbered", renumbered)):
        result = semvo("run", folder, "--semantics", "gt", "--out", tmp_path / name, "--max-frames", 40, "-q")
        assert result.returncode == 0, result.stderr
    original = (tmp_path / "original" / "trajectory.txt").read_text()
    assert (tmp_path / "renumbered" / "trajectory.txt").read_text() == original
    rows = (tmp_path / "renumbered" / "stats.csv").read_text().split()[1:]
    rejected = [int(row.split(",")[4]) for row in rows]
    assert sum(rejected) > 0  # the gate did drop tracks, by the renumbered ids


def test_compare_numbers_its_runs_in_the_progress_bars(tmp_path):
    result = semvo("compare", SAMPLE, "--out", tmp_path / "cmp", "--ransac-seeds", "0")
    assert result.returncode == 0, result.stderr
    for k, variant in enumerate(("none", "consistency", "policy", "both"), start=1):
        assert f"[{k}/4] campus-dynamic-1 {variant} seed 0" in result.stderr
