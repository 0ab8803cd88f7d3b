"""The dose-response report on synthetic figures: rows in order of moving share, paired
intervals over a level's sequences, the chance row, the gated variant as a parameter, the plot."""

import pytest

from eval.compare_report import format_compare_report
from eval.dose_response import (
    DoseSequence,
    dose_response_rows,
    format_dose_response_results,
    format_dose_response_section,
    format_dose_response_table,
)
from eval.plots import plot_dose_response


def figures(ate: float, vel_err: float = 0.02, tracked: float = 1.0, axis_std: float = 0.1) -> dict:
    return {"ape_trans_rmse_pct": ate, "velocity_err_std": vel_err, "velocity_std_x": axis_std,
            "velocity_std_y": 2 * axis_std, "velocity_std_z": 3 * axis_std, "tracked_fraction": tracked,
            "fps": 30.0}


def sequence(level: str, name: str, share: float | None, none_ate: float, gated_factor: float,
             gated: str = "both", chance_factor: float = 1.0, tracked: float = 1.0) -> DoseSequence:
    """A sequence run with none and `gated`, each with RANSAC seeds 0 and 1; `none` with seed 1 has
    `chance_factor` times seed 0's ATE; the gated runs `gated_factor` times none's (both seeds)."""
    none = {0: figures(none_ate), 1: figures(none_ate * chance_factor)}
    gated_runs = {seed: figures(none[seed]["ape_trans_rmse_pct"] * gated_factor, 0.02 * gated_factor,
                                tracked - 0.01 * seed, 0.05) for seed in (0, 1)}
    return DoseSequence(level, name, share, {"none": none, gated: gated_runs}, share)


def by_label(rows):
    return {row.label: row for row in rows}


def test_rows_follow_the_moving_share_and_a_level_pools_its_sequences():
    """Levels given out of order come sorted by their mean moving share (one without a share
    last); each level's change is that of the mean over its sequences, with a paired interval.
    The gain is not monotone in the share here, and the report does not need it to be."""
    sequences = [
        sequence("crowd", "crowd-1", 0.14, 1.0, 0.5), sequence("crowd", "crowd-2", 0.12, 3.0, 0.5),
        sequence("static", "static-1", 0.0, 1.0, 1.1), sequence("static", "static-2", 0.0, 2.0, 1.1),
        sequence("x2", "x2-1", 0.06, 1.0, 0.9), sequence("x2", "x2-2", 0.08, 1.0, 1.3),
        sequence("unmasked", "other", None, 1.0, 0.8),
    ]
    rows = dose_response_rows(sequences, "both")
    assert [row.label for row in rows] == ["static", "x2", "crowd", "unmasked",
                                           "chance: none seed 1 vs seed 0"]
    crowd = by_label(rows)["crowd"]
    assert crowd.sequences == 2 and crowd.moving_share == pytest.approx(0.13)
    assert crowd.reference["ape_trans_rmse_pct"] == pytest.approx(2.0)
    assert crowd.gated["ape_trans_rmse_pct"] == pytest.approx(1.0)
    # Halved on both sequences: the interval has no width.
    change = crowd.changes["ape_trans_rmse_pct"]
    assert (change.change, change.low, change.high) == pytest.approx((-0.5, -0.5, -0.5))
    assert change.format() == "-50.0% [-50%, -50%]"
    x2 = by_label(rows)["x2"].changes["ape_trans_rmse_pct"]
    assert x2.change == pytest.approx(0.1) and x2.low < x2.change < x2.high  # +10%, the pairs disagree
    assert by_label(rows)["static"].changes["velocity_err_std"].change == pytest.approx(0.1)
    # One sequence: the change without an interval.
    assert by_label(rows)["unmasked"].changes["ape_trans_rmse_pct"].format() == "-20.0%"
    assert by_label(rows)["unmasked"].moving_share is None


def test_the_chance_row_sets_the_reference_against_itself_with_another_seed():
    sequences = [sequence("a", "a-1", 0.0, 1.0, 0.7, chance_factor=1.5),
                 sequence("b", "b-1", 0.1, 3.0, 0.7, chance_factor=1.5)]
    rows = dose_response_rows(sequences, "both")
    chance = rows[-1]
    assert chance.is_chance and chance.label == "chance: none seed 1 vs seed 0"
    assert chance.sequences == 2 and chance.moving_share == pytest.approx(0.05)
    assert chance.reference["ape_trans_rmse_pct"] == pytest.approx(2.0)  # seed 0: (1 + 3) / 2
    assert chance.gated["ape_trans_rmse_pct"] == pytest.approx(3.0)  # seed 1
    assert chance.changes["ape_trans_rmse_pct"].format() == "+50.0% [+50%, +50%]"
    assert chance.changes["velocity_err_std"].change == pytest.approx(0.0)
    # Each level's figures are first averaged over the seeds: (1 + 1.5) / 2 for none on a-1.
    assert by_label(rows)["a"].reference["ape_trans_rmse_pct"] == pytest.approx(1.25)
    one_seed = [DoseSequence(s.level, s.name, s.moving_share,
                             {variant: {0: runs[0]} for variant, runs in s.runs.items()}) for s in sequences]
    assert not any(row.is_chance for row in dose_response_rows(one_seed, "both"))


