"""The RHSC's compiled vector kernels (`control/rhsc_native.py`) against the numpy path: the
same q, l, u, plans, states and sliding values to rounding, over speeds (both horizon sizes),
disturbances, the terminal constraint and a change of the steering limits."""

import numpy as np
import pytest
from native_support import require_compiled

from mjdrive.control import rhsc_native
from mjdrive.control.lateral_models import LateralParams
from mjdrive.control.rhsc import RhscQp
from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.control.rhsc_problem import predict, sliding_values
from mjdrive.models.params import load_vehicle

LAT = LateralParams.from_vehicle(load_vehicle())


def _pair(cfg: RhscConfig) -> tuple[RhscQp, RhscQp]:
    compiled = RhscQp(LAT, cfg, max_angle_rad=0.6, max_rate_radps=1.0)
    require_compiled(compiled.compute_path == "compiled", rhsc_native.STEM)
    numpy_path = RhscQp(LAT, cfg, max_angle_rad=0.6, max_rate_radps=1.0)
    numpy_path._library = None  # every size built from here on runs the numpy path
    numpy_path._kernels = None
    return compiled, numpy_path


def _inputs(rng: np.random.Generator, n: int, speed: float, disturbance: float) -> dict:
    kappa = rng.normal(0.0, 2e-3, n)
    return dict(
        x0=rng.normal(0.0, [0.3, 0.02, 0.005, 0.03, 0.01, 0.1]),
        speed_mps=speed,
        curvature_1pm=kappa,
        curvature_end_1pm=kappa + rng.normal(0.0, 1e-4, n),
        bank_accel_mps2=rng.normal(0.0, 0.5, n),
        previous_command_rad=float(rng.normal(0.0, 0.01)),
        steer_disturbance_rad=disturbance,
    )


@pytest.mark.parametrize("terminal", [False, True])
def test_compiled_vectors_and_solution_equal_the_numpy_path(terminal):
    compiled, numpy_path = _pair(RhscConfig(terminal_sliding=terminal, schedule_step=True))
    rng = np.random.default_rng(3)
    sizes = set()
    for k in range(60):
        speed = float(rng.uniform(8.0, 45.0))
        if k == 30:  # new steering limits: the templates (and the bound vectors) are rebuilt
            for qp in (compiled, numpy_path):
                qp.max_angle, qp.max_rate = 0.5, 0.8
        inputs = _inputs(rng, compiled.horizon_for(speed)[1], speed,
                         0.0 if k % 3 else float(rng.normal(0.0, 0.01)))  # fmt: skip
        prob_a, prob_b = compiled.problem(**inputs), numpy_path.problem(**inputs)
        a, b = compiled.solve(prob_a), numpy_path.solve(prob_b)
        sizes.add(compiled.n_u)
        assert compiled._kernels is not None and numpy_path._kernels is None
        for mine, theirs in ((compiled._q, numpy_path._q), (compiled._lo, numpy_path._lo),
                             (compiled._hi, numpy_path._hi)):  # fmt: skip
            np.testing.assert_allclose(mine, theirs, rtol=1e-12, atol=1e-15)
        assert a.ok and b.ok
        np.testing.assert_allclose(a.steer_plan_rad, b.steer_plan_rad, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(a.states, b.states, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(a.sliding, b.sliding, rtol=1e-9, atol=1e-12)
        # and both are the model's prediction of their plan (eq. 3.27) and its sliding values
        np.testing.assert_allclose(a.states, predict(prob_a, a.steer_plan_rad), atol=1e-9)
        np.testing.assert_allclose(
            a.sliding, sliding_values(prob_a, a.states, prob_a.rho), atol=1e-9
        )
    assert len(sizes) == 2  # both horizon sizes ran


def test_kernels_refuse_maps_of_another_size():
    lib = rhsc_native.library()
    require_compiled(lib is not None, rhsc_native.STEM)
    kernels = rhsc_native.RhscKernels(lib, n=4, nx=6)
    with pytest.raises(ValueError, match="do not fit N=4"):
        kernels.bind_maps(maps=np.zeros((9, 18)), maps_d=np.zeros(9), post=np.zeros((34, 18)))
    with pytest.raises(ValueError, match="lo must be contiguous float64"):
        kernels.bind_vectors(np.zeros(8), np.zeros(42)[::2], np.zeros(21))


@pytest.mark.slow
def test_metrics_record_which_rhsc_vector_path_ran(tmp_path, monkeypatch, capsys) -> None:
    import json

    from mjdrive.estimation import lead_native
    from mjdrive.scenarios.cli import main
    from mjdrive.vehicle import camera_native, native_build, sensor_native

    monkeypatch.setenv("MJDRIVE_NO_NATIVE", "1")
    monkeypatch.setattr(native_build, "_announced", set())  # said once per process: say again
    for module in (rhsc_native, sensor_native, camera_native, lead_native):
        # look again, as a new process would; restored after, so later tests see the libraries
        monkeypatch.setattr(module.KERNELS, "_tried", False)
        monkeypatch.setattr(module.KERNELS, "_lib", None)
    argv = ["run", "banked-curve", "--duration", "0.5", "--no-rerun", "--out", str(tmp_path)]
    assert main(argv) == 0
    assert json.loads((tmp_path / "metrics.json").read_text())["rhsc_kernels_compiled"] == 0.0
    assert "the RHSC's vector work runs its Python path" in capsys.readouterr().err
