"""Sensor models: what the simulator sends each tick, per preset (SPEC 8), seeded.

- `ideal`: truth (HIL_SENSOR, HIL_GPS at 10 Hz, HIL_STATE_QUATERNION, ODOMETRY); the
  paper's assumption 1 and its reproduction. Its GPS is noiseless but 120 ms late, as every
  GPS here and PX4's Gazebo one (an estimator configured for one preset is right for all).
- `mocap`: HIL_SENSOR with PX4's Gazebo IMU noise, and motion-capture ODOMETRY with 1 mm,
  0.1 deg and 1 cm/s (1 sigma) of noise, 10 ms old; nothing else.
- `px4_gazebo`: HIL_SENSOR (IMU noise with Gauss-Markov and turn-on biases, mag, baro) every
  tick and HIL_GPS at 10 Hz, 120 ms old, with the GPS plugin's noise; nothing else.

Every draw comes from one `numpy.random.Generator` seeded per run; with `ideal` none is made,
so ideal flights stay bit-identical to the sensorless simulator's.

Redundant sensors (`imus`, `gpss`, the noisy presets): IMU k (HIL_SENSOR id k, accelerometer
and gyro only: the mag and baro ride on id 0) and GPS receiver k (HIL_GPS id k) have their
own noise, turn-on and drifting biases from their own generator, seeded (seed, 8, k) and
(seed, 9, k); instance 0 draws from the run's generator exactly as a single sensor does, so
a flight with one instance is the flight it always was. An instance's messages follow id
0's in the bundle (HIL_SENSOR 0, 1, 2, then HIL_GPS 0, 1), as the autopilot ticks once the
bundle is read.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ftc_core import frames as fr
from ftc_core.mavlink.codec import mavlink
from ftc_core.mavlink.hil import (ACCEL_BITS, BARO_BITS, GYRO_BITS, MAG_BITS, STATE_STREAMS, due,
                                  state_messages)
from sim_vehicle.sensor_faults import DELAYED, GPS_EXTRA_DELAY_S, SensorFaults

GPS_ID, SENSOR_ID = mavlink.MAVLINK_MSG_ID_HIL_GPS, mavlink.MAVLINK_MSG_ID_HIL_SENSOR

PRESETS = ("ideal", "mocap", "px4_gazebo")
GYRO_RANGE_RAD_S = math.radians(2000.0)
GPS_DELAY_S = 0.120  # PX4's Gazebo GPS plugin (and EKF2_GPS_DELAY's default, 110 ms, near it)


@dataclass(frozen=True, slots=True)
class ImuNoise:
    """gazebo_imu_plugin's parameters (PX4 iris as shipped before March 2025, SPEC 8)."""

    gyro_density: float = 1.8665e-4  # rad/s/sqrt(Hz)
    gyro_walk: float = 3.8785e-5  # rad/s^2/sqrt(Hz)
    gyro_tau_s: float = 1000.0
    gyro_turn_on: float = 8.7e-3  # rad/s
    acc_density: float = 1.86e-3  # m/s^2/sqrt(Hz)
    acc_walk: float = 6.0e-3  # m/s^3/sqrt(Hz)
    acc_tau_s: float = 300.0
    acc_turn_on: float = 0.196  # m/s^2


@dataclass(frozen=True, slots=True)
class MagBaroNoise:
    """gazebo_magnetometer_plugin and gazebo_barometer_plugin (SPEC 8)."""

    mag_density: float = 0.4e-3  # gauss/sqrt(Hz), sampled at 100 Hz
    mag_walk: float = 6.4e-6  # gauss/s/sqrt(Hz)
    mag_tau_s: float = 600.0
    baro_sigma_m: float = 0.09  # 1 Pa RMS at sea level, as height


@dataclass(frozen=True, slots=True)
class MocapNoise:
    pos_sigma_m: float = 1e-3
    att_sigma_rad: float = math.radians(0.1)
    vel_sigma_m_s: float = 0.01
    latency_s: float = 0.010


