"""The mjdrive pytest plugin (registered through the `pytest11` entry point as `mjdrive`):
run a scenario with your own components inside your test suite, headless, and assert on its
metrics so that a failure shows the scenario, the seed and the metric table.

    from mjdrive.testing import assert_metrics, below, between

    def test_my_keeper_stays_in_lane(mjdrive_run):
        result = mjdrive_run("lk-bank", lateral=PidKeeper, duration_s=30)
        assert_metrics(result, offset_max_abs_m=below(0.5), speed_mean_kph=between(95, 105))

`mjdrive_run(scenario, *, duration_s=None, overrides=None, record=False, **slots)` calls
`mjdrive.run` with the output folder under the test's `tmp_path`. `pytest --mjdrive-duration S`
caps the duration of every such run (a quick pass over a whole suite).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from mjdrive.scenarios.api import Result, Scenario


@dataclass(frozen=True, slots=True)
class Bound:
    """An expected range for one metric; NaN never satisfies a bound."""

    low: float
    high: float
    text: str
    strict: bool = False

    def holds(self, value: float) -> bool:
        if math.isnan(value):
            return False
        if self.strict:
            return self.low < value < self.high
        return self.low <= value <= self.high


def below(limit: float) -> Bound:
    """value < limit."""
    return Bound(-math.inf, limit, f"< {limit:g}", strict=True)


def above(limit: float) -> Bound:
    """value > limit."""
    return Bound(limit, math.inf, f"> {limit:g}", strict=True)


def between(low: float, high: float) -> Bound:
    """low <= value <= high."""
    return Bound(low, high, f"in [{low:g}, {high:g}]")


def near(target: float, tolerance: float) -> Bound:
    """|value - target| <= tolerance."""
    return Bound(target - tolerance, target + tolerance, f"{target:g} +/- {tolerance:g}")


def _describe(result: Result) -> str:
    s = result.scenario
    user = [f"{slot} = {getattr(s.stack, slot)}" for slot in s.get("stack.provenance")]
    stack = ", ".join(user) if user else f"lateral = {s.stack.lateral}"
    simulated = result.metrics.get("simulated_s", math.nan)
    return f"scenario '{s.name}' (seed {s.seed}, {simulated:.1f} s simulated, {stack})"


def assert_metrics(result: Result, **bounds: Bound) -> None:
    """Check every named metric against its bound; on failure the message lists each failed
    metric, the scenario with its seed and components, the whole metric table and the folder."""
    failed = {}
    for name, bound in bounds.items():
        if not isinstance(bound, Bound):
            raise TypeError(f"assert_metrics: {name} needs below(), above(), between() or near()")
        value = result.metrics.get(name)
        if value is None:
            failed[name] = f"no metric '{name}' in this run"
        elif not bound.holds(value):
            failed[name] = f"{name} = {value:.4g}, expected {bound.text}"
    if not result.completed:
        failed["run_completed"] = "the run did not complete"
    if not failed:
        return
    width = max(len(k) for k in result.metrics) if result.metrics else 10
    rows = []
    for key in sorted(result.metrics):
        mark = f"   <-- expected {bounds[key].text}" if key in failed and key in bounds else ""
        value = result.metrics[key]
        shown = value if isinstance(value, str) else f"{value: .4g}"  # end_reason, plant_path
        rows.append(f"  {key:<{width}}  {shown}{mark}")
    lines = [
        f"mjdrive metrics failed for {_describe(result)}:",
        *(f"  {text}" for text in failed.values()),
        "metrics:",
        *rows,
        f"outputs: {result.folder}/",
    ]
    raise AssertionError("\n".join(lines))


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("mjdrive")
    group.addoption(
        "--mjdrive-duration",
        type=float,
        default=None,
        metavar="S",
        help="cap the simulated duration of every mjdrive_run (a quick pass)",
    )


RunFixture = Callable[..., "Result"]


@pytest.fixture
def mjdrive_run(request: pytest.FixtureRequest, tmp_path: Path) -> RunFixture:
    """A function that runs a scenario (name, path or `mjdrive.Scenario`) with the given
    components into this test's tmp_path and returns its `mjdrive.Result`."""
    import mjdrive

    cap = request.config.getoption("--mjdrive-duration")
    count = 0

    def run_one(
        scenario: Scenario | str | Path,
        *,
        duration_s: float | None = None,
        overrides: dict | list | None = None,
        record: bool = False,
        **slots: object,
    ) -> Result:
        nonlocal count
        count += 1
        loaded = scenario if isinstance(scenario, mjdrive.Scenario) else None
        loaded = loaded or mjdrive.load_scenario(scenario, overrides)
        if overrides and isinstance(scenario, mjdrive.Scenario):
            loaded = loaded.with_overrides(overrides)
        duration = duration_s if duration_s is not None else loaded.duration_s
        if cap is not None:
            duration = min(duration, cap)
        return mjdrive.run(
            loaded, out=tmp_path / f"run{count}", duration_s=duration, record=record, **slots
        )

    return run_one
