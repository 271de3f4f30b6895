"""The acc rows say what a missing braking match or a late lift-off means, never 'nan s'."""

from __future__ import annotations

import math

from mjdrive.scenarios.studies.acc_rows import _before_after, acc_rows


def test_a_missing_braking_match_is_said_in_words() -> None:
    rows = acc_rows("c", {"fuel_saving_pct": 1.0, "braking_lead_s": math.nan})
    lead = next(r for r in rows if r.quantity == "braking onset lead, NMPC vs LQ")
    assert lead.ours == "no matched braking onset" and lead.met is False


def test_lift_off_before_or_after() -> None:
    assert _before_after(0.2) == "0.2 s before"
    assert _before_after(-9.8) == "9.8 s after"
    assert _before_after(math.nan) == "(no lift-off matched)"
