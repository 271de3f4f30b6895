"""How fast the machine is right now: a fixed reference workload, timed around every bench run.

A shared or virtual machine's speed drifts (this project's 2-core VM runs some minutes 1.5-2.3x
slower with nothing else running), and every timing key moves with it. `mjdrive bench` times
this workload before and after its benchmarks (`machine_ref_ms_start`, `machine_ref_ms_end`):
a run whose reference is well above the machine's usual value was measured in a slow spell,
and its timings say so. The workload is the mix a simulation tick has: plain Python float
arithmetic and attribute access, small numpy products and allocations; its value is the
median of `REPEATS` timings (ms), so one preemption does not move it.
"""

from __future__ import annotations

import math
import time

import numpy as np

REPEATS = 7
_SIZE = 24  # the RHSC's QP size: small dense products, as in the stack


def _workload(matrix: np.ndarray, vector: np.ndarray) -> float:
    """About 5 ms on this machine at its usual speed; returns a value so nothing is skipped."""
    total = 0.0
    for i in range(4000):
        x = 0.5 + 1e-4 * i
        total += math.sin(x) * math.exp(-x) + x * x / (1.0 + x)
        if i % 8 == 0:
            product = matrix.dot(vector)
            total += float(product.sum()) + float(np.concatenate((vector, product))[3])
    return total


def machine_reference_ms() -> float:
    """The median wall time of the reference workload, in ms."""
    rng = np.random.default_rng(0)
    matrix, vector = rng.normal(size=(_SIZE, _SIZE)), rng.normal(size=_SIZE)
    _workload(matrix, vector)  # warm: code paths and caches
    times = []
    for _ in range(REPEATS):
        started = time.perf_counter()
        _workload(matrix, vector)
        times.append(1e3 * (time.perf_counter() - started))
    return float(np.median(times))
