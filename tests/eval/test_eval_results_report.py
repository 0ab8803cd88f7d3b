"""eval/RESULTS.md of `semvo bench`: means over the sequences with moving agents, paired
intervals, RANSAC seeds averaged, the chance control, and the machine the figures came from."""

import os

from eval.machine import machine_description
from eval.results_report import format_results

VARIANTS = ["none", "consistency", "policy", "both"]


def test_results_mean_over_dynamic_sequences_with_paired_intervals():
    """Means over the sequences with moving agents that every variant tracked, and each change
    against none with its paired interval."""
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
    report = format_results(rows, VARIANTS)
    assert "left out of the mean below" in report and "lost" in report
    lines = {line.split(" | ")[0]: line for line in report.splitlines() if line.startswith("| none |")
             or line.startswith("| both |")}
    assert lines["| none"] == "| none | 0.200 | 0.0200 | +0.0% [+0%, +0%] | +0.0% [+0%, +0%] |"
    # Halved on every sequence: -50%, and the interval has no width (the factor never varies).
    assert lines["| both"] == "| both | 0.100 | 0.0200 | -50.0% [-50%, -50%] | +0.0% [+0%, +0%] |"
    assert "90% paired bootstrap interval" in report and "3 sequences" in report


def test_results_average_the_ransac_seeds_and_show_the_chance_control():
    """Two RANSAC seeds per run: the means average them per sequence first, and `none` with seed
    1 against seed 0 is reported as the change chance alone makes."""
    rows = []
    for sequence, none_ate in (("dyn-a", 0.1), ("dyn-b", 0.3)):
        for ransac_seed, chance in ((0, 1.0), (1, 1.5)):
            for variant, factor in (("none", 1.0), ("both", 0.8)):
                rows.append({"sequence": sequence, "variant": variant, "dynamic": True,
                             "ransac_seed": ransac_seed, "tracked_fraction": 1.0,
                             "ape_trans_rmse_pct": none_ate * chance * factor, "velocity_err_std": 0.02})
    report = format_results(rows, VARIANTS)
    assert "RANSAC seeds 0, 1" in report and "| dyn-a | none | 1 |" in report
    lines = {line.split(" | ")[0]: line for line in report.splitlines()
             if line.startswith(("| none |", "| both |"))}
    # none: (0.1 + 0.15) / 2 and (0.3 + 0.45) / 2, mean 0.25; both 0.8 of that on every sequence
    assert lines["| none"].startswith("| none | 0.250 | 0.0200 |")
    assert lines["| both"] == "| both | 0.200 | 0.0200 | -20.0% [-20%, -20%] | +0.0% [+0%, +0%] |"
    assert ("`none` with RANSAC seed 1 against seed 0 changes the mean ATE by +50.0% [+50%, +50%]"
            in report)
    assert "Chance alone" not in format_results([row for row in rows if row["ransac_seed"] == 0], VARIANTS)


def test_results_name_the_machine_and_libraries():
    """Frames/s figures compare only on the same CPU and library versions: RESULTS.md says which."""
    import numpy

    description = machine_description()
    assert f"{os.cpu_count()} cores" in description and f"numpy {numpy.__version__}" in description
    assert "gtsam" in description and "OpenCV" in description
