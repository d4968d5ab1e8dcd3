"""Sensor failures as PX4's INJECT_FAILURE defines them, applied to the messages the
simulator sends (SIM_GPS_FAIL, SIM_MAG_FAIL, SIM_BARO_FAIL, SIM_GYRO_FAIL, SIM_ACC_FAIL).

OFF: the sensor's fields are not updated (HIL_SENSOR's `fields_updated` bits cleared; no
HIL_GPS); STUCK: the last good reading again; GARBAGE: random values in the sensor's range;
WRONG: plausible but wrong (GPS SIM_GPS_OFS m east, the mag's field turned 90 deg about the
body z, the baro 10 m high, the gyro 0.05 rad/s and the accelerometer 0.5 m/s^2 biased on x);
DELAYED (GPS): 0.5 s later than it is. Garbage draws come from the simulator's generator.

Each instance has its own failure: (unit, 0-based instance) keys, the instance being the
message's `id` (HIL_SENSOR for the IMU, HIL_GPS for the GPS; mag and baro ride on HIL_SENSOR
id 0 only).
"""

from __future__ import annotations

import math

import numpy as np

from ftc_core.mavlink.codec import mavlink
from ftc_core.mavlink.hil import ACCEL_BITS, BARO_BITS, GYRO_BITS, MAG_BITS

OFF, STUCK, GARBAGE, WRONG, DELAYED = 1, 2, 3, 4, 6
GPS_EXTRA_DELAY_S = 0.5
# unit: (HIL_SENSOR fields, their fields_updated bits, garbage range, WRONG's offsets)
SENSOR_FIELDS = {
    0: (("xgyro", "ygyro", "zgyro"), GYRO_BITS, 5.0, (0.05, 0.0, 0.0)),
    1: (("xacc", "yacc", "zacc"), ACCEL_BITS, 50.0, (0.5, 0.0, 0.0)),
    3: (("abs_pressure", "pressure_alt"), BARO_BITS, 100.0, (-1.2, 10.0)),
}
GPS_FIELDS = ("lat", "lon", "alt", "vel", "vn", "ve", "vd", "cog")


class SensorFaults:
    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.active: dict[tuple[int, int], int] = {}  # (FAILURE_UNIT, instance) -> FAILURE_TYPE
        self._last: dict[tuple[int, int], tuple] = {}  # the last good reading, for STUCK
        self.gps_offset_m = 20.0  # SIM_GPS_OFS: how far east a WRONG GPS is

    def apply(self, msgs: list[mavlink.MAVLink_message]) -> list[mavlink.MAVLink_message]:
        out = []
        for m in msgs:
            kind = m.get_type()
            if kind == "HIL_SENSOR":
                for unit, (names, bits, span, wrong) in SENSOR_FIELDS.items():
                    self._field_fault(m, (unit, m.id), names, bits, span, wrong)
                self._mag(m)
            if kind != "HIL_GPS" or self._gps(m):
                out.append(m)
        return out

    def _field_fault(self, sensor: mavlink.MAVLink_message, key: tuple[int, int],
                     names: tuple[str, ...], bits: int, span: float,
                     wrong: tuple[float, ...]) -> None:
        if sensor.fields_updated & bits != bits:
            return
        ft = self.active.get(key, 0)
        if ft == 0:
            self._last[key] = tuple(getattr(sensor, n) for n in names)
        elif ft == OFF:
            sensor.fields_updated &= ~bits
        elif ft == STUCK:  # (the reading of the moment it stuck, if none was kept before)
            for n, v in zip(names, self._last.setdefault(key, tuple(getattr(sensor, n)
                                                                  for n in names))):
                setattr(sensor, n, v)
        elif ft == GARBAGE:
            for n in names:
                setattr(sensor, n, float(self.rng.uniform(-span, span)))
        elif ft == WRONG:
            for n, d in zip(names, wrong):
                setattr(sensor, n, getattr(sensor, n) + d)

    def _mag(self, sensor: mavlink.MAVLink_message) -> None:
        if sensor.fields_updated & MAG_BITS != MAG_BITS:
            return
        ft = self.active.get((2, 0), 0)
        m = (sensor.xmag, sensor.ymag, sensor.zmag)
        if ft == 0:
            self._last[(2, 0)] = m
        elif ft == OFF:
            sensor.fields_updated &= ~MAG_BITS
        elif ft == STUCK:
            sensor.xmag, sensor.ymag, sensor.zmag = self._last.setdefault((2, 0), m)
        elif ft == GARBAGE:
            sensor.xmag, sensor.ymag, sensor.zmag = (float(v) for v in self.rng.uniform(-1, 1, 3))
        elif ft == WRONG:  # turned 90 deg about the body z
            sensor.xmag, sensor.ymag = -m[1], m[0]

    def _gps(self, m: mavlink.MAVLink_message) -> bool:
        """Apply the GPS's failure to its message; False: not sent (OFF)."""
        key = (4, m.id)
        ft = self.active.get(key, 0)
        if ft == 0 or ft == DELAYED:  # (DELAYED is built late by the caller)
            self._last[key] = tuple(getattr(m, n) for n in GPS_FIELDS)
            return True
        if ft == OFF:
            return False
        if ft == STUCK:
            for n, v in zip(GPS_FIELDS, self._last.setdefault(key, tuple(getattr(m, n)
                                                                     for n in GPS_FIELDS))):
                setattr(m, n, v)
        elif ft == GARBAGE:
            m.lat += int(self.rng.integers(-100_000, 100_000))
            m.lon += int(self.rng.integers(-100_000, 100_000))
            m.alt += int(self.rng.integers(-100_000, 100_000))
        elif ft == WRONG:  # SIM_GPS_OFS m east
            m.lon += int(round(self.gps_offset_m / (6378137.0 * math.cos(math.radians(m.lat * 1e-7)))
                               * 180.0 / math.pi * 1e7))
        return True
