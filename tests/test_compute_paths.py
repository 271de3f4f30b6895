"""A run's metrics.json says which code ran for every compiled part: 1.0 the compiled kernels,
0.0 the announced fallback (`MJDRIVE_NO_NATIVE=1` here), absent where the part does not apply."""

from __future__ import annotations

import json

import pytest
from native_support import require_compiled

from mjdrive.estimation import lead_native
from mjdrive.scenarios.cli import main
from mjdrive.vehicle import camera_native, native_build, sensor_native

KEYS = ("sensor_bus_compiled", "camera_preview_compiled", "lead_kernels_compiled",
        "acc_fuel_model_compiled")  # fmt: skip
ECONOMIC = ["--set", 'compare.values=["acc-economic"]', "--set", 'compare.labels=["economic"]']


def _economic_run(tmp_path) -> dict:
    argv = ["run", "acc-traffic", "--duration", "0.5", "--no-rerun", "--out", str(tmp_path)]
    assert main([*argv, *ECONOMIC]) == 0
    return json.loads((tmp_path / "economic" / "metrics.json").read_text())


@pytest.mark.slow
def test_the_fallbacks_are_recorded(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("MJDRIVE_NO_NATIVE", "1")
    monkeypatch.setattr(native_build, "_announced", set())  # said once per process: say again
    for module in (sensor_native, camera_native, lead_native):
        # look again, as a new process would; restored after, so later tests see the libraries
        monkeypatch.setattr(module.KERNELS, "_tried", False)
        monkeypatch.setattr(module.KERNELS, "_lib", None)
    metrics = _economic_run(tmp_path)
    assert {key: metrics[key] for key in KEYS} == dict.fromkeys(KEYS, 0.0)
    err = capsys.readouterr().err
    assert "the economic ACC's fuel model runs its Python path (MJDRIVE_NO_NATIVE=1)" in err
    assert "the lane camera's preview runs its Python path (MJDRIVE_NO_NATIVE=1)" in err


@pytest.mark.slow
def test_the_compiled_paths_are_recorded(tmp_path) -> None:
    require_compiled(sensor_native.library() is not None, sensor_native.STEM)
    metrics = _economic_run(tmp_path)
    assert {key: metrics[key] for key in KEYS} == dict.fromkeys(KEYS, 1.0)


@pytest.mark.slow
def test_parts_that_do_not_apply_are_not_recorded(tmp_path) -> None:
    """The LQ ACC has no fuel model to compile."""
    argv = ["run", "acc-traffic", "--duration", "0.5", "--no-rerun", "--out", str(tmp_path),
            "--set", 'compare.values=["acc-lq"]', "--set", 'compare.labels=["lq"]']  # fmt: skip
    assert main(argv) == 0
    metrics = json.loads((tmp_path / "lq" / "metrics.json").read_text())
    assert "acc_fuel_model_compiled" not in metrics and "sensor_bus_compiled" in metrics
