"""qpOASES's licence banner is silenced where CasADi builds a solver or a solver memory, and
only there: what the process prints before and after still reaches its standard output."""

import subprocess
import sys

CODE = """
import casadi as ca
from mjdrive.control.solver_banner import banner_silenced
print("before", flush=True)
with banner_silenced():
    sparsity = {"h": ca.DM.eye(2).sparsity(), "a": ca.DM([[1, 1]]).sparsity()}
    solver = ca.conic("q", "qpoases", sparsity)
    buffer = solver.buffer()
    print("inside")
print("after")
"""


def test_banner_is_silenced_and_stdout_restored():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, check=True)
    assert "qpOASES" not in out.stdout
    assert out.stdout.split() == ["before", "after"]


def test_without_it_casadi_prints_the_banner():
    """The guard above is not vacuous: the same build prints the banner unguarded."""
    code = CODE.replace("with banner_silenced():", "if True:")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "qpOASES" in out.stdout