def ekf2_params(preset: str) -> dict[str, float]:
    """This preset's sensors in PX4 EKF2's terms: the EKF2_* values a lab would set for them
    (`ftc-sitl` sets them on the autopilot, whose defaults are EKF2's own). The filter's
    sigmas are the sensors' noise with what the MAVLink fields' resolution adds: HIL_GPS's
    1e-7 deg (1.1 cm north, 0.75 cm east at 47 deg) and cm/s on the GPS's 3 mm / 6 mm and
    1.3 / 2.5 cm/s; the vision pose's 1 mm, 0.1 deg and 1 cm/s doubled for the latency's
    interpolation."""
    if preset not in PRESETS:
        raise ValueError(f"sensors {preset!r}: one of {', '.join(PRESETS)}")
    mc = MocapNoise()
    out = {"EKF2_GPS_DELAY": GPS_DELAY_S * 1e3, "EKF2_GPS_P_NOISE": 0.004,
           "EKF2_GPS_V_NOISE": 0.0135, "EKF2_BARO_NOISE": MagBaroNoise().baro_sigma_m,
           "EKF2_HEAD_NOISE": 0.02,  # 4 mgauss of noise on a 0.215 gauss horizontal field
           "EKF2_EVP_NOISE": 0.002, "EKF2_EVA_NOISE": math.radians(0.2),
           "EKF2_EVV_NOISE": 0.015, "EKF2_EV_DELAY": 0.0}
    if preset == "mocap":
        out["EKF2_EV_DELAY"] = mc.latency_s * 1e3
    return out


class GaussMarkov:
    """A first-order Gauss-Markov bias, stepped exactly (as gazebo_imu_plugin's addNoise)."""

    def __init__(self, rng: np.random.Generator, walk: float, tau_s: float, dt: float,
                 turn_on: float) -> None:
        self.rng = rng
        self.phi = math.exp(-dt / tau_s)
        # the stationary-consistent discrete drive of a random walk `walk` over dt
        self.sigma = walk * math.sqrt(tau_s / 2.0 * (1.0 - self.phi * self.phi))
        self.bias = rng.normal(0.0, turn_on, 3)

    def step(self) -> np.ndarray:
        self.bias = self.phi * self.bias + self.rng.normal(0.0, self.sigma, 3)
        return self.bias


def check_instances(preset: str, imus: int, gpss: int) -> None:
    """Raise ValueError (one line a person can act on) for instances a preset cannot fly."""
    if not 1 <= imus <= 3 or not 1 <= gpss <= 2:
        raise ValueError(f"--imus {imus} --gpss {gpss}: 1 to 3 IMUs, 1 or 2 GPS receivers")
    if imus > 1 and preset == "ideal":
        raise ValueError("--imus > 1 needs a noisy preset (mocap, px4_gazebo): ideal's "
                         "instances would be one truth sent twice")
    if gpss > 1 and preset != "px4_gazebo":
        raise ValueError(f"--gpss {gpss}: only px4_gazebo flies a GPS of its own noise")


def instance_counts(imus: int, gpss: int) -> dict[int, int]:
    """FAILURE_UNIT -> instances flown (INJECT_FAILURE's instance check): gyro, accel, mag,
    baro, GPS."""
    return {0: imus, 1: imus, 2: 1, 3: 1, 4: gpss}


class ImuInstance:
    """A further IMU: its own generator, white noise and Gauss-Markov biases (turn-on drawn)."""

    def __init__(self, rng: np.random.Generator, imu: ImuNoise, dt: float) -> None:
        self.rng = rng
        self.gyro_bias = GaussMarkov(rng, imu.gyro_walk, imu.gyro_tau_s, dt, imu.gyro_turn_on)
        self.acc_bias = GaussMarkov(rng, imu.acc_walk, imu.acc_tau_s, dt, imu.acc_turn_on)


