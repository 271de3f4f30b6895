"""Start-up (issue 15): `mjdrive run` of a lane-keeping scenario imports only what it uses.

scipy.linalg (~0.3 s), rerun (~0.4 s for `--no-rerun`) and matplotlib (drawn by the report
process: `scenarios.report_process`) stay out of the run's own interpreter; a change that
imports one of them at module level again fails here, not only in `mjdrive bench speed`.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from mjdrive.vehicle.native_build import compiler, native_disabled

HEAVY = ("scipy.linalg", "rerun", "matplotlib")

CODE = """
import json, sys
from mjdrive.scenarios.cli import main
code = main(["run", "lk-road", "--duration", "0.5", "--no-rerun", "--out", sys.argv[1]])
print(json.dumps({"code": code, "heavy": [m for m in sys.argv[2:] if m in sys.modules]}))
"""


@pytest.mark.slow
@pytest.mark.skipif(
    native_disabled() or compiler() is None,
    reason="the Python filter paths factor with LAPACK (scipy.linalg) by design",
)
def test_lane_keeping_run_does_not_import_heavy_modules(tmp_path) -> None:
    out = subprocess.run(
        [sys.executable, "-c", CODE, str(tmp_path / "run"), *HEAVY],
        capture_output=True,
        text=True,
        check=True,
    )
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["code"] == 0
    assert result["heavy"] == []
    assert (tmp_path / "run" / "report.png").stat().st_size > 0
