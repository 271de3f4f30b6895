"""The economic NMPC's batched fuel model (`control/acc_fuel_eval.py`): the compiled
(generated C) evaluation gives the SX function's values exactly, rate, gradient and Hessian."""

import numpy as np
from native_support import require_compiled

from mjdrive.control.acc_fuel_eval import STEM, BatchedFuel, _Mapped
from mjdrive.control.fuel_model_plant import PlantFuelModel
from mjdrive.models.engine_map import load_engine_map
from mjdrive.models.params import load_vehicle


def _points(m: int) -> np.ndarray:
    rng = np.random.default_rng(5)
    columns = (rng.uniform(0.5, 40.0, m), rng.uniform(-3.0, 2.5, m), rng.uniform(2.0, 45.0, m),
               rng.uniform(0.85, 0.97, m), rng.uniform(1500.0, 1900.0, m))
    return np.vstack([*columns, rng.integers(0, 2, m).astype(float)])


def test_compiled_fuel_model_equals_the_sx_function():
    params = load_vehicle()
    model = PlantFuelModel.from_params(params, load_engine_map(params.powertrain))
    fuel = BatchedFuel(model)
    require_compiled(fuel.compute_path == "compiled", f"{STEM}_hess")
    points = _points(93)
    for derivatives in (True, False):
        got = fuel.evaluate(points, derivatives=derivatives)
        reference = _Mapped(model.casadi_rate(derivatives=derivatives), 93, derivatives)
        reference.points[:] = points
        reference.trigger()
        want = [reference.outputs[0][:, 0], *reference.outputs[1:]]
        assert len(got) == len(want) == (3 if derivatives else 1)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(a, b)
        assert np.isfinite(got[0]).all() and (got[0] >= 0.0).all()
