"""The rates and the component periods that depend on them, kept in agreement.

`[rates]` sets how often the runner calls each component. Three component configs carry a
period of their own, the step on which they act between calls: the RHSC's and the LQR's
`control_period_s` (lateral), the dual UKF's `step_s` (estimator; it averages the samples of a
step, so `est-*` call it at 100 Hz and it steps at 50 Hz) and the NMPC's `sample_time_s`
(longitudinal). Each period must be a whole multiple of its call period, or the component
would act on a jittered grid; a scenario where it is not gets a `ScenarioError` naming both
keys, before anything is built.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

from mjdrive.control.acc_config import NmpcConfig
from mjdrive.control.acc_economic_config import EconomicConfig
from mjdrive.control.lane_lqr import LqrConfig
from mjdrive.control.rhsc_config import RhscConfig
from mjdrive.estimation.dual_ukf_config import DualUkfConfig
from mjdrive.scenarios.config import ScenarioError

# (config table path, its config class, the period field, the rate key, the stack slot and the
# slot values that use the config)
PERIOD_FIELDS = (
    (("lane_keeper", "rhsc"), RhscConfig, "control_period_s", "lateral_hz", "lateral", ("rhsc",)),
    (("lane_keeper", "lqr"), LqrConfig, "control_period_s", "lateral_hz", "lateral", ("lqr",)),
    (("estimator", "config"), DualUkfConfig, "step_s", "estimator_hz", "estimator", ("dual-ukf",)),
    (
        ("acc", "config", "nmpc"),
        NmpcConfig,
        "sample_time_s",
        "longitudinal_hz",
        "longitudinal",
        ("acc-nmpc", "acc-nmpc-gear"),
    ),
    (
        ("acc", "config", "economic"),
        EconomicConfig,
        "sample_time_s",
        "longitudinal_hz",
        "longitudinal",
        ("acc-economic",),
    ),
)


def _default(cls: type, name: str) -> float:
    return next(f.default for f in fields(cls) if f.name == name)


def check_rate_periods(scenario: dict[str, Any]) -> None:
    """Raise `ScenarioError` where a component's period is not a whole multiple of the period
    at which the runner calls it (only for the components the stack runs)."""
    for path, cls, period_field, rate_key, slot, users in PERIOD_FIELDS:
        if scenario["stack"][slot] not in users:
            continue
        table: Any = scenario
        for key in path:
            table = table.get(key, {}) if isinstance(table, dict) else {}
        given = table.get(period_field) if isinstance(table, dict) else None
        period_s = float(given if given is not None else _default(cls, period_field))
        call_s = 1.0 / float(scenario["rates"][rate_key])
        ratio = period_s / call_s
        if round(ratio) < 1 or not math.isclose(ratio, round(ratio), rel_tol=0, abs_tol=1e-6):
            source = "" if given is not None else " (its default)"
            raise ScenarioError(
                f"scenario: '{'.'.join(path)}.{period_field}' = {period_s:g} s{source} is not a "
                f"whole multiple of the call period {call_s:g} s of 'rates.{rate_key}' = "
                f"{scenario['rates'][rate_key]:g}; set '{'.'.join(path)}.{period_field}' to "
                f"k / {rate_key} (k = 1, 2, ...) or change the rate"
            )
