"""`semvo compare` (semvo.suites) and the sample / KITTI runs end to end."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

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
    runs = metrics["sequences"]["campus-crowd-1"]
    assert set(runs) == {"none", "consistency", "policy", "both"}
    assert runs["none"]["semantic_rejection_rate"] == 0 and runs["both"]["semantic_rejection_rate"] > 0
    # two RANSAC seeds by default: the figures are their mean, and the seed's own effect is shown
    assert runs["both"]["ransac_seeds"] == [0, 1]
    seed_ates = [runs["both"]["runs"][seed]["ape_trans_rmse"] for seed in ("0", "1")]
    assert runs["both"]["ape_trans_rmse"] == pytest.approx(sum(seed_ates) / 2)
    assert (tmp_path / "cmp" / "runs" / "campus-crowd-1-none-ransac1" / "summary.json").is_file()
    report = (tmp_path / "cmp" / "report.md").read_text()
    assert "change both vs none" in report and "| chance: none seed 1 vs seed 0 |" in report
    assert "## Mean over" not in report  # one sequence: its table is the mean
    for kind in ("topview", "velocity", "error"):
        assert (tmp_path / "cmp" / "plots" / f"campus-crowd-1_{kind}.png").stat().st_size > 1000
    again = semvo("compare", *(tmp_path / "cmp" / "runs").iterdir(), "--out", tmp_path / "collected", "-q")
    assert again.returncode == 0, again.stderr
    collected = json.loads((tmp_path / "collected" / "metrics.json").read_text())["sequences"]
    assert collected["campus-crowd-1"]["both"]["ape_trans_rmse"] == runs["both"]["ape_trans_rmse"]
    assert collected["campus-crowd-1"]["both"]["ransac_seeds"] == [0, 1]


@pytest.mark.shared_data
@pytest.mark.slow
def test_kitti_excerpt_accuracy(shared_data_dir, tmp_path):
    assert semvo("from-kitti", shared_data_dir / "kitti_excerpt" / "seq1", tmp_path / "seq").returncode == 0
    result = semvo("run", tmp_path / "seq", "--out", tmp_path / "run", "-q")
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["tracked_fraction"] >= 0.95
    assert summary["ape_trans_rmse_pct"] <= 0.5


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
    runs = json.loads((tmp_path / "cmp" / "metrics.json").read_text())["sequences"]["campus-crowd-1"]
    assert set(runs) == {"none", "consistency", "policy", "both"}
    for metrics in runs.values():
        assert metrics["ape_trans_rmse_pct"] is None and 0 < metrics["relative_speed_std"] < 1
    assert runs["both"]["semantic_rejection_rate"] > 0 == runs["none"]["semantic_rejection_rate"]
    assert (tmp_path / "cmp" / "plots" / "campus-crowd-1_speed.png").stat().st_size > 1000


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
        out = tmp_path / f"{name}-run"  # beside the sequence: a run folder may not lie inside it
        result = semvo("run", folder, "--semantics", "gt", "--out", out, "--max-frames", 40, "-q")
        assert result.returncode == 0, result.stderr
    original = (tmp_path / "original-run" / "trajectory.txt").read_text()
    assert (tmp_path / "renumbered-run" / "trajectory.txt").read_text() == original
    rows = (tmp_path / "renumbered-run" / "stats.csv").read_text().split()[1:]
    rejected = [int(row.split(",")[4]) for row in rows]
    assert sum(rejected) > 0  # the gate did drop tracks, by the renumbered ids


def test_compare_numbers_its_runs_in_the_progress_bars(tmp_path):
    result = semvo("compare", SAMPLE, "--out", tmp_path / "cmp", "--ransac-seeds", "0")
    assert result.returncode == 0, result.stderr
    for k, variant in enumerate(("none", "consistency", "policy", "both"), start=1):
        assert f"[{k}/4] campus-crowd-1 {variant} seed 0" in result.stderr


def test_compare_on_a_sequence_too_short_to_track_reports_why_not_a_traceback(tmp_path):
    """5 frames of the sample are too few for the odometry to start: every run is kept, and
    the report gives n/a and the reason for each run instead of a traceback."""
    short = _first_frames_of_the_sample(tmp_path / "short", 5)
    result = semvo("compare", short, "--out", tmp_path / "cmp", "--ransac-seeds", "0", "-q")
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    report = (tmp_path / "cmp" / "report.md").read_text()
    assert "| none | n/a |" in report
    assert "Not evaluated: `none` seed 0:" in report and "no poses" in report
    runs = json.loads((tmp_path / "cmp" / "metrics.json").read_text())["sequences"]["campus-crowd-1"]
    assert "no poses" in runs["both"]["runs"]["0"]["evaluation_error"]
    assert (tmp_path / "cmp" / "runs" / "campus-crowd-1-both" / "summary.json").is_file()


def _first_frames_of_the_sample(folder: Path, frames: int) -> Path:
    """A copy of the sample's first `frames` frames (images, labels, times, ground truth)."""
    (folder / "images").mkdir(parents=True)
    (folder / "semantics").mkdir()
    for name in ("calib.yaml", "meta.yaml"):
        shutil.copy(SAMPLE / name, folder)
    for name in ("times.txt", "groundtruth.txt"):
        (folder / name).write_text("".join((SAMPLE / name).read_text().splitlines(keepends=True)[:frames]))
    for index in range(frames):
        shutil.copy(SAMPLE / "images" / f"{index:06d}.jpg", folder / "images")
        shutil.copy(SAMPLE / "semantics" / f"{index:06d}.png", folder / "semantics")
    return folder


