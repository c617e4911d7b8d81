"""generator.pipeline.executors: a worker process runs this checkout's generator, from the checkout's root."""

import sys
from pathlib import Path

from generator.pipeline import executors

REPO = Path(__file__).resolve().parents[3]


def test_workers_start_in_the_checkout_root():
    assert executors._REPO == REPO
    assert executors._worker_env()["PYTHONPATH"].split(":")[0] == str(REPO)


def test_the_worker_module_starts_where_the_executor_starts_it():
    """``python -m generator.pipeline.worker --help`` through run_worker: the module path and the cwd fit."""
    lines: list[str] = []
    code, err = executors.run_worker([sys.executable, "-m", executors.WORKER_MODULE, "--help"], lines.append)
    assert code == 0, err
    assert any("usage: python -m generator.pipeline.worker" in line for line in lines)
