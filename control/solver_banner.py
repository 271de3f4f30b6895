"""Silence the licence banner qpOASES prints when CasADi creates a solver or a solver memory.

qpOASES writes its banner (10 lines, with C `printf`) each time CasADi builds a `conic` on it
and each time a new solver memory is made (`Function.buffer()`), whatever `printLevel` says;
CasADi's wheel has no switch for it (the build flag WITH_NO_QPOASES_BANNER, casadi/casadi#1983).
A campaign builds hundreds, and the banner buried its progress bar. Around those two calls
only, never around a solve, file descriptor 1 points at the null device; C's buffers are
flushed before it is restored, so nothing printed there leaks out afterwards.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator

_STDOUT_FD = 1


def _flush_c_streams() -> None:
    with contextlib.suppress(OSError, AttributeError):  # no C runtime: nothing buffered there
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def banner_silenced() -> Iterator[None]:
    """Run the block with the process's standard output (fd 1) on the null device."""
    with contextlib.suppress(AttributeError, OSError, ValueError):  # a closed or odd stdout
        sys.stdout.flush()
    _flush_c_streams()
    saved = os.dup(_STDOUT_FD)
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, _STDOUT_FD)
        finally:
            os.close(null)
        yield
    finally:
        with contextlib.suppress(AttributeError, OSError, ValueError):
            sys.stdout.flush()  # what the block printed from Python goes where it went
        _flush_c_streams()
        os.dup2(saved, _STDOUT_FD)
        os.close(saved)
