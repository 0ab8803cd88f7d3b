"""Show a metrics dict (from ``eval.metrics.evaluate``) as a plain-text table, and save it as JSON;
the cells of the markdown reports (eval.compare_report, eval.results_report)."""

import json
from pathlib import Path

from eval.errors import EvalError
from eval.files import write_text_atomically

SETTING_KEYS = ("est_path", "gt_path", "align", "rpe_delta", "rpe_pairs", "time_unit")
"""Keys describing how the metrics were computed; shown above the table."""

UNITS = {
    "align_scale": "",
    "path_length_m": "m",
    "ape_trans_rmse": "m",
    "ape_trans_rmse_pct": "% of path",
    "rpe_trans_rmse": "m",
    "rpe_rot_rmse_deg": "deg",
    "drift_trans_pct": "%",
    "drift_rot_deg_per_100m": "deg/100m",
    "drift_segment_lengths_m": "m",
    "velocity_std_xyz": "m/{t}",
    "mean_speed": "m/{t}",
    "speed_std": "m/{t}",
    "velocity_err_std": "m/{t}",
    "acc_rms": "m/{t}^2",
    "jerk_rms": "m/{t}^3",
    "angular_velocity_jitter_deg_s": "deg/{t}",
    "tracked_fraction": "",
    "semantic_rejection_rate": "",
}
"""Unit of each numeric key; ``{t}`` stands for the metrics' ``time_unit`` (s or frame)."""


def format_value(value: object) -> str:
    """Text of one value: floats to 6 significant digits, lists in brackets, ``None`` as n/a."""
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return "[" + ", ".join(format_value(item) for item in value) + "]"
    return str(value)


def format_cell(value: object, fmt: str) -> str:
    """A markdown table cell: `value` in format `fmt` (e.g. "{:.3f}"), n/a for None."""
    return "n/a" if value is None else fmt.format(value)


def format_table(metrics: dict) -> str:
    """Settings as ``key: value`` lines, then an aligned table (metric, value, unit) of the rest."""
    time_unit = metrics.get("time_unit") or "s"
    settings = [f"{key}: {format_value(metrics[key])}" for key in SETTING_KEYS if key in metrics]
    rows = [("metric", "value", "unit")] + [
        (key, format_value(value), UNITS.get(key, "").format(t=time_unit))
        for key, value in metrics.items()
        if key not in SETTING_KEYS
    ]
    key_width = max(len(row[0]) for row in rows)
    value_width = max(len(row[1]) for row in rows)
    table = [f"{key:<{key_width}}  {value:>{value_width}}  {unit}".rstrip() for key, value, unit in rows]
    table.insert(1, "-" * max(len(line) for line in table))
    return "\n".join([*settings, "", *table] if settings else table)


def write_metrics_json(metrics: dict, path: str | Path) -> None:
    """Write ``metrics`` to ``path`` as indented JSON (``None`` -> null; NaN is refused)."""
    path = Path(path)
    try:
        write_text_atomically(path, json.dumps(metrics, indent=2, allow_nan=False) + "\n")
    except OSError as error:
        raise EvalError(f"{path}: cannot write the metrics: {error.strerror}") from error