def test_compare_runs_again_into_its_own_folder(tmp_path):
    """compare owns DIR/runs/: running it again replaces the runs it left there, nothing else."""
    short = _first_frames_of_the_sample(tmp_path / "short", 5)
    for _ in range(2):
        result = semvo("compare", short, "--out", tmp_path / "cmp", "--ransac-seeds", "0", "-q")
        assert result.returncode == 0, result.stderr
    runs = sorted(folder.name for folder in (tmp_path / "cmp" / "runs").iterdir())
    assert runs == [f"campus-crowd-1-{variant}" for variant in ("both", "consistency", "none", "policy")]


def test_compare_keeps_two_sequences_of_one_name_apart(tmp_path):
    """day1/rec and day2/rec have the same folder name and the same meta.yaml name: each gets
    its own run folders and its own section, named by the end of its path that tells them apart."""
    inputs = [_first_frames_of_the_sample(tmp_path / day / "rec", 15) for day in ("day1", "day2")]
    result = semvo("compare", *inputs, "--out", tmp_path / "cmp", "--ransac-seeds", "0", "-q")
    assert result.returncode == 0, result.stderr
    report = (tmp_path / "cmp" / "report.md").read_text()
    assert "## day1/rec" in report and "## day2/rec" in report
    metrics = json.loads((tmp_path / "cmp" / "metrics.json").read_text())
    assert set(metrics["sequences"]) == {"day1/rec", "day2/rec"}
    for day, sequence in zip(("day1", "day2"), inputs, strict=True):
        for variant in ("none", "consistency", "policy", "both"):
            run = tmp_path / "cmp" / "runs" / f"{day}-rec-{variant}"
            summary = json.loads((run / "summary.json").read_text())
            assert summary["sequence"] == str(sequence.resolve())


def test_compare_refuses_a_sequence_given_twice(tmp_path):
    result = semvo("compare", SAMPLE, SAMPLE, "--out", tmp_path / "cmp", "-q")
    assert result.returncode == 1 and "given twice" in result.stderr and not (tmp_path / "cmp").exists()


