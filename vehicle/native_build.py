"""Build and load the plant's C kernels: the system compiler, a per-user cache, ctypes.

One shared library per source text (the file name carries a hash of the source and the
flags), built once into `$XDG_CACHE_HOME/mjdrive` (default `~/.cache/mjdrive`); when that
folder cannot be written (a read-only HOME), into `<tmp>/mjdrive-<uid>` instead, which is
announced. The compiler writes into a temporary folder inside the cache folder, so the final
rename never crosses filesystems (EXDEV). Flags keep IEEE semantics (`-ffp-contract=off`: no
fused multiply-add), so the compiled arithmetic rounds exactly like the Python reference paths
it mirrors. `MJDRIVE_NO_NATIVE=1`, a missing compiler or a failed build make `load_library`
return None, with the reason kept (`failure_reason`); callers then use Python/numpy, and the
plant says so once on stderr (`announce_python_path`) and in each run's `metrics.json`.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

CFLAGS = ("-O2", "-shared", "-fPIC", "-ffp-contract=off", "-fno-fast-math")
_failures: dict[str, str] = {}  # stem -> why its library is unavailable
_announced: set[str] = set()


def native_disabled() -> bool:
    """True when `MJDRIVE_NO_NATIVE=1` asks for the Python/numpy paths only."""
    return os.environ.get("MJDRIVE_NO_NATIVE") == "1"


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "mjdrive"


def fallback_cache_dir() -> Path:
    """The per-user cache in the temporary folder, used when `cache_dir()` is not writable."""
    return Path(tempfile.gettempdir()) / f"mjdrive-{os.getuid()}"


def compiler() -> str | None:
    """The C compiler (`$CC`, else cc or gcc), or None."""
    return shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")


def failure_reason(stem: str) -> str | None:
    """Why the library `stem` is unavailable (None if it loaded or was never asked for)."""
    return _failures.get(stem)


def record_failure(stem: str, reason: str) -> None:
    _failures[stem] = reason


def _say_once(message: str) -> None:
    if message not in _announced:
        _announced.add(message)
        print(f"mjdrive: {message}", file=sys.stderr, flush=True)


def announce_python_path(path: str, stem: str = "plant_kernel") -> None:
    """Say once per process, on stderr, that the plant runs without its compiled loop."""
    if path != "compiled":
        reason = failure_reason(stem) or "unknown reason"
        _say_once(f"the plant runs the {path} path ({reason}); runs are about 3x slower")


def announce_fallback(component: str, stem: str) -> None:
    """Say once per process, on stderr, that `component` runs its Python path, and why."""
    _say_once(f"{component} runs its Python path ({failure_reason(stem) or 'unknown reason'})")


def _own(folder: Path) -> bool:
    """The folder is ours and not writable by others (libraries are loaded from it)."""
    st = folder.stat()
    return st.st_uid == os.getuid() and not st.st_mode & 0o022


def _caches() -> list[Path]:
    return [cache_dir(), fallback_cache_dir()]


def _writable_cache() -> Path | None:
    for folder in _caches():
        try:
            folder.mkdir(mode=0o700, parents=True, exist_ok=True)
            if not _own(folder):
                continue
            with tempfile.TemporaryDirectory(dir=folder):
                pass
        except OSError:
            continue
        if folder != cache_dir():
            _say_once(f"{cache_dir()} is not writable; compiled kernels are cached in {folder}")
        return folder
    return None


def _build(source: str, stem: str, flags: tuple[str, ...], name: str) -> Path | None:
    """Compile into a writable cache folder; the library path, or None (reason recorded)."""
    cc = compiler()
    if cc is None:
        record_failure(stem, "no C compiler found (cc, gcc or $CC)")
        return None
    cache = _writable_cache()
    if cache is None:
        record_failure(stem, f"neither {cache_dir()} nor {fallback_cache_dir()} is writable")
        return None
    lib_path = cache / name
    try:
        with tempfile.TemporaryDirectory(dir=cache, prefix=".build-") as tmp:
            src = Path(tmp) / f"{stem}.c"
            src.write_text(source)
            out = Path(tmp) / name
            subprocess.run(
                [cc, *flags, "-o", str(out), str(src), "-lm"],
                check=True,
                capture_output=True,
                text=True,
                timeout=120,
            )
            os.replace(out, lib_path)  # same folder tree: atomic, never EXDEV
    except subprocess.CalledProcessError as exc:
        first = (exc.stderr or "").strip().splitlines()[:3]
        record_failure(stem, f"the C build failed: {' | '.join(first) or exc}")
        return None
    except (OSError, subprocess.SubprocessError) as exc:
        record_failure(stem, f"the C build failed: {exc}")
        return None
    return lib_path


def library_path(
    *, source: str, stem: str, include_dirs: tuple[str, ...] = ()
) -> Path | None:
    """Compile `source` (C99) into the cache if needed; the shared library's path, or None
    if unavailable (the reason recorded: `failure_reason`). For loaders other than ctypes
    (CasADi's `external`); `load_library` loads it with ctypes.
    `include_dirs` are added with -I (their paths are part of the cache key)."""
    if native_disabled():
        record_failure(stem, "MJDRIVE_NO_NATIVE=1")
        return None
    flags = (*CFLAGS, *(f"-I{d}" for d in include_dirs))
    digest = hashlib.sha256((source + " ".join(flags)).encode()).hexdigest()[:16]
    name = f"{stem}_{digest}.so"
    cached = [d / name for d in _caches() if (d / name).exists() and _own(d)]
    lib_path = cached[0] if cached else _build(source, stem, flags, name)
    if lib_path is not None:
        _failures.pop(stem, None)
    return lib_path


def load_library(
    *, source: str, stem: str, include_dirs: tuple[str, ...] = ()
) -> ctypes.CDLL | None:
    """Compile `source` (C99) into the cache if needed and load it; None if unavailable.
    `include_dirs` are added with -I (their paths are part of the cache key)."""
    lib_path = library_path(source=source, stem=stem, include_dirs=include_dirs)
    if lib_path is None:
        return None
    try:
        lib = ctypes.CDLL(str(lib_path))
    except OSError as exc:
        record_failure(stem, f"cannot load {lib_path}: {exc}")
        return None
    _failures.pop(stem, None)
    return lib


class KernelLibrary:
    """A component's compiled kernels, built and loaded on first use (once per process): the
    library, or None when unavailable, announced once on stderr with its reason. `configure`
    sets the functions' ctypes signatures on the loaded library (and may check a struct's size,
    raising if the ctypes mirror does not match the C)."""

    def __init__(
        self, *, source: str, stem: str, component: str,
        configure: Callable[[ctypes.CDLL], None],
    ) -> None:  # fmt: skip
        self.source, self.stem, self.component = source, stem, component
        self._configure = configure
        self._lib: ctypes.CDLL | None = None
        self._tried = False

    def get(self) -> ctypes.CDLL | None:
        if not self._tried:
            self._tried = True
            lib = load_library(source=self.source, stem=self.stem)
            if lib is None:
                announce_fallback(self.component, self.stem)
            else:
                self._configure(lib)
            self._lib = lib
        return self._lib
