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

from collections import deque
from dataclasses import dataclass

import numpy as np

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


# channel -> (IdealSignals field, vector index or None for a scalar / whole vector)
_SCALAR_SOURCES: dict[str, tuple[str, int | None]] = {
    "ax": ("specific_force_mps2", 0),
    "ay": ("specific_force_mps2", 1),
    "az": ("specific_force_mps2", 2),
    "yaw_rate": ("yaw_rate_radps", None),
    "roll_rate": ("roll_rate_radps", None),
    "steering_wheel_angle": ("steering_wheel_angle_rad", None),
    "engine_speed": ("engine_speed_radps", None),
    "turbine_speed": ("turbine_speed_radps", None),
    "engine_torque": ("engine_torque_nm", None),
    "brake_pressure": ("brake_pressure_bar", None),
}


_BLOCK = 256  # samples of random variates drawn at once per channel


def _corrupt(value: float, bias: float, std: float, quantum: float, noise: float) -> float:
    out = value + bias + std * noise
    return round(out / quantum) * quantum if quantum > 0.0 else out


class _Stream:
    """A channel's random stream, drawn in blocks: per sample `size` normals and one uniform.

    Consumption per sample is fixed whatever the configuration, so the stream (and every
    other channel's) is the same whatever this channel's noise or dropout setting."""

    __slots__ = ("_rng", "_size", "_normals", "_uniforms", "_i")

    def __init__(self, rng: np.random.Generator, size: int) -> None:
        self._rng, self._size, self._i = rng, size, _BLOCK

    def next(self) -> tuple[list[float], float]:
        if self._i == _BLOCK:
            self._normals = self._rng.standard_normal((_BLOCK, self._size)).tolist()
            self._uniforms = self._rng.random(_BLOCK).tolist()
            self._i = 0
        i = self._i
        self._i += 1
        return self._normals[i], self._uniforms[i]


class SensorSuite:
    """Stateful bus model: call `sample` once per sensor period with that instant's ideals."""

    def __init__(self, *, config: SensorConfig, rng: np.random.Generator) -> None:
        if not isinstance(config, SensorConfig):
            raise TypeError(f"SensorSuite: config must be a SensorConfig, got {type(config)}")
        self.config = config
        self.period_s = 1.0 / config.rate_hz
        sizes = {"wheel_speed": 4, "gear": 1}
        children = rng.spawn(len(CHANNELS))
        self._streams = {
            name: _Stream(child, sizes.get(name, 1))
            for name, child in zip(CHANNELS, children, strict=True)
        }
        self._delay = {name: config.delay_samples(name) for name in CHANNELS}
        self._history: deque[IdealSignals] = deque(maxlen=max(self._delay.values()) + 1)
        self._scalar_plan = [
            (name, field, index, getattr(config, name))
            for name, (field, index) in _SCALAR_SOURCES.items()
        ]

    def reset(self) -> None:
        """Forget the delay history (the random streams continue)."""
        self._history.clear()

    def _delayed(self, channel: str) -> IdealSignals:
        h = self._history
        return h[max(len(h) - 1 - self._delay[channel], 0)]

    def sample(self, ideal: IdealSignals) -> SensorSample:
        """The bus sample published at `ideal.time_s`."""
        if self._history:
            step = ideal.time_s - self._history[-1].time_s
            if abs(step - self.period_s) > _PERIOD_TOLERANCE * self.period_s:
                raise ValueError(
                    f"SensorSuite.sample: called {step:.6g} s after the previous sample; it "
                    f"must be called once per sensor period ({self.period_s:g} s, "
                    f"rate_hz = {self.config.rate_hz:g})"
                )
        self._history.append(ideal)
        values: dict[str, float] = {}
        nan = float("nan")
        for channel, field, index, c in self._scalar_plan:
            raw = getattr(self._delayed(channel), field)
            raw = float(raw[index]) if index is not None else float(raw)
            noise, u = self._streams[channel].next()
            lost = u < c.dropout_probability
            values[channel] = (
                nan if lost else _corrupt(raw, c.bias, c.noise_std, c.quantum, noise[0])
            )
        c = self.config.wheel_speed
        noise, u = self._streams["wheel_speed"].next()
        raw_wheels = self._delayed("wheel_speed").wheel_speed_mps
        if u < c.dropout_probability:
            wheels = np.full(4, nan)
        else:
            wheels = np.array(
                [
                    _corrupt(float(raw_wheels[i]), c.bias, c.noise_std, c.quantum, noise[i])
                    for i in range(4)
                ]
            )
        _, u = self._streams["gear"].next()
        gear = -1 if u < self.config.gear.dropout_probability else int(self._delayed("gear").gear)
        return SensorSample(
            time_s=float(ideal.time_s),
            specific_force_mps2=np.array((values["ax"], values["ay"], values["az"])),
            yaw_rate_radps=values["yaw_rate"],
            roll_rate_radps=values["roll_rate"],
            wheel_speed_mps=wheels,
            steering_wheel_angle_rad=values["steering_wheel_angle"],
            engine_speed_radps=values["engine_speed"],
            turbine_speed_radps=values["turbine_speed"],
            engine_torque_nm=values["engine_torque"],
            brake_pressure_bar=values["brake_pressure"],
            gear=gear,
        )
