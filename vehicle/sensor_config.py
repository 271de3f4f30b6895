"""Sensor-bus channel configurations: noise, bias, quantisation, delay and dropouts.

`SensorConfig.default()` holds production-car values. Where a value is a CAN signal's
resolution it is taken from the Hyundai/Kia bus definition (commaai/opendbc,
`hyundai_kia_generic.dbc`: ESP12 accelerations 0.01 m/s^2 and yaw rate 0.01 deg/s, WHL_SPD11
wheel speeds 0.03125 km/h, SAS11 steering angle 0.1 deg, EMS engine speed 0.25 rpm, TQI engine
torque 0.390625 % of maximum, cylinder pressure 0.1 bar), the thesis car's own family. Noise and
bias are typical of production ESC inertial-sensor clusters and ABS/engine signals (see
docs/powertrain.md, "Sensor defaults", for the reasoning per channel). Dropouts default to 0: a
healthy CAN bus practically never loses a frame; raise them with `with_overrides` to study
robustness.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

DEG = math.pi / 180.0
RPM = math.pi / 30.0
KPH = 1.0 / 3.6

# Channel name -> SensorSample field (vector channels share one ChannelConfig).
CHANNELS: tuple[str, ...] = (
    "ax",
    "ay",
    "az",
    "yaw_rate",
    "roll_rate",
    "wheel_speed",
    "steering_wheel_angle",
    "engine_speed",
    "turbine_speed",
    "engine_torque",
    "brake_pressure",
    "gear",
)


@dataclass(frozen=True, slots=True)
class ChannelConfig:
    """One channel: additive white Gaussian noise (std), constant bias, quantisation step
    (0 = none), transport delay (a whole number of sensor periods) and the probability that a
    sample is lost (published as NaN, or -1 for the gear)."""

    noise_std: float = 0.0
    bias: float = 0.0
    quantum: float = 0.0
    delay_s: float = 0.0
    dropout_probability: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"ChannelConfig.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"ChannelConfig.{f.name} must be finite, got {value!r}")
        for name in ("noise_std", "quantum", "delay_s"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"ChannelConfig.{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.dropout_probability <= 1.0:
            raise ValueError(
                f"ChannelConfig.dropout_probability must lie in [0, 1], "
                f"got {self.dropout_probability}"
            )


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """The whole bus: a sample rate and one `ChannelConfig` per channel (`CHANNELS`)."""

    rate_hz: float = 100.0
    ax: ChannelConfig = ChannelConfig()
    ay: ChannelConfig = ChannelConfig()
    az: ChannelConfig = ChannelConfig()
    yaw_rate: ChannelConfig = ChannelConfig()
    roll_rate: ChannelConfig = ChannelConfig()
    wheel_speed: ChannelConfig = ChannelConfig()
    steering_wheel_angle: ChannelConfig = ChannelConfig()
    engine_speed: ChannelConfig = ChannelConfig()
    turbine_speed: ChannelConfig = ChannelConfig()
    engine_torque: ChannelConfig = ChannelConfig()
    brake_pressure: ChannelConfig = ChannelConfig()
    gear: ChannelConfig = ChannelConfig()

    def __post_init__(self) -> None:
        if not (isinstance(self.rate_hz, int | float) and math.isfinite(self.rate_hz)):
            raise ValueError(f"SensorConfig.rate_hz must be a finite number, got {self.rate_hz!r}")
        if self.rate_hz <= 0.0:
            raise ValueError(f"SensorConfig.rate_hz must be > 0, got {self.rate_hz}")
        for name in CHANNELS:
            channel = getattr(self, name)
            if not isinstance(channel, ChannelConfig):
                raise ValueError(f"SensorConfig.{name} must be a ChannelConfig, got {channel!r}")
            periods = channel.delay_s * self.rate_hz
            if abs(periods - round(periods)) > 1e-6:
                raise ValueError(
                    f"SensorConfig.{name}.delay_s = {channel.delay_s} s is not a whole number "
                    f"of sensor periods (1/{self.rate_hz} s); use a multiple of "
                    f"{1.0 / self.rate_hz:g} s"
                )
        g = self.gear
        if g.noise_std or g.bias or g.quantum:
            raise ValueError(
                "SensorConfig.gear is discrete: only delay_s and dropout_probability apply "
                "(noise_std, bias and quantum must be 0)"
            )

    def delay_samples(self, channel: str) -> int:
        """A channel's delay in sensor periods."""
        return round(getattr(self, channel).delay_s * self.rate_hz)

    @classmethod
    def noiseless(cls) -> SensorConfig:
        """Ideal signals at 100 Hz: no noise, bias, quantisation, delay or dropouts."""
        return cls()

    @classmethod
    def default(cls) -> SensorConfig:
        """Production-car values (module docstring and docs/powertrain.md give sources)."""
        imu = dict(noise_std=0.03, quantum=0.01, delay_s=0.01)
        gyro = dict(noise_std=0.1 * DEG, quantum=0.01 * DEG, delay_s=0.01)
        return cls(
            rate_hz=100.0,
            ax=ChannelConfig(bias=0.05, **imu),
            ay=ChannelConfig(bias=-0.04, **imu),
            az=ChannelConfig(bias=0.03, **imu),
            yaw_rate=ChannelConfig(bias=0.2 * DEG, **gyro),
            roll_rate=ChannelConfig(bias=-0.3 * DEG, **gyro),
            wheel_speed=ChannelConfig(noise_std=0.02, quantum=0.03125 * KPH, delay_s=0.02),
            steering_wheel_angle=ChannelConfig(
                noise_std=0.05 * DEG, bias=0.3 * DEG, quantum=0.1 * DEG, delay_s=0.01
            ),
            engine_speed=ChannelConfig(noise_std=5.0 * RPM, quantum=0.25 * RPM, delay_s=0.01),
            turbine_speed=ChannelConfig(noise_std=5.0 * RPM, quantum=1.0 * RPM, delay_s=0.01),
            engine_torque=ChannelConfig(noise_std=2.0, quantum=343.0 * 0.00390625, delay_s=0.02),
            brake_pressure=ChannelConfig(noise_std=0.1, quantum=0.1, delay_s=0.01),
            gear=ChannelConfig(delay_s=0.01),
        )

    def scaled_noise(self, factor: float) -> SensorConfig:
        """A copy with every channel's noise_std multiplied by `factor` (bias, quantisation,
        delay and dropouts unchanged), for noise sweeps."""
        if not (math.isfinite(factor) and factor >= 0.0):
            raise ValueError(f"scaled_noise: factor must be finite and >= 0, got {factor!r}")
        changes = {
            name: dataclasses.replace(
                getattr(self, name), noise_std=getattr(self, name).noise_std * factor
            )
            for name in CHANNELS
            if name != "gear"
        }
        return dataclasses.replace(self, **changes)

    def with_overrides(self, mapping: Mapping[str, float]) -> SensorConfig:
        """A copy with dotted-key overrides: `{"ax.bias": 0.1, "rate_hz": 50.0}`."""
        channel_fields = [f.name for f in fields(ChannelConfig)]
        known = ["rate_hz", *(f"{c}.{f}" for c in CHANNELS for f in channel_fields)]
        top: dict[str, float] = {}
        per_channel: dict[str, dict[str, float]] = {}
        for key, value in mapping.items():
            channel, _, name = str(key).partition(".")
            if key == "rate_hz":
                top["rate_hz"] = value
            elif channel in CHANNELS and name in channel_fields:
                per_channel.setdefault(channel, {})[name] = value
            else:
                hint = difflib.get_close_matches(str(key), known, n=1)
                suggestion = f"; did you mean '{hint[0]}'?" if hint else ""
                raise ValueError(
                    f"SensorConfig override: unknown key '{key}'{suggestion} "
                    f"(keys are 'rate_hz' or '<channel>.<field>', channels: "
                    f"{', '.join(CHANNELS)}; fields: {', '.join(channel_fields)})"
                )
        changes: dict[str, object] = dict(top)
        for channel, values in per_channel.items():
            changes[channel] = dataclasses.replace(getattr(self, channel), **values)
        return dataclasses.replace(self, **changes)
