"""Build and load the plant's C kernels: the system compiler, a per-user cache, ctypes.

One shared library per source text (the file name carries a hash of the source and the
flags), built once into `$XDG_CACHE_HOME/mjdrive` (default `~/.cache/mjdrive`). Flags keep
IEEE semantics (`-ffp-contract=off`: no fused multiply-add), so the compiled arithmetic
rounds exactly like the Python reference paths it mirrors. `MJDRIVE_NO_NATIVE=1`, a missing
compiler or a failed build make `load_library` return None; callers then use Python/numpy.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

CFLAGS = ("-O2", "-shared", "-fPIC", "-ffp-contract=off", "-fno-fast-math")


def native_disabled() -> bool:
    """True when `MJDRIVE_NO_NATIVE=1` asks for the Python/numpy paths only."""
    return os.environ.get("MJDRIVE_NO_NATIVE") == "1"


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "mjdrive"


def load_library(
    *, source: str, stem: str, include_dirs: tuple[str, ...] = ()
) -> ctypes.CDLL | None:
    """Compile `source` (C99) into the cache if needed and load it; None if unavailable.
    `include_dirs` are added with -I (their paths are part of the cache key)."""
    if native_disabled():
        return None
    flags = (*CFLAGS, *(f"-I{d}" for d in include_dirs))
    digest = hashlib.sha256((source + " ".join(flags)).encode()).hexdigest()[:16]
    lib_path = cache_dir() / f"{stem}_{digest}.so"
    if not lib_path.exists():
        compiler = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
        if compiler is None:
            return None
        try:
            lib_path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory() as tmp:
                src = Path(tmp) / f"{stem}.c"
                src.write_text(source)
                out = Path(tmp) / lib_path.name
                subprocess.run(
                    [compiler, *flags, "-o", str(out), str(src), "-lm"],
                    check=True,
                    capture_output=True,
                    timeout=120,
                )
                os.replace(out, lib_path)
        except (OSError, subprocess.SubprocessError):
            return None
    try:
        return ctypes.CDLL(str(lib_path))
    except OSError:
        return None
