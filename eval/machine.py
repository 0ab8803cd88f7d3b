"""The stamp of a report: when, at which commit and on which machine its figures were made."""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

import numpy as np


def git_commit(repo: Path) -> str:
    """The short hash of `repo`'s HEAD, or "unknown" outside a git checkout (or without git)."""
    try:
        return subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def today() -> str:
    """The time now, e.g. "2026-12-18 18:30 UTC"."""
    return time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())


def machine_description() -> str:
    """The CPU model, core count and the versions of the libraries that set the speed, e.g.
    "AMD EPYC, 2 cores; Python 3.11.7, numpy 2.4.6, OpenCV 5.1.0, gtsam 4.3.0": frames/s
    figures are comparable only between runs on the same description."""
    import importlib.metadata
    import platform

    import cv2

    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            names = [line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name")]
        model = names[0] if names else model
    except OSError:
        pass
    return (f"{model}, {os.cpu_count()} cores; Python {platform.python_version()}, numpy {np.__version__}, "
            f"OpenCV {cv2.__version__}, gtsam {importlib.metadata.version('gtsam')}")
