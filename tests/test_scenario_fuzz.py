"""Property-based test (issue 13): random values for every scenario key give a clear error or a
finite run, never a traceback or a hang.

Every dotted key of the schema (`scenarios.config.DEFAULTS`) gets values of every TOML type:
numbers (huge, tiny, negative, NaN, infinite), integers, booleans, strings, lists, nested lists
and tables. The fast test resolves each override (the checks before anything is built); the
slow test drives `mjdrive run` with it for 0.3 s and requires exit 0 with finite tracking
metrics, or exit 2 with one `mjdrive: error:` line and nothing written.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mjdrive.scenarios.cli import EXIT_BAD_INPUT, main
from mjdrive.scenarios.config import (
    DEFAULTS,
    ScenarioError,
    _all_keys,
    _literal,
    resolve_scenario,
)

KEYS = _all_keys(DEFAULTS)

_numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -1.0, 1e-9, 1e-7, 1e6, 1e300, -1e300, 0.5, 2.0, 250.0]),
    st.integers(min_value=-(2**62), max_value=2**62),
    st.sampled_from([0, -1, 1, 2, 3, 100, 10**9]),
)
_scalars = st.one_of(_numbers, st.booleans(), st.text(max_size=6))
_values = st.one_of(
    _scalars,
    st.lists(_scalars, max_size=3),
    st.lists(st.lists(_scalars, max_size=4), max_size=3),
    st.dictionaries(st.sampled_from(["a", "rate_hz", "chassis", "q", "x"]), _scalars, max_size=2),
)


def _override(key: str, value) -> str:
    return f"{key}={_literal(value)}"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(KEYS), value=_values)
def test_every_key_resolves_or_gives_a_clear_error(key: str, value) -> None:
    try:
        scenario = resolve_scenario("lk-offset", [_override(key, value)])
    except ScenarioError as exc:
        assert str(exc).startswith(("scenario:", "--set")), exc
        return
    assert isinstance(scenario, dict)


def _finite_run_or_clear_error(capsys, folder: Path, override: str) -> None:
    argv = ["run", "lk-offset", "--no-rerun", "--out", str(folder), "--set", override]
    code = main([*argv, "--duration", "0.3"])  # --duration after --set: a short run
    captured = capsys.readouterr()
    if code == EXIT_BAD_INPUT:
        assert captured.err.startswith("mjdrive: error: "), captured.err
        assert captured.err.count("\n") == 1 and not folder.exists(), captured.err
        return
    assert code == 0, captured.err
    metrics = json.loads((folder / "metrics.json").read_text())
    for key in ("offset_max_abs_m", "speed_mean_kph", "steering_wheel_max_deg"):
        assert metrics[key] is not None and math.isfinite(metrics[key]), (override, key)


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(key=st.sampled_from(KEYS), value=_values)
def test_every_key_runs_or_gives_a_clear_error(capsys, tmp_path_factory, key, value) -> None:
    folder = tmp_path_factory.mktemp("fuzz") / "out"
    _finite_run_or_clear_error(capsys, folder, _override(key, value))