def imu_last(out: list[mavlink.MAVLink_message]) -> list[mavlink.MAVLink_message]:
    """A tick's bundle with its HIL_SENSORs at the end, id 0 the very last: the autopilot's
    estimator ticks on id 0, so whatever TCP does to the bundle (a segment ending between two
    frames), every other message of the tick has been read before it (issue 20: a tick never
    flies on half its bundle)."""
    imus = [m for m in out if m.get_msgId() == SENSOR_ID]
    if not imus or out[-1] is imus[0] and len(imus) == 1:
        return out
    return [m for m in out if m.get_msgId() != SENSOR_ID] + sorted(imus, key=lambda m: -m.id)


class Sensors:
    """Builds one tick's messages from the truth for the preset in force."""

    def __init__(self, preset: str, rng: np.random.Generator, ctrl_hz: float,
                 imu: ImuNoise = ImuNoise(), mocap: MocapNoise = MocapNoise(), *,
                 imus: int = 1, gpss: int = 1, seed: int = 0) -> None:
        if preset not in PRESETS:
            raise ValueError(f"sensors {preset!r}: one of {', '.join(PRESETS)}")
        check_instances(preset, imus, gpss)
        self.preset, self.rng, self.dt = preset, rng, 1.0 / ctrl_hz
        self.ctrl_hz, self.imu, self.mocap = ctrl_hz, imu, mocap
        self.counts = instance_counts(imus, gpss)
        if preset != "ideal":
            self.gyro_bias = GaussMarkov(rng, imu.gyro_walk, imu.gyro_tau_s, self.dt, imu.gyro_turn_on)
            self.acc_bias = GaussMarkov(rng, imu.acc_walk, imu.acc_tau_s, self.dt, imu.acc_turn_on)
        self.more_imus = [ImuInstance(np.random.default_rng([seed, 8, k]), imu, self.dt)
                          for k in range(1, imus)]
        self.more_gps_rngs = [np.random.default_rng([seed, 9, k]) for k in range(1, gpss)]
        if preset == "px4_gazebo":
            mb = self.mag_baro = MagBaroNoise()
            self.mag_bias = GaussMarkov(rng, mb.mag_walk, mb.mag_tau_s, 0.01, 0.0)
        delay = mocap.latency_s if preset == "mocap" else GPS_DELAY_S
        self.delay_ticks = delay * ctrl_hz  # may be fractional: interpolated
        self.past: collections.deque[tuple[list[float], int]] = collections.deque(
            maxlen=int(math.ceil(self.delay_ticks + GPS_EXTRA_DELAY_S * ctrl_hz)) + 2)
        self.faults = SensorFaults(rng)

    def set_mocap_latency(self, latency_s: float) -> None:
        """The motion-capture pose's latency (SIM_EV_DLY), mocap preset only."""
        if self.preset == "mocap" and latency_s != self.mocap.latency_s:
            self.mocap = replace(self.mocap, latency_s=latency_s)
            self.delay_ticks = latency_s * self.ctrl_hz
            self.past = collections.deque(self.past, maxlen=int(math.ceil(
                self.delay_ticks + GPS_EXTRA_DELAY_S * self.ctrl_hz)) + 2)

    @property
    def failures(self) -> dict[tuple[int, int], int]:
        """(FAILURE_UNIT, 0-based instance) -> FAILURE_TYPE of every failed instance."""
        return self.faults.active

    @failures.setter
    def failures(self, active: dict[tuple[int, int], int]) -> None:
        self.faults.active = dict(active)

    def _late(self, k: int) -> float:
        """The extra delay (ticks) of GPS receiver k: DELAYED's."""
        return GPS_EXTRA_DELAY_S * self.ctrl_hz if self.failures.get((4, k)) == DELAYED else 0.0

    def messages(self, x: Sequence[float], acc_flu: Sequence[float], t_us: int,
                 home: Sequence[float], tick: int, off: frozenset[int] = frozenset()
                 ) -> list[mavlink.MAVLink_message]:
        """This tick's messages, less the streams in ``off`` (turned off by the receiver).

        ``ideal`` does not build those; the noisy presets draw their noise all the same (a
        stream turned off must not change the others' random draws) and drop them at the end.
        """
        with_gps = due(tick, self.ctrl_hz, 10.0)
        self.past.append((list(x), t_us))
        late = self._late(0)
        if self.preset == "ideal" and not self.failures:  # truth, built only where wanted
            out = state_messages(x, acc_flu, t_us, home, tick, self.ctrl_hz, False,
                                 off | {GPS_ID})
            if with_gps and GPS_ID not in off:  # the GPS, as every GPS here, 120 ms late
                out.insert(0 if SENSOR_ID in off else 1, self._ideal_gps(acc_flu, t_us, home,
                                                                         tick, late))
            return imu_last(out)
        if self.preset == "ideal":  # with sensor faults (which start from HIL_SENSOR)
            out = state_messages(x, acc_flu, t_us, home, tick, self.ctrl_hz, False)
            if with_gps:
                out.insert(1, self._ideal_gps(acc_flu, t_us, home, tick, late))
            out = self.faults.apply(out)
            return imu_last([m for m in out if m.get_msgId() not in off] if off else out)
        acc_noisy, rates_noisy = self._imu(x, acc_flu, self.rng, self.gyro_bias, self.acc_bias)
        out = state_messages(x, acc_noisy, t_us, home, tick, self.ctrl_hz, False,
                             STATE_STREAMS - {SENSOR_ID})
        sensor = out[0]
        sensor.xgyro, sensor.ygyro, sensor.zgyro = rates_noisy
        if self.preset == "px4_gazebo":
            self._mag_baro(sensor)
        for k, inst in enumerate(self.more_imus, start=1):
            acc_k, rates_k = self._imu(x, acc_flu, inst.rng, inst.gyro_bias, inst.acc_bias)
            out.append(mavlink.MAVLink_hil_sensor_message(
                t_us, *fr.flu_to_frd(acc_k), *rates_k, 0.0, 0.0, 0.0, sensor.abs_pressure,
                0.0, sensor.pressure_alt, sensor.temperature, ACCEL_BITS | GYRO_BITS, k))
        if self.preset == "mocap":
            out.append(self._odometry(t_us, rates_noisy))
        elif with_gps:
            out += self._gps(home, tick, t_us, late, self.rng)
            for k, rng in enumerate(self.more_gps_rngs, start=1):
                gps = self._gps(home, tick, t_us, self._late(k), rng)[0]
                gps.id = k
                out.append(gps)
        if self.failures:
            out = self.faults.apply(out)
        return imu_last([m for m in out if m.get_msgId() not in off] if off else out)

    def _ideal_gps(self, acc_flu: Sequence[float], t_us: int, home: Sequence[float], tick: int,
                   late: float) -> mavlink.MAVLink_message:
        return state_messages(self._delayed(late), acc_flu, t_us, home, tick, self.ctrl_hz,
                              True, STATE_STREAMS - {GPS_ID})[0]

    def _imu(self, x: Sequence[float], acc_flu: Sequence[float], rng: np.random.Generator,
             gyro_bias: GaussMarkov, acc_bias: GaussMarkov
             ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        imu, dt = self.imu, self.dt
        gyro_frd = fr.flu_to_frd(fr.body_rates_flu(x[6], x[8], x[7], x[9], x[11]))
        g_noise = rng.normal(0.0, imu.gyro_density / math.sqrt(dt), 3) + gyro_bias.step()
        a_noise = rng.normal(0.0, imu.acc_density / math.sqrt(dt), 3) + acc_bias.step()
        # noise is drawn in FRD (the sensor's frame); FLU flips y and z
        acc = (acc_flu[0] + a_noise[0], acc_flu[1] - a_noise[1], acc_flu[2] - a_noise[2])
        lim = GYRO_RANGE_RAD_S
        rates = tuple(max(-lim, min(lim, float(g + n))) for g, n in zip(gyro_frd, g_noise))
        return acc, rates  # type: ignore[return-value]

    def _mag_baro(self, sensor: mavlink.MAVLink_message) -> None:
        """White noise and a Gauss-Markov bias on the mag (per 100 Hz sample), white noise
        on the baro height (and its pressure, 0.12 hPa per metre near the ground)."""
        mb, rng = self.mag_baro, self.rng
        if sensor.fields_updated & MAG_BITS == MAG_BITS:
            n = rng.normal(0.0, mb.mag_density * math.sqrt(100.0), 3) + self.mag_bias.step()
            sensor.xmag, sensor.ymag, sensor.zmag = (sensor.xmag + n[0], sensor.ymag + n[1],
                                                     sensor.zmag + n[2])
        if sensor.fields_updated & BARO_BITS == BARO_BITS:
            dh = float(rng.normal(0.0, mb.baro_sigma_m))
            sensor.pressure_alt += dh
            sensor.abs_pressure -= 0.12 * dh

    def _delayed(self, extra_ticks: float = 0.0) -> list[float]:
        """The truth delay_ticks (+ extra) ago, interpolated between the ticks around it."""
        d = self.delay_ticks + extra_ticks
        k = int(math.floor(d))
        newest = len(self.past) - 1
        a = self.past[max(0, newest - k)][0]
        b = self.past[max(0, newest - k - 1)][0]
        w = d - k
        out = [ai + w * (bi - ai) for ai, bi in zip(a, b)]
        for i in (6, 8, 10):  # angles: interpolate the short way round
            out[i] = a[i] + w * math.remainder(b[i] - a[i], math.tau)
        return out

    def _odometry(self, t_us: int, rates: Sequence[float]) -> mavlink.MAVLink_message:
        mc, rng = self.mocap, self.rng
        x = self._delayed()
        pos = [x[0], x[2], x[4]] + rng.normal(0.0, mc.pos_sigma_m, 3)
        vel = [x[1], x[3], x[5]] + rng.normal(0.0, mc.vel_sigma_m_s, 3)
        att = [x[6], x[8], x[10]] + rng.normal(0.0, mc.att_sigma_rad, 3)
        q = fr.euler_enu_to_quat_ned(*att)
        vel_frd = fr.world_ned_to_body(q, fr.enu_to_ned(tuple(vel)))
        nan21 = [float("nan")] * 21
        # the pose is latency_s old but stamped with the tick (lockstep pairs each command
        # with its tick's stamp): the autopilot cannot see the latency, as over a real link;
        # the rates are the IMU's, current
        return mavlink.MAVLink_odometry_message(
            t_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
            *fr.enu_to_ned(tuple(pos)), list(q), *vel_frd, *rates, nan21, nan21, 0,
            mavlink.MAV_ESTIMATOR_TYPE_MOCAP, 100)

    def _gps(self, home: Sequence[float], tick: int, t_us: int, late: float,
             rng: np.random.Generator) -> list[mavlink.MAVLink_message]:
        x = self._delayed(late)
        pos = [x[0], x[2], x[4]] + rng.normal(0.0, (0.003, 0.003, 0.006))
        vel = [x[1], x[3], x[5]] + rng.normal(0.0, (0.013, 0.013, 0.025))
        x_noisy = [pos[0], vel[0], pos[1], vel[1], pos[2], vel[2], *x[6:12]]
        return state_messages(x_noisy, (0.0, 0.0, 9.81), t_us, home, tick, self.ctrl_hz, True,
                              STATE_STREAMS - {GPS_ID})
