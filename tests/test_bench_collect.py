"""`mjdrive bench`'s collection: every run carries the machine reference around its benchmarks,
and an unknown benchmark is refused by name (no timing is asserted here)."""

from __future__ import annotations

import math

import pytest

from mjdrive.benchmarks import collect
from mjdrive.scenarios.config import ScenarioError

CALLS: list[str] = []


def fake_bench() -> dict[str, float]:
    CALLS.append("fake")
    return {"fake_key_ms": 1.5}


def test_results_are_bracketed_by_the_machine_reference(monkeypatch):
    monkeypatch.setattr(collect, "BENCHMARKS", {"fake": f"{__name__}:fake_bench"})
    results = collect.run_benchmarks(["fake"])
    assert CALLS == ["fake"] and results["fake_key_ms"] == 1.5
    assert list(results)[0] == "machine_ref_ms_start" and list(results)[-1] == "machine_ref_ms_end"
    for key in ("machine_ref_ms_start", "machine_ref_ms_end", "bench_fake_wall_s"):
        assert math.isfinite(results[key]) and results[key] > 0.0


def test_unknown_benchmark_is_named():
    with pytest.raises(ScenarioError, match="unknown benchmark\\(s\\) nope; known: road"):
        collect.run_benchmarks(["nope"])
