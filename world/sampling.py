"""Sampling a road along its reference line (the `mjdrive road` contract)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjdrive.world.road import Road
from mjdrive.world.road_limits import check_sampling

FIELDS = ("s_m", "x_m", "y_m", "z_m", "heading_rad", "curvature_1pm", "grade_rad", "bank_rad")


@dataclass(frozen=True)
class RoadSamples:
    """Reference-line samples (t = 0); every field is an array over the stations."""

    name: str
    length_m: float
    s_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    heading_rad: np.ndarray
    curvature_1pm: np.ndarray
    grade_rad: np.ndarray
    bank_rad: np.ndarray
    road_id: tuple[str, ...] = ()  # OpenDRIVE roads: the road and ego lane of each sample
    lane_id: tuple[int, ...] = ()

    def to_json_dict(self) -> dict:
        """{"length_m": L, "samples": [{s_m, x_m, ..., bank_rad[, road_id, lane_id]}, ...]}."""
        cols = [getattr(self, f).tolist() for f in FIELDS]
        samples = [dict(zip(FIELDS, row, strict=True)) for row in zip(*cols, strict=True)]
        for row, rid, lid in zip(samples, self.road_id, self.lane_id, strict=False):
            row["road_id"], row["lane_id"] = rid, lid
        return {"length_m": self.length_m, "samples": samples}

    def format_table(self) -> str:
        """A fixed-width text table, with the road length and angles also in degrees."""
        head = (
            f"road {self.name}: length {self.length_m:.3f} m, {len(self.s_m)} samples\n"
            f"{'s_m':>10} {'x_m':>11} {'y_m':>11} {'z_m':>9} {'heading_rad':>12} "
            f"{'curvature_1pm':>14} {'grade_rad':>10} {'bank_rad':>10} "
            f"{'grade_%':>8} {'bank_deg':>8}"
        )
        rows = [
            f"{s:10.2f} {x:11.3f} {y:11.3f} {z:9.3f} {h:12.6f} {k:14.7f} {g:10.6f} {b:10.6f} "
            f"{100 * math.tan(g):8.3f} {math.degrees(b):8.3f}"
            for s, x, y, z, h, k, g, b in zip(*(getattr(self, f) for f in FIELDS), strict=True)
        ]
        return "\n".join([head, *rows])


def sample_road(road: Road, step_m: float) -> RoadSamples:
    """Samples every `step_m` metres from s = 0, always including the end s = L."""
    check_sampling(road.length_m, step_m)  # a positive step, at most MAX_SAMPLES samples
    s = np.arange(0.0, road.length_m, step_m)
    if len(s) == 0 or road.length_m - s[-1] > 1e-9:
        s = np.append(s, road.length_m)
    p = road.point(s, 0.0)
    ego = [road.lanes.ego(float(v)) for v in s] if road.lanes is not None else []
    return RoadSamples(
        road_id=tuple(e[2] for e in ego),
        lane_id=tuple(int(e[3]) for e in ego),
        name=road.name,
        length_m=float(road.length_m),
        s_m=s,
        x_m=np.asarray(p.x_m),
        y_m=np.asarray(p.y_m),
        z_m=np.asarray(p.z_m),
        heading_rad=np.asarray(p.heading_rad),
        curvature_1pm=np.asarray(p.curvature_1pm),
        grade_rad=np.asarray(p.grade_rad),
        bank_rad=np.asarray(p.bank_rad),
    )
