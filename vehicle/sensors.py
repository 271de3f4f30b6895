"""Sensor realism: ideal plant signals -> the noisy, biased, quantised, delayed bus sample.

MuJoCo's sensor `noise` attribute is metadata only (MuJoCo does not add it), so the plant
collects exact signals into `IdealSignals` at the bus rate and `SensorSuite.sample` turns them
into a `vehicle.bus.SensorSample`, per channel in this order:

    delayed ideal (ring buffer, whole sensor periods) + bias + N(0, noise_std^2)
    -> quantised to the CAN resolution -> lost with probability dropout (NaN; gear -1).

Each channel has its own random stream (a child of the given generator, spawned in the fixed
order of `CHANNELS`, drawn in blocks), and consumes the same number of variates every sample
whatever its configuration, so changing one channel's noise never changes another channel's
sequence, and a seed reproduces a run exactly. Vector channels (the four wheel speeds, one ABS
message) share one configuration and one dropout draw; each wheel gets its own noise. Before a
delay's worth of samples exists, the oldest sample is repeated (the bus holds its first value).
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mjdrive.vehicle import sensor_native
from mjdrive.vehicle.bus import SensorSample
from mjdrive.vehicle.sensor_config import CHANNELS, ChannelConfig, SensorConfig

__all__ = ["CHANNELS", "ChannelConfig", "IdealSignals", "SensorConfig", "SensorSuite"]

_PERIOD_TOLERANCE = 0.1  # a call may deviate from the sensor period by 10 %


@dataclass(frozen=True, slots=True)
class IdealSignals:
    """Exact plant signals at one bus instant, in `SensorSample`'s units and axes."""

    time_s: float
    specific_force_mps2: np.ndarray
    yaw_rate_radps: float
    roll_rate_radps: float
    wheel_speed_mps: np.ndarray
    steering_wheel_angle_rad: float
    engine_speed_radps: float
    turbine_speed_radps: float
    engine_torque_nm: float
    brake_pressure_bar: float
    gear: int

    def __post_init__(self) -> None:
        if np.shape(self.specific_force_mps2) != (3,):
            raise ValueError("IdealSignals.specific_force_mps2 must have shape (3,)")
        if np.shape(self.wheel_speed_mps) != (4,):
            raise ValueError("IdealSignals.wheel_speed_mps must have shape (4,) in WHEEL_ORDER")


# The bus as one vector per sample: column -> (channel, IdealSignals field, index or None).
_COLUMNS: tuple[tuple[str, str, int | None], ...] = (
    ("ax", "specific_force_mps2", 0),
    ("ay", "specific_force_mps2", 1),
    ("az", "specific_force_mps2", 2),
    ("yaw_rate", "yaw_rate_radps", None),
    ("roll_rate", "roll_rate_radps", None),
    ("steering_wheel_angle", "steering_wheel_angle_rad", None),
    ("engine_speed", "engine_speed_radps", None),
    ("turbine_speed", "turbine_speed_radps", None),
    ("engine_torque", "engine_torque_nm", None),
    ("brake_pressure", "brake_pressure_bar", None),
    *(("wheel_speed", "wheel_speed_mps", i) for i in range(4)),
    ("gear", "gear", None),
)
BUS_COLUMNS = _COLUMNS  # public name (the compiled plant reader writes rows in this order)
_WHEELS = slice(10, 14)
_GEAR = 14
_BLOCK = 256  # samples of random variates drawn at once per channel


