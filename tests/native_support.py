"""Compiled-kernel tests: skip only when the compiled path is off by request or impossible.

With a C compiler present, a kernel that fails to build (a broken C edit) fails the agreement
tests instead of skipping them (issue 13, point 14).
"""

from __future__ import annotations

import pytest

from mjdrive.vehicle.native_build import compiler, failure_reason, native_disabled


def require_compiled(available: bool, stem: str) -> None:
    """Return if the compiled `stem` is available; else skip (MJDRIVE_NO_NATIVE=1 or no
    compiler) or fail (a compiler is present, so the build itself failed)."""
    if available:
        return
    if native_disabled():
        pytest.skip("MJDRIVE_NO_NATIVE=1: the Python/numpy paths run alone")
    if compiler() is None:
        pytest.skip("no C compiler: the Python/numpy paths run alone")
    pytest.fail(
        f"a C compiler is present but the compiled {stem} is unavailable: "
        f"{failure_reason(stem) or 'no reason recorded'}"
    )