def test_distinguishing_names_end_each_path_where_it_differs():
    from semvo.suites import distinguishing_names

    paths = [Path(p) for p in ("/data/day1/rec", "/data/day2/rec", "/data/other", "/x/a/b/c", "/y/a/b/c")]
    names = ["rec", "rec", "campus", "c", "c"]
    assert distinguishing_names(paths, names) == ["day1/rec", "day2/rec", "campus", "x/a/b/c", "y/a/b/c"]


@pytest.mark.slow
def test_bench_dynamic_suite_writes_the_dose_response_table_and_plot(tmp_path):
    """`semvo bench --suite dynamic` on a tiny render (one world seed, one RANSAC seed): every
    level rendered with motion masks, run without semantics and with the whole gate, one row per
    level in order of moving share, the plot next to the results; `semvo compare` of its run
    folders gives the same dose-response table, one row per sequence."""
    results = tmp_path / "out" / "DOSE.md"
    args = ["--suite", "dynamic", "--frames", 12, "--resolution", "320x240", "--seeds", 950,
            "--ransac-seeds", 0, "--cache", tmp_path / "cache", "--results", results, "-q"]
    result = semvo("bench", *args)
    assert result.returncode == 0, result.stderr
    text = results.read_text()
    assert "`both` against `none`:" in text and "chance:" not in text  # one RANSAC seed: no chance row
    rows = [line for line in text.splitlines() if line.startswith("| campus-") and " | 1 | " in line[:40]]
    levels = [row.split(" | ")[0][2:] for row in rows]
    assert sorted(levels) == sorted(["campus-dynamic x0", "campus-dynamic x1", "campus-dynamic x2",
                                     "campus-dynamic x4", "campus-crowd"])
    shares = [float(row.split(" | ")[2].rstrip("%")) for row in rows]
    assert shares == sorted(shares) and shares[0] == 0.0 and levels[0] == "campus-dynamic x0"
    assert (tmp_path / "out" / "DOSE_dose_response.png").stat().st_size > 5000
    assert "(DOSE_dose_response.png)" in text
    runs = tmp_path / "cache" / "runs"
    for variant in ("none", "both"):
        assert (runs / f"campus-crowd-950-12-320x240-{variant}" / "summary.json").is_file()
    assert not (runs / "campus-crowd-950-12-320x240-policy").exists()
    compared = semvo("compare", *sorted(runs.iterdir()), "--out", tmp_path / "cmp", "-q")
    assert compared.returncode == 0, compared.stderr
    report = (tmp_path / "cmp" / "report.md").read_text()
    section = report[report.index("## Dose-response"):]
    # named as compare names sequences: meta.yaml's name, or the folder's where names collide
    x0, crowd = "| campus-dynamic-x0-950-12-320x240 | 1 | 0.0% |", "| campus-crowd-950 |"
    assert section.index(x0) < section.index(crowd)
    metrics = json.loads((tmp_path / "cmp" / "metrics.json").read_text())
    assert metrics["moving_share"]["campus-crowd-950"]["mean"] > 0.02


@pytest.mark.slow
def test_suite_renders_are_reused_when_complete_and_redone_when_interrupted(tmp_path):
    from semvo.sim.scenarios import get_scenario
    from semvo.suites import _rendered

    scenario = get_scenario("campus-crowd")
    folder = _rendered(scenario, tmp_path / "crowd", 3, 950, (160, 120), True, "crowd", with_motion=True)
    first = (folder / "images" / "000000.jpg").stat().st_mtime_ns
    assert _rendered(scenario, folder, 3, 950, (160, 120), True, "crowd", with_motion=True) == folder
    assert (folder / "images" / "000000.jpg").stat().st_mtime_ns == first
    for image in (folder / "images").iterdir():  # interrupted before its first frame was written
        image.unlink()
    _rendered(scenario, folder, 3, 950, (160, 120), True, "crowd", with_motion=True)
    assert len(list((folder / "images").iterdir())) == 3 and len(list((folder / "motion").iterdir())) == 3