class SensorSuite:
    """Stateful bus model: call `sample` once per sensor period with that instant's ideals.

    All channels are corrupted in one vectorised pass over the 15 bus values; each channel's
    variates still come from its own stream, drawn in blocks of `_BLOCK` samples in the order
    a per-channel loop would draw them, so a seed gives the same bus as before the
    vectorisation (tests/test_sensors.py)."""

    def __init__(self, *, config: SensorConfig, rng: np.random.Generator) -> None:
        if not isinstance(config, SensorConfig):
            raise TypeError(f"SensorSuite: config must be a SensorConfig, got {type(config)}")
        self.config = config
        self.period_s = 1.0 / config.rate_hz
        self._rngs = dict(zip(CHANNELS, rng.spawn(len(CHANNELS)), strict=True))
        channels = [getattr(config, name) for name, _, _ in _COLUMNS]
        corrupted = np.array([name != "gear" for name, _, _ in _COLUMNS])
        self._bias = np.array([c.bias for c in channels]) * corrupted
        self._std = np.array([c.noise_std for c in channels]) * corrupted
        quantum = np.array([c.quantum for c in channels]) * corrupted
        self._quantised = quantum > 0.0
        self._quantum = np.where(self._quantised, quantum, 1.0)
        self._dropout = np.array([c.dropout_probability for c in channels])
        self._delay = np.array(
            [config.delay_samples(name) for name, _, _ in _COLUMNS], dtype=np.intp
        )
        self._length = int(self._delay.max()) + 1
        self._history = np.zeros((self._length, len(_COLUMNS)))
        self._columns = np.arange(len(_COLUMNS))
        # history rows of every channel's delayed value once the ring is full, by head row
        heads = np.arange(self._length)[:, None]
        self._full_rows = np.ascontiguousarray((heads - self._delay) % self._length, dtype=np.intp)
        self._last_time_s: float | None = None
        self._tolerance_s = _PERIOD_TOLERANCE * self.period_s
        lib = sensor_native.library()  # compiled arithmetic and ring, else numpy
        self._corrupt = None if lib is None else lib.bus_sample
        self._out = np.empty(len(_COLUMNS))
        self._rows_scratch = np.zeros(len(_COLUMNS), dtype=np.intp)
        self.bus_args = sensor_native.BusArgs(
            hist=self._history.ctypes.data,
            bias=self._bias.ctypes.data,
            quantum=self._quantum.ctypes.data,
            quantised=self._quantised.ctypes.data,
            out=self._out.ctypes.data,
            n=len(_COLUMNS),
            full_rows=self._full_rows.ctypes.data,
            delay=self._delay.ctypes.data,
            scratch=self._rows_scratch.ctypes.data,
            length=self._length,
        )  # the compiled sample's buffers, ring state and per-sample rows (`bus_advance`)
        self._bus_pointer = ctypes.byref(self.bus_args)
        self._advance_c = None if lib is None else lib.bus_advance
        # the ring (head: row of the latest sample, count: samples held, at most `_length`;
        # i: row in the variate block): in `bus_args` when compiled, else in Python
        self._ring = self.bus_args if lib is not None else _Ring()
        self._ring.head, self._ring.count, self._ring.i = -1, 0, _BLOCK

    def reset(self) -> None:
        """Forget the delay history (the random streams continue)."""
        self._ring.count, self._ring.head, self._last_time_s = 0, -1, None

    def _refill(self) -> None:
        """The next `_BLOCK` samples' variates, per channel in `CHANNELS` order: its normals
        (4 for the wheel speeds, 1 otherwise), then its uniforms (the dropout draws)."""
        normals = np.empty((_BLOCK, len(_COLUMNS)))
        uniforms = np.empty((_BLOCK, len(_COLUMNS)))
        for name, rng in self._rngs.items():
            size = 4 if name == "wheel_speed" else 1
            block, u = rng.standard_normal((_BLOCK, size)), rng.random(_BLOCK)
            columns = [j for j, (channel, _, _) in enumerate(_COLUMNS) if channel == name]
            normals[:, columns] = block
            uniforms[:, columns] = u[:, None]
        self._noise = self._std * normals  # N(0, std^2) per sample, elementwise as before
        self._lost = uniforms < self._dropout
        self._any_lost = self._lost.any(axis=1)
        self._gear_lost = self._lost[:, _GEAR].tolist()  # per sample, as Python bools
        self._ring.i = 0
        if self._advance_c is not None:
            self.bus_args.noise0 = self._noise.ctypes.data
            self.bus_args.lost0 = self._lost.ctypes.data

    def _store(self, ideal: IdealSignals) -> None:
        """Write the ideal values into the ring's head row (moved by `_advance`)."""
        row = self._history[self._ring.head]
        row[0:3] = ideal.specific_force_mps2
        row[3:10] = (
            ideal.yaw_rate_radps,
            ideal.roll_rate_radps,
            ideal.steering_wheel_angle_rad,
            ideal.engine_speed_radps,
            ideal.turbine_speed_radps,
            ideal.engine_torque_nm,
            ideal.brake_pressure_bar,
        )
        row[_WHEELS] = ideal.wheel_speed_mps
        row[_GEAR] = ideal.gear

    def _rows(self) -> np.ndarray:
        """History row of each bus value's delayed sample."""
        r = self._ring
        if r.count == self._length:
            return self._full_rows[r.head]
        # before a delay's worth of samples exists, the oldest one is repeated
        return (r.head - np.minimum(self._delay, r.count - 1)) % self._length

    def _corrupted(self, i: int) -> tuple[np.ndarray, int]:
        """The bus values of sample `i` of the block, and the gear (numpy reference)."""
        raw = self._history[self._rows(), self._columns]
        out = raw + self._bias + self._noise[i]
        out = np.where(self._quantised, np.round(out / self._quantum) * self._quantum, out)
        lost = self._lost[i]
        if self._any_lost[i]:
            out[lost] = np.nan
        return out, -1 if lost[_GEAR] else int(raw[_GEAR])

    def _corrupted_compiled(self, i: int) -> tuple[np.ndarray, int]:
        """`_corrupted` in C (`vehicle.sensor_native`, on the rows `bus_advance` set): the
        same numbers."""
        self._corrupt(self._bus_pointer)
        buf = self._out
        gear = -1 if self._lost[i, _GEAR] else int(buf[_GEAR])
        return buf, gear

    def _check_period(self, time_s: float) -> None:
        """Refuse a sample that is not one sensor period after the previous one."""
        last = self._last_time_s
        if last is not None and abs(time_s - last - self.period_s) > self._tolerance_s:
            raise ValueError(
                f"SensorSuite.sample: called {time_s - last:.6g} s after the previous sample; "
                f"it must be called once per sensor period ({self.period_s:g} s, "
                f"rate_hz = {self.config.rate_hz:g})"
            )
        self._last_time_s = time_s

    def _advance(self, time_s: float) -> int:
        """Check the sampling period, refill the variates when due, move the ring head (in C
        when compiled: `bus_advance`, which also points `bus_args` at the sample's rows);
        returns this sample's row in the block."""
        self._check_period(time_s)
        r = self._ring
        if r.i == _BLOCK:
            self._refill()
        if self._advance_c is not None:
            self._advance_c(self._bus_pointer)
            return r.i - 1
        r.head = (r.head + 1) % self._length
        r.count = min(r.count + 1, self._length)
        i = r.i
        r.i += 1
        return i

    def sample(self, ideal: IdealSignals) -> SensorSample:
        """The bus sample published at `ideal.time_s`: per channel, delayed ideal + bias +
        N(0, noise_std^2), quantised, then lost with its dropout probability."""
        i = self._advance(ideal.time_s)
        self._store(ideal)
        if self._corrupt is not None:
            out, gear = self._corrupted_compiled(i)
        else:
            out, gear = self._corrupted(i)
        return _publish(ideal.time_s, out, gear)

    def sample_filled(self, time_s: float, fill: Callable[[], None]) -> SensorSample:
        """`sample` for a compiled reader that stores the ideal values itself: `fill()` must
        run `bus_advance` on `bus_args`, write the ideal values into history row
        `bus_args.head` (the `_COLUMNS` order, as `_store`) and run `bus_sample`
        (`vehicle.readout_native.plant_sense` does all three). Only with the compiled bus
        (`compiled` is True)."""
        self._check_period(time_s)
        i = self.bus_args.i  # the block row `bus_advance` takes
        if i == _BLOCK:
            self._refill()
            i = 0
        fill()
        return _publish(time_s, self._out, -1 if self._gear_lost[i] else None)

    @property
    def compiled(self) -> bool:
        """True when the bus arithmetic runs in C (`vehicle.sensor_native`)."""
        return self._corrupt is not None


class _Ring:
    """The ring state of a suite without the compiled bus (the fields of `BusArgs`'s)."""

    __slots__ = ("head", "count", "i")


# SensorSample's fields in their order: `_publish` passes them positionally (a keyword call
# of the 11-field frozen dataclass costs about twice as much; tests/test_plant_truth_native.py
# checks the order against the dataclass).
SAMPLE_FIELDS = (
    "time_s",
    "specific_force_mps2",
    "yaw_rate_radps",
    "roll_rate_radps",
    "wheel_speed_mps",
    "steering_wheel_angle_rad",
    "engine_speed_radps",
    "turbine_speed_radps",
    "engine_torque_nm",
    "brake_pressure_bar",
    "gear",
)


def _publish(time_s: float, out: np.ndarray, gear: int | None) -> SensorSample:
    """The `SensorSample` of the corrupted bus values `out` (in `_COLUMNS` order); `gear`
    None: the gear column's value."""
    v = out.tolist()
    fresh = out.copy()  # the sample's own arrays: two views of one copy
    if gear is None:
        gear = int(v[_GEAR])
    return SensorSample(
        float(time_s), fresh[0:3], v[3], v[4], fresh[_WHEELS], v[5], v[6], v[7], v[8], v[9], gear
    )
