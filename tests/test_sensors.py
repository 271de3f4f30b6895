"""Sensor realism: noise statistics, bias, quantisation, delay, dropouts, seeds and streams."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mjdrive.vehicle.sensors import CHANNELS, ChannelConfig, IdealSignals, SensorConfig, SensorSuite

PERIOD = 0.01


def _ideal(k: int, *, ramp: float = 0.0) -> IdealSignals:
    """A constant operating point plus an optional ramp (value k * ramp on every channel)."""
    x = k * ramp
    return IdealSignals(
        time_s=k * PERIOD,
        specific_force_mps2=np.array([0.3 + x, -0.2 + x, 9.81 + x]),
        yaw_rate_radps=0.05 + x,
        roll_rate_radps=0.01 + x,
        wheel_speed_mps=np.array([20.0, 20.1, 19.9, 20.05]) + x,
        steering_wheel_angle_rad=0.2 + x,
        engine_speed_radps=210.0 + x,
        turbine_speed_radps=208.0 + x,
        engine_torque_nm=80.0 + x,
        brake_pressure_bar=5.0 + x,
        gear=4 + int(x),
    )


def _run(config: SensorConfig, n: int, seed: int = 0, ramp: float = 0.0):
    suite = SensorSuite(config=config, rng=np.random.default_rng(seed))
    return [suite.sample(_ideal(k, ramp=ramp)) for k in range(n)]


def _channel(samples, name: str) -> np.ndarray:
    getters = {
        "ax": lambda s: s.specific_force_mps2[0],
        "ay": lambda s: s.specific_force_mps2[1],
        "az": lambda s: s.specific_force_mps2[2],
        "yaw_rate": lambda s: s.yaw_rate_radps,
        "roll_rate": lambda s: s.roll_rate_radps,
        "wheel_speed": lambda s: s.wheel_speed_mps,
        "steering_wheel_angle": lambda s: s.steering_wheel_angle_rad,
        "engine_speed": lambda s: s.engine_speed_radps,
        "turbine_speed": lambda s: s.turbine_speed_radps,
        "engine_torque": lambda s: s.engine_torque_nm,
        "brake_pressure": lambda s: s.brake_pressure_bar,
        "gear": lambda s: s.gear,
    }
    return np.array([getters[name](s) for s in samples])


def test_noiseless_config_reproduces_the_ideal_signals():
    samples = _run(SensorConfig.noiseless(), 5)
    ideal = _ideal(4)
    s = samples[-1]
    assert np.array_equal(s.specific_force_mps2, ideal.specific_force_mps2)
    assert np.array_equal(s.wheel_speed_mps, ideal.wheel_speed_mps)
    assert s.engine_speed_radps == ideal.engine_speed_radps and s.gear == ideal.gear
    assert s.time_s == ideal.time_s


@pytest.mark.slow
def test_noise_std_and_bias_statistics():
    config = SensorConfig.noiseless().with_overrides(
        {
            "ax.noise_std": 0.05,
            "ax.bias": 0.1,
            "yaw_rate.noise_std": 0.002,
            "wheel_speed.bias": -0.3,
        }
    )
    samples = _run(config, 20000)
    ax = _channel(samples, "ax") - 0.3
    assert ax.std() == pytest.approx(0.05, rel=0.03)
    assert ax.mean() == pytest.approx(0.1, abs=4 * 0.05 / math.sqrt(20000))
    yaw = _channel(samples, "yaw_rate") - 0.05
    assert yaw.std() == pytest.approx(0.002, rel=0.03)
    assert abs(yaw.mean()) < 4 * 0.002 / math.sqrt(20000)
    wheels = _channel(samples, "wheel_speed") - _ideal(0).wheel_speed_mps
    assert np.allclose(wheels, -0.3)  # bias only, no noise configured
    assert np.array_equal(_channel(samples, "ay"), np.full(20000, -0.2))  # untouched channel


def test_quantisation_step():
    config = SensorConfig.noiseless().with_overrides(
        {"wheel_speed.quantum": 0.03125 / 3.6, "wheel_speed.noise_std": 0.05, "ax.quantum": 0.01}
    )
    samples = _run(config, 2000)
    q = 0.03125 / 3.6
    wheels = _channel(samples, "wheel_speed")
    steps = wheels / q
    assert np.allclose(steps, np.round(steps), atol=1e-6)
    assert len(np.unique(np.round(steps))) > 10  # noise spreads over many levels
    assert np.all(np.abs(wheels - _ideal(0).wheel_speed_mps) <= 0.05 * 5 + q / 2)
    assert np.allclose(_channel(samples, "ax"), 0.3)  # 0.3 is on the 0.01 grid


def test_delay_is_a_whole_number_of_samples():
    config = SensorConfig.noiseless().with_overrides(
        {"engine_speed.delay_s": 0.03, "wheel_speed.delay_s": 0.02, "gear.delay_s": 0.05}
    )
    samples = _run(config, 40, ramp=1.0)
    engine = _channel(samples, "engine_speed")
    wheels = _channel(samples, "wheel_speed")[:, 0]
    gears = _channel(samples, "gear")
    for k in range(10, 40):
        assert engine[k] == pytest.approx(210.0 + (k - 3))
        assert wheels[k] == pytest.approx(20.0 + (k - 2))
        assert gears[k] == 4 + (k - 5)
        assert _channel(samples, "ax")[k] == pytest.approx(0.3 + k)  # undelayed channel
    # Before the buffer fills, the oldest sample is held.
    assert engine[0] == engine[1] == engine[2] == engine[3] == pytest.approx(210.0)


def test_delay_that_is_not_a_whole_period_is_refused():
    with pytest.raises(ValueError, match=r"ax\.delay_s.*whole number"):
        SensorConfig.noiseless().with_overrides({"ax.delay_s": 0.015})
    with pytest.raises(ValueError, match="whole number"):
        SensorConfig(rate_hz=100.0, yaw_rate=ChannelConfig(delay_s=0.004))


@pytest.mark.slow
def test_dropout_rate_and_missing_values():
    config = SensorConfig.noiseless().with_overrides(
        {
            "yaw_rate.dropout_probability": 0.2,
            "wheel_speed.dropout_probability": 0.1,
            "gear.dropout_probability": 0.3,
        }
    )
    samples = _run(config, 20000)
    yaw = _channel(samples, "yaw_rate")
    assert np.isnan(yaw).mean() == pytest.approx(0.2, abs=0.012)
    wheels = _channel(samples, "wheel_speed")
    lost = np.isnan(wheels)
    assert np.array_equal(lost.all(axis=1), lost.any(axis=1))  # one ABS message: all or none
    assert lost[:, 0].mean() == pytest.approx(0.1, abs=0.01)
    gears = _channel(samples, "gear")
    assert (gears == -1).mean() == pytest.approx(0.3, abs=0.015)
    assert set(np.unique(gears)) == {-1, 4}
    assert not np.isnan(_channel(samples, "ax")).any()


def test_same_seed_same_samples_other_seed_different():
    config = SensorConfig.default()
    a, b, c = _run(config, 50, seed=11), _run(config, 50, seed=11), _run(config, 50, seed=12)
    for name in CHANNELS:
        assert np.array_equal(_channel(a, name), _channel(b, name), equal_nan=True), name
    assert not np.array_equal(_channel(a, "ax"), _channel(c, "ax"))


def test_channel_streams_are_independent():
    base = SensorConfig.noiseless().with_overrides(
        {"ax.noise_std": 0.05, "ay.noise_std": 0.05, "engine_speed.noise_std": 1.0}
    )
    louder = base.with_overrides({"ax.noise_std": 0.5, "ax.dropout_probability": 0.3})
    one, two = _run(base, 300, seed=5), _run(louder, 300, seed=5)
    for name in ("ay", "engine_speed", "wheel_speed", "yaw_rate"):
        assert np.array_equal(_channel(one, name), _channel(two, name)), name
    # The changed channel's own noise sequence scales; its dropout draw does not shift it.
    ax1, ax2 = _channel(one, "ax") - 0.3, _channel(two, "ax") - 0.3
    kept = ~np.isnan(ax2)
    assert np.allclose(ax2[kept], 10.0 * ax1[kept])
    # And two different channels with equal settings do not share a sequence.
    assert not np.allclose(_channel(one, "ax") - 0.3, _channel(one, "ay") + 0.2)


def test_scaled_noise_scales_only_the_noise():
    default = SensorConfig.default()
    doubled = default.scaled_noise(2.0)
    for name in CHANNELS:
        a, b = getattr(default, name), getattr(doubled, name)
        assert b.noise_std == pytest.approx(2.0 * a.noise_std)
        assert (b.bias, b.quantum, b.delay_s, b.dropout_probability) == (
            a.bias,
            a.quantum,
            a.delay_s,
            a.dropout_probability,
        )
    with pytest.raises(ValueError, match="factor"):
        default.scaled_noise(-1.0)


def test_default_config_is_realistic_and_valid():
    config = SensorConfig.default()
    assert config.rate_hz == 100.0
    assert 0.0 < config.ax.noise_std < 0.2 and config.ax.quantum == pytest.approx(0.01)
    assert config.wheel_speed.quantum == pytest.approx(0.03125 / 3.6)
    assert all(config.delay_samples(name) >= 0 for name in CHANNELS)
    samples = _run(config, 200)
    assert np.isfinite(_channel(samples, "wheel_speed")).all()  # no dropouts by default


def test_override_errors_name_the_key():
    config = SensorConfig.default()
    with pytest.raises(ValueError, match="did you mean 'ax.bias'"):
        config.with_overrides({"ax.bais": 0.1})
    with pytest.raises(ValueError, match="unknown key 'speed.bias'"):
        config.with_overrides({"speed.bias": 0.1})
    with pytest.raises(ValueError, match="noise_std must be >= 0"):
        config.with_overrides({"ay.noise_std": -1.0})
    with pytest.raises(ValueError, match="dropout_probability"):
        config.with_overrides({"ay.dropout_probability": 1.5})
    with pytest.raises(ValueError, match="gear is discrete"):
        config.with_overrides({"gear.noise_std": 0.1})
    with pytest.raises(ValueError, match="rate_hz"):
        config.with_overrides({"rate_hz": 0.0})
    # Halving the rate makes the default 10 ms delays fractional: refused, naming the channel.
    with pytest.raises(ValueError, match=r"delay_s = 0\.01 s is not a whole number"):
        config.with_overrides({"rate_hz": 50.0})
    slow = SensorConfig.noiseless().with_overrides({"rate_hz": 50.0, "ax.delay_s": 0.04})
    assert slow.rate_hz == 50.0 and slow.delay_samples("ax") == 2


def test_sampling_off_the_sensor_period_is_refused():
    suite = SensorSuite(config=SensorConfig.default(), rng=np.random.default_rng(0))
    suite.sample(_ideal(0))
    with pytest.raises(ValueError, match="once per sensor period"):
        suite.sample(_ideal(0))  # same instant again
    with pytest.raises(ValueError, match="shape"):
        dataclasses.replace(_ideal(1), wheel_speed_mps=np.zeros(3))


def test_compiled_bus_arithmetic_gives_the_numpy_samples(monkeypatch):
    """`vehicle.sensor_native` against the numpy path: noise, bias, quantisation, delays and
    dropouts (the gear too), from the first sample (ring not yet full) on."""
    from native_support import require_compiled

    from mjdrive.vehicle import sensor_native

    require_compiled(sensor_native.corrupt_function() is not None, sensor_native.STEM)
    config = SensorConfig.default().with_overrides(
        {
            "yaw_rate.dropout_probability": 0.2,
            "wheel_speed.dropout_probability": 0.1,
            "gear.dropout_probability": 0.3,
            "engine_speed.quantum": 0.5,
            "ax.delay_s": 0.03,
        }
    )
    compiled = _run(config, 700, seed=4, ramp=0.013)
    monkeypatch.setattr(sensor_native.KERNELS, "_lib", None)
    monkeypatch.setattr(sensor_native.KERNELS, "_tried", True)
    reference = _run(config, 700, seed=4, ramp=0.013)
    assert SensorSuite(config=config, rng=np.random.default_rng(0))._corrupt is None
    for a, b in zip(compiled, reference, strict=True):
        for field in dataclasses.fields(a):
            np.testing.assert_array_equal(getattr(a, field.name), getattr(b, field.name))
