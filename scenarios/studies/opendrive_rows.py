"""`mjdrive reproduce` rows for OpenDRIVE networks (issue 16): xodr-merge, xodr-town, xodr-banked.

Each row runs its built-in scenario on the MuJoCo plant and reads the true lane offset (from the
lane's true centre, `world.route_lanes`), the road the car reached and, on the banked network,
the dual UKF's errors. The thesis drove no OpenDRIVE maps: its column quotes the nearest
figure (RHSC lane keeping, dual-UKF accuracy on I-580, digest sec. 6); the targets are the
lane-keeping and estimation targets of issues 5 and 6. `quick` shortens every run to 20 s
(xodr-town then starts at route station 150 m, so it still crosses the junction).
"""

from __future__ import annotations

import math

import numpy as np

from mjdrive.scenarios.studies.lane_rows import run_lane_scenario
from mjdrive.scenarios.studies.reproduce import ResultRow

MAX_OFFSET_M = 0.2  # the car stays within 0.2 m of the lane's true centre


def _reached(run) -> str:
    """'road R lane L at S m' of the last recorded station."""
    s = float(run.station_m[np.isfinite(run.station_m)][-1])
    _, _, road_id, lane = run.road.lanes.ego(s)
    return f"road {road_id} lane {lane} at route station {s:.0f} m"


def _joint_gap_mm(road) -> float:
    """Largest position gap of the route's reference line over its joints (mm)."""
    gaps = [0.0]
    for piece in road.lanes.pieces[1:]:
        a, b = road.point(piece.s0_m - 1e-9), road.point(piece.s0_m + 1e-9)
        gaps.append(math.dist((a.x_m, a.y_m, a.z_m), (b.x_m, b.y_m, b.z_m)) * 1e3)
    return max(gaps)


def _lane_rows(name: str, case: str, quick: bool, quick_start_m: float) -> list[ResultRow]:
    """`quick` runs 20 s from `quick_start_m`, placed so that the run still drives through
    the route's junction."""
    sets = ["duration_s=20", f"initial.station_m={quick_start_m}"] if quick else []
    run = run_lane_scenario(name, sets)
    gap = _joint_gap_mm(run.road)
    ids = "-".join(run.road.lanes.road_ids)
    joint = ResultRow(
        case,
        "route (roads) and its largest joint gap",
        "-",
        f"{ids}, {gap:.3f} mm",
        "<= 1 mm",
        bool(gap <= 1.0),
    )
    return [joint, *_lane_rows_from(run, case)]


def _banked_rows(quick: bool) -> list[ResultRow]:
    case = "xodr-banked (own network: 3 roads, grade, bank, crown; dual UKF + RHSC)"
    run = run_lane_scenario("xodr-banked", ["duration_s=20"] if quick else [])
    m = run.metrics
    rows = _lane_rows_from(run, case)  # the route's joints: tests/test_opendrive_network.py
    for key, quantity, thesis, limit in (
        ("grade_err_std_deg", "grade error std", "0.39 deg (I-580)", 0.2),
        ("bank_err_std_deg", "bank error std (local bank incl. crown)", "-", 0.3),
        ("roll_err_std_deg", "roll error std", "-", 0.2),
    ):
        v = m.get(key, math.nan)
        rows.append(
            ResultRow(case, quantity, thesis, f"{v:.3f} deg", f"<= {limit:g} deg", bool(v <= limit))
        )
    speed = m.get("speed_mean_kph", math.nan)
    rows.append(
        ResultRow(
            case, "mean speed (set from the road type records)", "-", f"{speed:.1f} km/h", "-", None
        )
    )
    return rows


def _lane_rows_from(run, case: str) -> list[ResultRow]:
    off = run.offset_m[np.isfinite(run.offset_m)]
    return [
        ResultRow(
            case,
            "offset mean / max |offset|",
            "0.079 m mean (I-580, RHSC)",
            f"{off.mean():.3f} / {np.abs(off).max():.3f} m",
            f"max <= {MAX_OFFSET_M:g} m",
            bool(np.abs(off).max() <= MAX_OFFSET_M),
        ),
        ResultRow(case, "reached", "-", _reached(run), "-", None),
    ]


def reproduction_rows(quick: bool) -> list[ResultRow]:
    """Rows of xodr-merge, xodr-town and xodr-banked."""
    return [
        *_lane_rows(
            "xodr-merge", "xodr-merge (esmini motorway: on-ramp, junction, lane ends)", quick, 10.0
        ),
        *_lane_rows(
            "xodr-town", "xodr-town (fabriksgatan: paramPoly3, junction, 40 km/h)", quick, 150.0
        ),
        *_banked_rows(quick),
    ]
