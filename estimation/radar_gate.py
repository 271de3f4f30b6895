"""Radar track confirmation: a new track is believed only after it persists (M-of-N rule).

Sees only `vehicle.bus.RadarSample`. A forward radar's ghost targets (multipath, a bridge or a
guard-rail reflection) are short-lived: they appear for a sample or two under a fresh track id.
A production ACC therefore acts on a track only once it has been reported in `confirm_samples`
consecutive radar samples; a confirmed track stays confirmed while it is seen at least every
`forget_s` (its own dropouts are coasted downstream). An unconfirmed track is withheld (the
sample's slot becomes None, as a dropout: the ACC coasts the last confirmed front track and the
lead UKF predicts without an update) and `rejected` says so, for the recording.

A run that starts mid-drive (the ego already following at speed, as every ACC scenario and
trace window does) has a tracker with a history: with `tracked_at_start` the tracks of the
first sample are taken as confirmed. Without it, each run would open with the ACC blind to a car
it has been following for minutes (the first `confirm_samples - 1` samples withheld).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from mjdrive.vehicle.bus import RadarSample, RadarTrack


@dataclass(frozen=True, slots=True)
class RadarGateConfig:
    confirm_samples: int = 3
    forget_s: float = 1.0
    tracked_at_start: bool = False  # the first sample's tracks have a history (mid-drive start)

    def __post_init__(self) -> None:
        if self.confirm_samples < 1 or not self.forget_s > 0.0:
            raise ValueError("RadarGateConfig: confirm_samples must be >= 1 and forget_s > 0")


class RadarTrackGate:
    """Call `step(sample)` with every radar sample; returns it with unconfirmed tracks removed."""

    def __init__(self, config: RadarGateConfig | None = None) -> None:
        self.config = config or RadarGateConfig()
        self._streak: dict[int, int] = {}  # track id -> consecutive samples seen
        self._seen_s: dict[int, float] = {}  # confirmed track id -> last time seen
        self.rejected: tuple[int, ...] = ()
        self._first = True

    def _confirmed(self, track: RadarTrack | None, time_s: float) -> bool:
        if track is None:
            return True
        tid = track.track_id
        last = self._seen_s.get(tid)
        if last is not None and time_s - last <= self.config.forget_s:
            self._seen_s[tid] = time_s
            return True
        if self._streak.get(tid, 0) >= self.config.confirm_samples:
            self._seen_s[tid] = time_s
            return True
        return False

    def step(self, sample: RadarSample) -> RadarSample:
        ids = {t.track_id for t in (sample.front, sample.front_of_front) if t is not None}
        self._streak = {tid: self._streak.get(tid, 0) + 1 for tid in ids}
        if self._first and self.config.tracked_at_start:
            self._streak = dict.fromkeys(ids, self.config.confirm_samples)
        self._first = False
        t = sample.time_s
        self._seen_s = {k: v for k, v in self._seen_s.items() if t - v <= self.config.forget_s}
        keep_front = self._confirmed(sample.front, t)
        keep_ff = self._confirmed(sample.front_of_front, t)
        self.rejected = tuple(
            track.track_id
            for track, keep in ((sample.front, keep_front), (sample.front_of_front, keep_ff))
            if track is not None and not keep
        )
        if not self.rejected:
            return sample
        return dataclasses.replace(
            sample,
            front=sample.front if keep_front else None,
            front_of_front=sample.front_of_front if keep_ff else None,
        )
