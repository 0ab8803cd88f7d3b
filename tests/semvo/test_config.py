"""Configuration values out of range are one clear error naming the key, before any frame is read."""

import dataclasses
import typing
from pathlib import Path

import pytest

from semvo.config import PRESETS, OdometryConfig, make_config
from semvo.config_io import ConfigError
from semvo.io import Sequence
from semvo.odometry import Odometry

SAMPLE = Path(__file__).resolve().parents[2] / "sequences" / "sample"
NEGATIVE_ALLOWED = {"tracker.min_ncc"}  # an NCC threshold: -1 is the bottom of its range (no check)


def numeric_fields(cls=OdometryConfig, prefix=()):
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):
        kind = hints[field.name]
        if dataclasses.is_dataclass(kind):
            yield from numeric_fields(kind, (*prefix, field.name))
        elif kind in (int, float):
            yield (*prefix, field.name)


def nested(path: tuple[str, ...], value) -> dict:
    for key in reversed(path):
        value = {key: value}
    return value


def test_every_preset_is_valid():
    for name in PRESETS:
        make_config(name)


@pytest.mark.parametrize("path", [p for p in numeric_fields() if ".".join(p) not in NEGATIVE_ALLOWED],
                         ids=".".join)
def test_a_negative_count_size_or_threshold_is_refused_naming_the_key(path):
    with pytest.raises(ConfigError, match=f"{path[-1]}"):
        make_config("default", nested(path, -1), "run.yaml")


def test_range_errors_say_where_and_why():
    with pytest.raises(ConfigError, match=r"run.yaml.init: min_inliers must be >= 5 \(the essential"):
        make_config("default", {"init": {"min_inliers": 4}}, "run.yaml")
    with pytest.raises(ConfigError, match="run.yaml.keyframes: window_size must be >= 2, got 1"):
        make_config("default", {"keyframes": {"window_size": 1}}, "run.yaml")


def test_a_ransac_threshold_beyond_90_deg_on_the_camera_is_a_config_error():
    config = make_config("default", {"tracking": {"ransac_threshold_px": 1000.0}})
    with pytest.raises(ConfigError, match="ransac_threshold_px: 1000.0 px is .* deg on this camera"):
        Odometry(config, Sequence(SAMPLE).camera)
