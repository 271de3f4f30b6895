"""Issue 13, points 13-14: the compiled kernels build next to their cache (no EXDEV rename),
fall back to a temporary cache when the cache cannot be written, and a Python fallback is
announced once on stderr, recorded with its reason, and fails the agreement tests when a
compiler is present."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from native_support import require_compiled

from mjdrive.vehicle import native_build
from mjdrive.vehicle.native_build import failure_reason, load_library

SOURCE = "int probe_value(void) { return 42; }\n"
needs_compiler = pytest.mark.skipif(
    native_build.compiler() is None or native_build.native_disabled(),
    reason="no C compiler (or MJDRIVE_NO_NATIVE=1)",
)


@pytest.fixture
def caches(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Path]:
    """A private cache and temporary folder; the module's announcements reset."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(native_build.tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(native_build, "_announced", set())
    return tmp_path / "cache" / "mjdrive", tmp_path / "tmp"


@needs_compiler
def test_the_build_renames_within_the_cache(caches, monkeypatch) -> None:
    """os.replace stays on the cache's filesystem (EXDEV when the temporary folder is on
    another one, as with XDG_CACHE_HOME on another disk)."""
    cache, _ = caches
    moves: list[tuple[Path, Path]] = []
    real_replace = os.replace

    def spy(src, dst) -> None:
        moves.append((Path(src), Path(dst)))
        real_replace(src, dst)

    monkeypatch.setattr(native_build.os, "replace", spy)
    lib = load_library(source=SOURCE, stem="probe")
    assert lib is not None and lib.probe_value() == 42
    ((src, dst),) = moves
    assert dst.parent == cache and cache in src.parents
    assert load_library(source=SOURCE, stem="probe") is not None  # cached: no second build
    assert len(moves) == 1


@needs_compiler
def test_an_unwritable_cache_falls_back_and_says_so(caches, tmp_path, monkeypatch, capsys) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))  # cache_dir() cannot be created
    _, tmp = caches
    lib = load_library(source=SOURCE, stem="probe")
    assert lib is not None and lib.probe_value() == 42
    assert list((tmp / f"mjdrive-{os.getuid()}").glob("probe_*.so"))
    err = capsys.readouterr().err
    assert "is not writable; compiled kernels are cached in" in err


@needs_compiler
def test_a_failed_build_records_the_compiler_message(caches) -> None:
    assert load_library(source="int broken(void) { return }\n", stem="broken") is None
    reason = failure_reason("broken")
    assert reason is not None and "the C build failed" in reason and "error" in reason


@needs_compiler
def test_a_failed_build_fails_the_agreement_tests(caches) -> None:
    """Point 14: with a compiler present, an unavailable kernel is a failure, not a skip."""
    assert load_library(source="int broken(void) { return }\n", stem="broken") is None
    with pytest.raises(pytest.fail.Exception, match="compiler is present"):
        require_compiled(False, "broken")


def test_python_path_is_announced_once(caches, monkeypatch, capsys) -> None:
    monkeypatch.setenv("MJDRIVE_NO_NATIVE", "1")
    assert load_library(source=SOURCE, stem="plant_kernel") is None
    assert failure_reason("plant_kernel") == "MJDRIVE_NO_NATIVE=1"
    native_build.announce_python_path("python")
    native_build.announce_python_path("python")
    native_build.announce_python_path("compiled")
    err = capsys.readouterr().err
    assert err.count("the plant runs the python path (MJDRIVE_NO_NATIVE=1)") == 1
    with pytest.raises(pytest.skip.Exception):
        require_compiled(False, "plant_kernel")


@pytest.mark.slow
def test_metrics_record_which_plant_path_ran(tmp_path, monkeypatch) -> None:
    import json

    from mjdrive.scenarios.cli import main

    monkeypatch.setenv("MJDRIVE_NO_NATIVE", "1")
    argv = ["run", "lk-offset", "--duration", "0.5", "--no-rerun", "--out", str(tmp_path)]
    assert main(argv) == 0
    assert json.loads((tmp_path / "metrics.json").read_text())["plant_path"] == "python"
