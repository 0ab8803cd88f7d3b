"""report.md of `semvo compare`: changes against `none`, paired intervals, what chance alone changes."""

import pytest

from eval.compare_report import format_compare_report
from eval.suite import averaged_over_seeds, mean_over_sequences

VARIANTS = ["none", "consistency", "policy", "both"]


def report(results: dict, means: dict) -> str:
    return format_compare_report(results, means, "gt", {}, VARIANTS)


def test_compare_report_over_several_sequences_gives_paired_intervals():
    results = {
        name: {"none": {"ape_trans_rmse_pct": ate, "velocity_err_std": 0.02},
               "both": {"ape_trans_rmse_pct": 0.5 * ate, "velocity_err_std": None}}
        for name, ate in (("a", 0.1), ("b", 0.4))
    }
    text = report(results, mean_over_sequences(results, VARIANTS))
    assert "| both | -50.0% [-50%, -50%] | n/a |" in text  # a missing figure gives no interval
    single = {"a": results["a"]}
    assert "paired bootstrap" not in report(single, mean_over_sequences(single, VARIANTS))


def test_compare_report_shows_what_the_ransac_seed_alone_changes():
    """With two seeds a sequence's table gives each variant's seed mean and a `chance` row
    (none, seed 1 against seed 0); with one seed the report says that a change may be chance."""

    def metrics(ate):
        return {"ape_trans_rmse_pct": ate, "velocity_err_std": 0.02, "run_dir": f"run-{ate}"}

    runs = {"none": averaged_over_seeds({0: metrics(0.2), 1: metrics(0.3)}),
            "both": averaged_over_seeds({0: metrics(0.1), 1: metrics(0.15)})}
    assert runs["none"]["ape_trans_rmse_pct"] == pytest.approx(0.25) and runs["none"]["run_dir"] == "run-0.2"
    text = report({"a": runs}, {})
    rows = {line.split(" | ")[0]: line.split(" | ") for line in text.splitlines() if line.startswith("| ")}
    assert rows["| change both vs none"][1] == "-50.0%"  # 0.125 against 0.25
    assert rows["| chance: none seed 1 vs seed 0"][1] == "+50.0%"
    assert "RANSAC seeds 0, 1" in text and "## Mean over" not in text
    # over two sequences the mean's paired table has the chance row too
    other = {"none": averaged_over_seeds({0: metrics(0.4), 1: metrics(0.6)}),
             "both": averaged_over_seeds({0: metrics(0.2), 1: metrics(0.3)})}
    both = {"a": runs, "b": other}
    text = report(both, mean_over_sequences(both, VARIANTS))
    paired = text[text.index("paired bootstrap interval over the sequences"):]
    assert "| both | -50.0% [-50%, -50%] |" in paired
    assert "| chance: none seed 1 vs seed 0 | +50.0% [+50%, +50%] |" in paired
    single = {"a": {name: averaged_over_seeds({0: run["runs"]["0"]}) for name, run in runs.items()}}
    text = report(single, {})
    assert "chance:" not in text and "may be chance" in text
