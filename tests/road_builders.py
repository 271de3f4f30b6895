"""Hand-made roads for tests: a two-lane road on a given plan view."""

from __future__ import annotations

from mjdrive.world.planview import PlanView
from mjdrive.world.road import Road


def two_lane_road(segments, **profiles) -> Road:
    """Two 3.6 m lanes right of the reference line on `segments`; `profiles` are the Road's
    elevation / superelevation / ... (defaults where not given)."""
    return Road(
        name="t",
        plan_view=PlanView(segments),
        lane_count=2,
        lane_width_m=3.6,
        right_edge_t_m=-3.6,
        **profiles,
    )
