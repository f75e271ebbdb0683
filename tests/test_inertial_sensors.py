"""Sensor models and the scripted drive: consistent truth, the right noise, rates and outages."""

from __future__ import annotations

import numpy as np
import pytest

from fsai.estimation.navsat import NavSatConfig, NavSatTransform
from fsai.sim import inertial_sensors as sensors
from fsai.sim.scripted_drive import ScriptedDrive, Segment

DATUM = (52.0786, -1.0169, 150.0)


def test_scripted_drive_is_kinematically_consistent():
    script = [Segment(2.0), Segment(5.0, accel_mps2=2.0), Segment(10.0, curvature_1pm=0.05),
              Segment(6.0, accel_mps2=-3.0)]  # fmt: skip
    drive = ScriptedDrive(script)
    s = drive.state(np.arange(0.0, drive.duration_s, 0.01))
    assert s.vx[s.t < 2.0].max() == 0.0
    assert s.vx.max() == pytest.approx(10.0, abs=0.01)
    assert s.vx[-1] == 0.0 and s.vx.min() >= 0.0  # braking ends at rest
    dx, dy = np.gradient(s.x, 0.01), np.gradient(s.y, 0.01)
    np.testing.assert_allclose(np.hypot(dx, dy)[5:-5], s.vx[5:-5], atol=0.05)
    np.testing.assert_allclose(s.yaw_rate, s.vx * np.tan(s.steering_rad) / 1.53, atol=1e-9)
    np.testing.assert_allclose(s.ay, s.vx * s.yaw_rate)
    with pytest.raises(ValueError, match="t must lie"):
        drive.state(100.0)


def test_imu_measures_specific_force_and_bias():
    drive = ScriptedDrive([Segment(20.0)])
    truth = drive.state(sensors.sample_times(20.0, 100.0))
    imu = sensors.imu_measure(truth, sensors.ImuModel(), np.random.default_rng(0))
    assert len(imu["stamp"]) == 2001
    np.testing.assert_allclose(imu["accel"].mean(axis=0), [0.05, -0.03, 9.80665], atol=0.005)
    assert imu["accel"][:, 0].std() == pytest.approx(0.05, rel=0.1)
    assert imu["gyro"][:, 2].mean() == pytest.approx(0.003, abs=0.0005)


def test_imu_sees_the_lever_arm_in_a_steady_curve():
    drive = ScriptedDrive(
        [Segment(4.0, accel_mps2=2.5), Segment(20.0, curvature_1pm=0.1, ramp_s=2)]
    )
    truth = drive.state(np.arange(10.0, 20.0, 0.01))
    model = sensors.ImuModel(accel_sigma_mps2=0.0, gyro_sigma_rad_s=0.0, accel_bias_mps2=(0, 0, 0),
                             gyro_bias_rad_s=(0, 0, 0), gyro_bias_walk_rad_s_rts=0.0)  # fmt: skip
    imu = sensors.imu_measure(truth, model, np.random.default_rng(0))
    r = 10.0 * 0.1
    np.testing.assert_allclose(imu["accel"][:, 0], -(r**2) * 0.6, atol=1e-6)
    np.testing.assert_allclose(imu["accel"][:, 1], 10.0 * r, atol=1e-6)
    np.testing.assert_allclose(imu["gyro"][:, 2], r, atol=1e-9)


@pytest.mark.parametrize(
    "preset, sigma", [(sensors.GnssModel.rtk, 0.02), (sensors.GnssModel.standard, 1.5)]
)
def test_gnss_presets_noise_and_outage(preset, sigma: float):
    drive = ScriptedDrive([Segment(60.0)], x0=3.0, y0=4.0)
    model = preset()
    model.outages = [(10.0, 15.0)]
    gnss = sensors.gnss_measure(drive.state(sensors.sample_times(60.0, 10.0)), model, DATUM,
                                np.random.default_rng(1))  # fmt: skip
    nav = NavSatTransform(NavSatConfig(datum_from_first_fix=False))
    east, north, _ = nav.enu(gnss["latitude_deg"], gnss["longitude_deg"], gnss["altitude_m"])
    assert np.std(east - 3.4) == pytest.approx(sigma, rel=0.15)
    assert np.mean(north) == pytest.approx(4.0, abs=3 * sigma / np.sqrt(600))
    assert (~gnss["fix"]).sum() == 50
    np.testing.assert_allclose(gnss["arrival"] - gnss["stamp"], 0.05)


def test_wheels_are_integer_rpm_and_steering_is_quantised():
    drive = ScriptedDrive([Segment(4.0, accel_mps2=2.5), Segment(10.0, curvature_1pm=0.05)])
    truth = drive.state(sensors.sample_times(14.0, 50.0))
    model = sensors.WheelModel(dropout_probability=0.1)
    wheels = sensors.wheel_measure(truth, model, np.random.default_rng(2))
    assert 0.8 * 701 < len(wheels["stamp"]) < 0.98 * 701
    np.testing.assert_array_equal(wheels["rpm"], np.round(wheels["rpm"]))
    steady = wheels["stamp"] > 8.0
    rear = wheels["rpm"][steady][:, 2:].mean(axis=0) * 2 * np.pi / 60 * 0.254
    np.testing.assert_allclose(rear, [10 * (1 - 0.05 * 0.6), 10 * (1 + 0.05 * 0.6)], rtol=0.01)
    steps = np.degrees(wheels["steering_rad"]) / 0.1
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
