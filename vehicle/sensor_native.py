"""The sensor bus's per-sample arithmetic (`SensorSuite.sample`) compiled: delayed ideal + bias
+ noise, quantised, lost -> NaN, for the 15 bus values in one call.

Why (docs/speed.md, "Plant wrapper"): after the plant's own Python was cut, the bus noise model
was the largest Python piece of a 10 ms tick (about 17 us, a dozen numpy calls on 15 values).
The C is `SensorSuite.sample`'s numpy expression element by element in the same order
(`(raw + bias) + noise`, `rint(x / quantum) * quantum`, built by `vehicle.native_build` without
FMA), so the bus is the same to the last bit; the random variates stay numpy's, drawn per block
as before. Without the library (`MJDRIVE_NO_NATIVE=1`, no compiler) the numpy path runs,
announced once on stderr. tests/test_sensors.py checks both paths give the same samples.
"""

from __future__ import annotations

import ctypes

from mjdrive.vehicle.native_build import announce_fallback, load_library

STEM = "bus_kernel"

SOURCE = r"""
#include <math.h>

/* out[j] = quantised ((hist[rows[j], j] + bias[j]) + noise[j]), NaN where lost */
void bus_corrupt(const double *hist, const long *rows, int n, const double *bias,
                 const double *noise, const unsigned char *quantised, const double *quantum,
                 const unsigned char *lost, double *out) {
    for (int j = 0; j < n; ++j) {
        double x = hist[rows[j] * n + j] + bias[j] + noise[j];
        if (quantised[j]) x = rint(x / quantum[j]) * quantum[j];
        out[j] = lost[j] ? NAN : x;
    }
}
"""

_lib: ctypes.CDLL | None = None
_tried = False


def corrupt_function():
    """The compiled `bus_corrupt`, or None (announced once: the numpy path runs)."""
    global _lib, _tried
    if not _tried:
        _tried = True
        _lib = load_library(source=SOURCE, stem=STEM)
        if _lib is None:
            announce_fallback("the sensor bus", STEM)
        else:
            _lib.bus_corrupt.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int] + [
                ctypes.c_void_p
            ] * 6
            _lib.bus_corrupt.restype = None
    return None if _lib is None else _lib.bus_corrupt


__all__ = ["SOURCE", "STEM", "corrupt_function"]