def test_the_table_shows_each_figure_and_names_the_gated_variant_it_is_given():
    """The gated variant is a parameter: a gate of another name gets its own columns, and a
    sequence without it is left out of its rows."""
    sequences = [sequence("x1", "x1-1", 0.02, 1.0, 0.8, gated="moving", tracked=0.97),
                 sequence("x1", "x1-2", 0.04, 1.0, 0.8, gated="moving", tracked=0.99),
                 sequence("x4", "x4-1", 0.1, 1.0, 0.5)]
    rows = dose_response_rows(sequences, "moving")
    assert [row.label for row in rows] == ["x1", "chance: none seed 1 vs seed 0"]
    table = format_dose_response_table(rows, "moving")
    assert table[0].startswith("| level | sequences | moving share | ATE % none | ATE % moving | "
                               "change of ATE |")
    assert "vel std x none / moving" in table[0] and "tracked moving: mean (min)" in table[0]
    # tracked: 0.97 and 0.96 on x1-1, 0.99 and 0.98 on x1-2
    assert table[2] == ("| x1 | 2 | 3.0% | 1.000 | 0.800 | -20.0% [-20%, -20%] | 0.0200 | 0.0160 | "
                        "-20.0% [-20%, -20%] | 0.1000 / 0.0500 | 0.2000 / 0.1000 | 0.3000 / 0.1500 | "
                        "0.975 (0.960) |")
    assert table[3].startswith("| chance: none seed 1 vs seed 0 | 3 | 5.3% | 1.000 | 1.000 | +0.0%")


def test_missing_figures_read_n_a_and_are_left_out_of_the_pairs():
    broken = sequence("x1", "x1-2", 0.04, 1.0, 0.5)
    broken.runs["both"][1]["ape_trans_rmse_pct"] = None  # e.g. a run eval could not evaluate
    lost = DoseSequence("lost", "lost-1", 0.2, {"none": {0: {}}, "both": {0: {"tracked_fraction": 0.1}}})
    sequences = [sequence("x1", "x1-1", 0.02, 2.0, 0.5), broken, lost]
    rows = by_label(dose_response_rows(sequences, "both"))
    assert rows["x1"].reference["ape_trans_rmse_pct"] == pytest.approx(2.0)  # x1-1 alone
    assert rows["x1"].changes["ape_trans_rmse_pct"].format() == "-50.0%"
    line = format_dose_response_table([rows["lost"]], "both")[2]
    assert line == ("| lost | 1 | 20.0% | n/a | n/a | n/a | n/a | n/a | n/a | n/a / n/a | n/a / n/a | "
                    "n/a / n/a | 0.100 (0.100) |")


def test_the_section_has_a_table_per_gated_variant_that_ran_and_links_the_plot():
    sequences = [sequence("x0", "x0-1", 0.0, 1.0, 1.0), sequence("x4", "x4-1", 0.1, 1.0, 0.6)]
    text = "\n".join(format_dose_response_section(sequences, ["both", "moving"], plot="plots/dose.png"))
    assert "`both` against `none`:" in text and "`moving`" not in text
    assert "![dose-response" in text and "(plots/dose.png)" in text
    assert text.index("| x0 |") < text.index("| x4 |") < text.index("| chance: none seed 1 vs seed 0 |")


def test_the_results_file_stamps_the_run_and_lists_every_run():
    sequences = [sequence("x0", "x0-901", 0.0, 1.0, 1.0), sequence("crowd", "crowd-901", 0.12, 1.0, 0.6)]
    text = format_dose_response_results(sequences, ["both"], plot="R_dose_response.png", suite="Two levels.")
    assert text.startswith("# semvo dose-response results\n") and "Two levels." in text
    assert "at commit `" in text and "RANSAC seeds 0, 1" in text
    assert "| crowd-901 | crowd | 12.0% / 12.0% | both | 1 | 0.990 | 0.600 | 0.0120 | 30.0 |" in text
    assert "(R_dose_response.png)" in text


def test_the_plot_draws_the_changes_against_the_moving_share(tmp_path):
    sequences = [sequence("x0", "x0-1", 0.0, 1.0, 1.1), sequence("x0", "x0-2", 0.0, 2.0, 0.9),
                 sequence("crowd", "crowd-1", 0.12, 1.0, 0.5, chance_factor=1.2)]
    rows = {"both": dose_response_rows(sequences, "both")}
    written = plot_dose_response(rows, tmp_path / "plots" / "dose.png")
    assert written == tmp_path / "plots" / "dose.png" and written.stat().st_size > 5000
    unmasked = [DoseSequence("x", "x-1", None, s.runs) for s in sequences]
    assert plot_dose_response({"both": dose_response_rows(unmasked, "both")}, tmp_path / "none.png") is None
    assert not (tmp_path / "none.png").exists()


def test_compare_report_adds_the_dose_response_of_its_sequences_by_moving_share():
    """`semvo compare` over sequences with motion masks: each sequence is a row, in order of its
    moving share, with compare's chance row."""
    sequences = [sequence("busy", "busy", 0.15, 1.0, 0.5), sequence("quiet", "quiet", 0.01, 1.0, 1.0)]
    results = {s.name: {variant: {**runs[0], "runs": {str(seed): f for seed, f in runs.items()}}
                        for variant, runs in s.runs.items()} for s in sequences}
    as_compare = [DoseSequence(s.name, s.name, s.moving_share,
                               {variant: figures["runs"] for variant, figures in results[s.name].items()})
                  for s in sequences]
    report = format_compare_report(results, {}, "gt", {}, ["none", "both"], as_compare, ["both"], None)
    section = report[report.index("Dose-response"):]
    assert section.index("| quiet | 1 | 1.0% |") < section.index("| busy | 1 | 15.0% |")
    assert "| chance: none seed 1 vs seed 0 | 2 |" in section
    assert "Dose-response" not in format_compare_report(results, {}, "gt", {}, ["none", "both"])
