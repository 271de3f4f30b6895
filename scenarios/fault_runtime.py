"""Sensor faults in a run: the injector on the bus side, the stack's screens on the other.

The runner passes every bus, camera and radar sample through `FaultRuntime`: first the
scenario's faults (`vehicle.faults.FaultInjector`, seeded from the scenario seed: what the
sensors publish), then the stack's own checks, which see only what was published: the
plausibility screen (`estimation.sensor_screen`) and the radar track confirmation
(`estimation.radar_gate`). Both checks run in every scenario, with or without faults.

Recorded each row (docs/faults.md): `faults/lane_margin_m` (`lane_margin_m`), `faults/active`
and `faults/<kind>` (what was injected: ground truth, for the metrics only), and what the
stack detected: `detect/screen` (values the screen removed since the last row),
`detect/ukf_gated` (measurements the dual UKF's innovation gate rejected),
`detect/radar_rejected` (tracks withheld as unconfirmed), `detect/radar_coasting` (the ACC
coasting a missing front track), `detect/lane_lost` (the lane keeper
dead-reckoning or falling back without the lane), and `detect/any`. Changes are also trace
events ("fault start: ...", "detected: ...").
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

from mjdrive.estimation.radar_gate import RadarGateConfig, RadarTrackGate
from mjdrive.estimation.sensor_screen import ScreenConfig, SensorScreen
from mjdrive.vehicle.bus import LanePreview, RadarSample, SensorSample
from mjdrive.vehicle.faults import FaultInjector, parse_faults

LOG = logging.getLogger(__name__)
EPISODE_GAP_S = 1.0  # a detection not seen for this long is announced again
TYRE_HALF_WIDTH_M = 0.1225  # the sedan's 245/45 R18 tyres (models/sedan/README.md)


def lane_margin_m(*, lane_width_m: float, params) -> float:
    """How far the car's centre may move from the lane centre before a tyre's outer edge
    reaches a lane marking (the wider axle's track)."""
    track = max(params.chassis.track_front_m, params.chassis.track_rear_m)
    return 0.5 * lane_width_m - 0.5 * track - TYRE_HALF_WIDTH_M


class FaultRuntime:
    """Faults in, detections out; one per run. `lane_margin_m` is recorded for the metrics."""

    def __init__(
        self, scenario: dict[str, Any], *, rng: np.random.Generator, lane_margin_m: float
    ) -> None:
        self.lane_margin_m = lane_margin_m
        faults = parse_faults(scenario["sensors"]["faults"])
        tracked_at_start = scenario["sensors"]["radar_tracked_at_start"]
        first_radar_s = 1.0 / scenario["rates"]["radar_hz"]
        for i, fault in enumerate(faults):
            if fault.start_s >= scenario["duration_s"]:
                LOG.warning(
                    "sensors.faults[%d] (%s) starts at %g s, after the run's end (%g s): it "
                    "never acts", i, fault.label, fault.start_s, scenario["duration_s"],
                )  # fmt: skip
            if tracked_at_start and fault.kind == "radar_ghost" and fault.start_s < first_radar_s:
                LOG.warning(
                    "sensors.faults[%d] (%s) is active in the first radar sample, whose tracks "
                    "sensors.radar_tracked_at_start = true takes as confirmed: a ghost there is "
                    "believed. Start it at >= %g s or set the key to false",
                    i, fault.label, first_radar_s,
                )  # fmt: skip
        self.injector = FaultInjector(faults, rng=rng) if faults else None
        self.screen = SensorScreen(ScreenConfig(rate_hz=scenario["rates"]["sensor_hz"]))
        self.radar_gate = RadarTrackGate(RadarGateConfig(tracked_at_start=tracked_at_start))
        self._screened: dict[str, None] = {}  # flags since the last recorded row
        self._rejected = 0
        self._active: set[str] = set()
        self._announced: dict[str, float] = {}  # detection text -> last time it was seen

    def sample(self, sample: SensorSample) -> SensorSample:
        """The published bus sample (faults applied), screened as the stack sees it."""
        if self.injector is not None:
            sample = self.injector.sample(sample)
        screened = self.screen.screen(sample)
        if self.screen.flags:  # the usual sample has none
            self._screened.update(dict.fromkeys(self.screen.flags))
        return screened

    def preview(self, preview: LanePreview) -> LanePreview:
        return self.injector.preview(preview) if self.injector is not None else preview

    def radar(self, radar: RadarSample) -> tuple[RadarSample, RadarSample]:
        """(what the radar published, what the stack acts on after track confirmation)."""
        if self.injector is not None:
            radar = self.injector.radar(radar)
        gated = self.radar_gate.step(radar)
        self._rejected += len(self.radar_gate.rejected)
        return radar, gated

    def record(self, trace, time_s: float, *, estimate, details: dict[str, float]) -> None:
        """One recorded row; `details` are the controllers' (lateral and longitudinal)."""
        trace.scalar("faults/lane_margin_m", self.lane_margin_m)
        if self.injector is not None:
            self.injector.record(trace, time_s)
            active = {f.label for f in self.injector.active(time_s)}
            for label in sorted(active - self._active):
                trace.event(time_s, f"fault start: {label}")
            for label in sorted(self._active - active):
                trace.event(time_s, f"fault end: {label}")
            self._active = active
        gated = getattr(estimate, "gated", ()) or ()
        lane_lost = _flag(details, "lane_lost")
        coasting = _flag(details, "acc_coasting")
        detected = {
            *self._screened,
            *(f"{name} gated by the dual UKF" for name in gated),
            *(["radar track withheld (unconfirmed)"] if self._rejected else []),
            *(["radar front track missing: ACC coasting"] if coasting else []),
            *(["lane lost: lane keeper holding"] if lane_lost else []),
        }
        for text in sorted(detected):  # announced once per episode (not seen for 1 s before)
            if time_s - self._announced.get(text, -math.inf) > EPISODE_GAP_S:
                trace.event(time_s, f"detected: {text}")
            self._announced[text] = time_s
        trace.scalars(
            _DETECT_CHANNELS,
            (len(self._screened), len(gated), self._rejected, coasting, lane_lost, bool(detected)),
        )
        self._screened, self._rejected = {}, 0


_DETECT_CHANNELS = tuple(
    f"detect/{name}"
    for name in ("screen", "ukf_gated", "radar_rejected", "radar_coasting", "lane_lost", "any")
)


def _flag(details: dict[str, float], key: str) -> float:
    value = float(details.get(key, 0.0))
    return value if math.isfinite(value) else 0.0
