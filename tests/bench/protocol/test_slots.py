"""bench.protocol.slots: measurements at once, rows back in the jobs' order."""

from __future__ import annotations

import threading

import pytest

from bench.protocol import slots as S


def test_rows_come_back_in_the_jobs_order_and_run_at_once():
    # two jobs that each wait for the other at a barrier finish only if they run at the same time
    barrier = threading.Barrier(2, timeout=30)

    def measure(job):
        if job < 2:
            barrier.wait()
        return job * 10

    assert list(S.measure_all(range(5), measure, slots=2)) == [(j, 10 * j) for j in range(5)]


def test_one_slot_runs_one_after_another():
    running, seen = [], []

    def measure(job):
        running.append(job)
        seen.append(len(running))
        running.remove(job)
        return job

    assert [r for _, r in S.measure_all(range(4), measure, slots=1)] == [0, 1, 2, 3] and max(seen) == 1


def test_a_jobs_error_is_raised_in_its_turn():
    def measure(job):
        if job == 1:
            raise RuntimeError("job 1 failed")
        return job

    rows = S.measure_all(range(3), measure, slots=2)
    assert next(rows) == (0, 0)
    with pytest.raises(RuntimeError, match="job 1 failed"):
        next(rows)


def test_bench_slots_from_the_environment(monkeypatch):
    monkeypatch.setenv("BENCH_SLOTS", "1")
    assert S._slots() == 1
    monkeypatch.delenv("BENCH_SLOTS")
    assert 1 <= S._slots() <= S.MAX_SLOTS
    monkeypatch.setenv("BENCH_SLOTS", "two")
    with pytest.raises(ValueError, match="BENCH_SLOTS: expected a positive integer, got 'two'"):
        S._slots()
