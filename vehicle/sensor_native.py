"""The sensor bus's per-sample arithmetic (`SensorSuite.sample`) compiled: delayed ideal + bias
+ noise, quantised, lost -> NaN, for the 15 bus values in one call.

Why (docs/speed.md, "Plant wrapper"): after the plant's own Python was cut, the bus noise model
was the largest Python piece of a 10 ms tick (about 17 us, a dozen numpy calls on 15 values).
The C is `SensorSuite.sample`'s numpy expression element by element in the same order
(`(raw + bias) + noise`, `rint(x / quantum) * quantum`, built by `vehicle.native_build` without
FMA), so the bus is the same to the last bit; the random variates stay numpy's, drawn per block
as before. Without the library (`MJDRIVE_NO_NATIVE=1`, no compiler) the numpy path runs,
announced once on stderr. tests/test_sensors.py checks both paths give the same samples.

`BusArgs` holds the suite's buffers, its ring state (head, fill, the row in the variate block)
and the sample's pointers (history row, delayed rows, the block's noise and dropout rows), so
a call passes one pointer; `bus_advance` is `SensorSuite._advance`'s bookkeeping. The plant's
compiled reader (`vehicle.readout_native.plant_sense`) advances the ring, fills the history
row and corrupts it in one call.
"""

from __future__ import annotations

import ctypes

from mjdrive.vehicle.native_build import KernelLibrary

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

typedef struct {
    double *hist; const long *rows; const double *bias, *noise, *quantum;
    const unsigned char *quantised, *lost; double *out; int n, head;
    /* the ring and the variate block, moved on by bus_advance */
    const long *full_rows, *delay; long *scratch; const double *noise0;
    const unsigned char *lost0; int length, count, i, pad;
} BusArgs;

int bus_struct_size(void) { return (int)sizeof(BusArgs); }

/* bus_corrupt on the buffers and the sample's rows held in a BusArgs */
void bus_sample(const BusArgs *b) {
    bus_corrupt(b->hist, b->rows, b->n, b->bias, b->noise, b->quantised, b->quantum, b->lost,
                b->out);
}

/* SensorSuite._advance's bookkeeping: the ring head and fill, each value's delayed row
   ((head - min(delay, count - 1)) mod length until the ring is full, then the table row),
   and the block row i of the noise and dropout draws (i += 1). */
void bus_advance(BusArgs *b) {
    int n = b->n, len = b->length;
    b->head = (b->head + 1) % len;
    b->count = b->count + 1 < len ? b->count + 1 : len;
    if (b->count == len) {
        b->rows = b->full_rows + (long)n * b->head;
    } else {
        for (int j = 0; j < n; ++j) {
            long d = b->delay[j] < b->count - 1 ? b->delay[j] : b->count - 1;
            long r = (b->head - d) % len;
            b->scratch[j] = r < 0 ? r + len : r;
        }
        b->rows = b->scratch;
    }
    b->noise = b->noise0 + (long)n * b->i;
    b->lost = b->lost0 + (long)n * b->i;
    b->i += 1;
}
"""

_P = ctypes.c_void_p


class BusArgs(ctypes.Structure):
    """Mirror of the C `BusArgs`."""

    _fields_ = (
        [
            (name, _P)
            for name in ("hist", "rows", "bias", "noise", "quantum", "quantised", "lost", "out")
        ]
        + [("n", ctypes.c_int), ("head", ctypes.c_int)]
        + [(name, _P) for name in ("full_rows", "delay", "scratch", "noise0", "lost0")]
        + [(name, ctypes.c_int) for name in ("length", "count", "i", "pad")]
    )




def corrupt_function():
    """The compiled `bus_sample` (one `BusArgs` pointer), or None (announced once: the numpy
    path runs)."""
    lib = library()
    return None if lib is None else lib.bus_sample


def _configure(lib: ctypes.CDLL) -> None:
    for name in ("bus_sample", "bus_advance"):
        getattr(lib, name).argtypes = [ctypes.POINTER(BusArgs)]
        getattr(lib, name).restype = None
    lib.bus_struct_size.restype = ctypes.c_int
    if lib.bus_struct_size() != ctypes.sizeof(BusArgs):
        raise RuntimeError("sensor bus kernel: ctypes mirror does not match the C layout")


KERNELS = KernelLibrary(source=SOURCE, stem=STEM, component="the sensor bus", configure=_configure)


def library() -> ctypes.CDLL | None:
    """The bus kernel library (`bus_sample`, `bus_advance`), or None (announced once)."""
    return KERNELS.get()


__all__ = ["SOURCE", "STEM", "BusArgs", "corrupt_function", "library"]
