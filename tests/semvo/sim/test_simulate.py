"""simulate_sequence's worker set-up."""

import os

from semvo.sim.simulate import single_threaded_children


def test_render_workers_start_with_one_blas_thread(monkeypatch):
    """Workers get OPENBLAS_NUM_THREADS=1 (spinning BLAS threads slowed the other workers);
    a value the user set is kept and the parent's environment is restored."""
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    with single_threaded_children():
        assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
        assert os.environ["OMP_NUM_THREADS"] == "3"
    assert "OPENBLAS_NUM_THREADS" not in os.environ and os.environ["OMP_NUM_THREADS"] == "3"
