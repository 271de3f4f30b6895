"""The trace: channels that start late or skip rows are NaN-padded; vectors keep their times."""

from __future__ import annotations

import numpy as np

from mjdrive.scenarios.trace import Trace


def test_columns_are_aligned_with_time() -> None:
    trace = Trace()
    for i in range(6):
        trace.begin_row(0.1 * i)
        trace.scalar("a", i)
        if i >= 2 and i % 2 == 0:
            trace.pair("grade_deg", estimate=i + 0.5, truth=i)
            trace.vector("pose", [i, -i])
    trace.finish()
    assert len(trace) == 6
    np.testing.assert_array_equal(trace.column("a"), np.arange(6.0))
    np.testing.assert_array_equal(
        trace.column("pairs/grade_deg/truth"), [np.nan, np.nan, 2, np.nan, 4, np.nan]
    )
    times, poses = trace.vectors("pose")
    np.testing.assert_allclose(times, [0.2, 0.4])
    np.testing.assert_array_equal(poses, [[2, -2], [4, -4]])
