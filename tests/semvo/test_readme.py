"""The README's Python example runs as written (on the bundled sample) and does what it says."""

import contextlib
import io
import re
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[2]


def python_blocks(markdown: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", markdown, flags=re.DOTALL)


def test_the_python_api_example_runs_on_the_sample(monkeypatch):
    blocks = python_blocks((REPO_ROOT / "README.md").read_text())
    assert len(blocks) == 1, "the README has one Python example"
    monkeypatch.chdir(REPO_ROOT)  # its paths are relative to the repository, like the Quick start's
    namespace: dict = {}
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        exec(compile(blocks[0], "README.md", "exec"), namespace)
    result, times = namespace["result"], namespace["times"]
    assert f"{len(result.timestamps)} of {len(times)} frames tracked" in printed.getvalue()
    assert len(result.timestamps) >= 0.95 * len(times)
    assert namespace["pose"].shape == (4, 4)  # the last frame was tracked
    labels = namespace["labels"]  # read, so the gate was on (cv2.imread gives None for a wrong path)
    assert labels is not None and labels.dtype == np.uint8 and labels.shape == namespace["image"].shape[:2]
    # "in the frame of the first keyframe"
    assert np.allclose(result.keyframe_poses_T_world_cam[0], np.eye(4), atol=1e-9)
    assert result.frame_indices[0] == 0
