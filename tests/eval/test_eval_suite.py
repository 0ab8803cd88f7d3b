"""A suite's figures: derived per run, averaged over RANSAC seeds, meaned over sequences."""

import pytest

from eval.suite import averaged_over_seeds, mean_over_sequences, run_figures


def test_run_figures_split_the_velocity_std_and_divide_by_the_mean_speed():
    figures = run_figures({"velocity_std_xyz": [0.2, 0.4, 0.6], "mean_speed": 2.0, "speed_std": 0.1,
                           "jerk_rms": None}, fps=30.0, run_dir="runs/a")
    assert [figures[f"velocity_std_{axis}"] for axis in "xyz"] == [0.2, 0.4, 0.6]
    assert figures["relative_speed_std"] == pytest.approx(0.05)
    assert figures["relative_velocity_std_y"] == pytest.approx(0.2) and figures["relative_jerk_rms"] is None
    assert figures["fps"] == 30.0 and figures["run_dir"] == "runs/a"
    assert run_figures({"speed_std": 0.1}, None, "b")["relative_speed_std"] is None  # no speed, no ratio


def test_seeds_average_to_none_where_one_lacks_a_figure_and_means_skip_missing_figures():
    averaged = averaged_over_seeds({1: {"ape_trans_rmse_pct": 0.3, "fps": 10.0},
                                    0: {"ape_trans_rmse_pct": 0.1, "fps": None, "run_dir": "seed0"}})
    assert averaged["ape_trans_rmse_pct"] == pytest.approx(0.2) and averaged["fps"] is None
    assert averaged["run_dir"] == "seed0" and averaged["ransac_seeds"] == [0, 1]
    assert set(averaged["runs"]) == {"0", "1"}
    results = {"a": {"both": {"fps": 10.0}, "none": {"fps": None}}, "b": {"none": {"fps": 20.0}}}
    means = mean_over_sequences(results, ["none", "both"])
    assert list(means) == ["none", "both"]  # in the order asked for
    assert means["none"]["fps"] == 20.0 and means["both"]["fps"] == 10.0 and means["both"]["jerk_rms"] is None
