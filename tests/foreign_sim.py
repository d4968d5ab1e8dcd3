"""A PX4-style HIL simulator that is not `sim-vehicle`: the autopilot flown on defaults it
did not write its own simulator for.

Written from the PX4 simulator API and the MAVLink message definitions alone (it imports
nothing of the project), and different from `sim-vehicle` where real simulators are:

- a full rigid body in NED/FRD (quaternion attitude, omega x I omega, the rotors' angular
  momentum and the reaction of their acceleration), rotor drag growing with each rotor's
  speed and the airspeed in its plane (rotorpy's H-force) and parasitic drag; a 25 ms motor
  lag where the autopilot's profile says 20;
- a hard ground contact, as rotorpy's and Gazebo's: on touchdown the position is clamped,
  the velocity and rates zeroed and the attitude levelled; the accelerometer reads the
  velocity change the contact made (a spike), not a smooth model's specific force;
- its own tick (`--rate`, default 400 Hz) and its own sensor rates: mag at 100 Hz and baro
  at 50 Hz, so HIL_SENSOR carries neither bit on most ticks; GPS at 5 Hz;
- `--sensors truth`: exact values, HIL_GPS on time (no delay), ODOMETRY with its own
  pose covariance, as a mocap plugin fills it; `--sensors noisy`: an IMU with white noise and
  turn-on biases, mag and baro noise, HIL_GPS 120 ms late with 2 cm / 1 cm/s noise, and no
  ODOMETRY or HIL_STATE_QUATERNION (what PX4's Gazebo sends);
- another place on the Earth (Delft) and another magnetic field.

Lockstep as PX4's simulators: it listens, and after each tick's messages waits for the
HIL_ACTUATOR_CONTROLS that answers them before it steps. controls[0..3] are rotor speeds as
fractions of the maximum (the "+" layout: 1 front, 2 right, 3 rear, 4 left; 2 and 4 spin
clockwise seen from above). It writes its truth to --log (npz) when the link closes.

    python tests/foreign_sim.py --port 0 --log truth.npz   # prints "port N"
"""

from __future__ import annotations

import argparse
import math
import os
import select
import signal
import socket
import sys
import time

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

G = 9.80665
# the airframe (quad_tw5's numbers, but this simulator's own dynamics)
MASS, ARM, JX, JY, JZ = 1.5, 0.225, 0.0211, 0.0219, 0.0366
KT, KQ, W_MAX, IR, TAU = 1.5e-5, 3.0e-7, 1100.0, 6.0e-5, 0.025
K_ROTOR_DRAG = 4.0e-5  # N per (rad/s of rotor) per (m/s of in-plane airspeed)
C_PARASITIC = 0.03  # N per (m/s)^2
K_YAW_DAMP = 2.0e-3  # N m s
# the rotors in FRD: 1 (+ARM, 0), 2 (0, +ARM), 3 (-ARM, 0), 4 (0, -ARM); their spins about body
# +z (down): -1, +1, -1, +1 (2 and 4 clockwise seen from above)
HOME = (51.9990, 4.3730, 5.0)  # lat, lon, alt AMSL
FIELD_NED = np.array([0.1842, 0.0079, 0.4421])  # gauss
R_EARTH = 6378137.0


def rot(q) -> list[list[float]]:  # noqa: ANN001
    """Body FRD -> world NED of the unit quaternion (w, x, y, z), as rows."""
    w, x, y, z = (float(v) for v in q)
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]


class Body:
    """p, v (NED), q (FRD -> NED), w (body rates FRD), rotor speeds (rad/s)."""

    def __init__(self) -> None:
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.w = np.zeros(3)
        self.n = np.zeros(4)
        self.on_ground = True

    @staticmethod
    def deriv(y: np.ndarray, cmd: np.ndarray) -> np.ndarray:
        """d/dt of y = (p 3, v 3, q 4, w 3, n 4), in plain floats (17 numbers: numpy's
        per-call cost would be most of the tick)."""
        vn, ve, vd = y[3], y[4], y[5]
        qw, qx, qy, qz = y[6], y[7], y[8], y[9]
        p, q, r = y[10], y[11], y[12]
        n = y[13:17]
        ndot = [(c - w) / TAU for c, w in zip(cmd, n)]
        R = rot((qw, qx, qy, qz))
        vb = [R[0][i] * vn + R[1][i] * ve + R[2][i] * vd for i in range(3)]  # R^T v
        t1, t2, t3, t4 = (KT * w * w for w in n)
        nsum = n[0] + n[1] + n[2] + n[3]
        speed = math.sqrt(vb[0] ** 2 + vb[1] ** 2 + vb[2] ** 2)
        fx = -K_ROTOR_DRAG * nsum * vb[0] - C_PARASITIC * speed * vb[0]
        fy = -K_ROTOR_DRAG * nsum * vb[1] - C_PARASITIC * speed * vb[1]
        fz = -(t1 + t2 + t3 + t4) - C_PARASITIC * speed * vb[2]
        spin_n = -n[0] + n[1] - n[2] + n[3]  # SPIN . n
        spin_ndot = -ndot[0] + ndot[1] - ndot[2] + ndot[3]
        tx = ARM * (t4 - t2)  # r x (0, 0, -T): rotor 2 at +y, 4 at -y
        ty = ARM * (t1 - t3)  # rotor 1 at +x, 3 at -x
        tz = -KQ * (-n[0] ** 2 + n[1] ** 2 - n[2] ** 2 + n[3] ** 2) - IR * spin_ndot \
            - K_YAW_DAMP * r
        jx, jy, jz = JX, JY, JZ
        hz = jz * r + IR * spin_n  # body angular momentum's z, rotors included
        # - w x (J w + h): gyroscopic and rotor-momentum moments
        tx -= q * hz - r * (jy * q)
        ty -= r * (jx * p) - p * hz
        tz -= p * (jy * q) - q * (jx * p)
        out = np.empty(17)
        out[0:3] = (vn, ve, vd)
        out[3] = (R[0][0] * fx + R[0][1] * fy + R[0][2] * fz) / MASS
        out[4] = (R[1][0] * fx + R[1][1] * fy + R[1][2] * fz) / MASS
        out[5] = (R[2][0] * fx + R[2][1] * fy + R[2][2] * fz) / MASS + G
        out[6] = 0.5 * (-qx * p - qy * q - qz * r)
        out[7] = 0.5 * (qw * p + qy * r - qz * q)
        out[8] = 0.5 * (qw * q - qx * r + qz * p)
        out[9] = 0.5 * (qw * r + qx * q - qy * p)
        out[10:13] = (tx / jx, ty / jy, tz / jz)
        out[13:17] = ndot
        return out

    def step(self, dt: float, cmd: np.ndarray) -> None:
        """RK4 over dt, then the ground."""
        y = np.concatenate([self.p, self.v, self.q, self.w, self.n])
        c = [float(v) for v in cmd]
        k1 = self.deriv(y, c)
        k2 = self.deriv(y + 0.5 * dt * k1, c)
        k3 = self.deriv(y + 0.5 * dt * k2, c)
        k4 = self.deriv(y + dt * k3, c)
        y = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.p, self.v, self.w, self.n = y[0:3], y[3:6], y[10:13], y[13:17]
        self.q = y[6:10] / np.linalg.norm(y[6:10])
        lift = KT * float((self.n * self.n).sum()) * rot(self.q)[2][2]
        if self.p[2] >= 0.0 and (self.v[2] >= 0.0 or lift < MASS * G):
            # hard contact: on the ground, still and level (the heading kept)
            self.p[2] = 0.0
            self.v[:] = 0.0
            self.w[:] = 0.0
            w_, x_, y_, z_ = self.q
            yaw = math.atan2(2 * (w_ * z_ + x_ * y_), 1 - 2 * (y_ * y_ + z_ * z_))
            self.q = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
            self.on_ground = True
        else:
            self.on_ground = False


class Sensors:
    def __init__(self, kind: str, rng: np.random.Generator) -> None:
        self.kind, self.rng = kind, rng
        noisy = kind == "noisy"
        self.gyro_bias = rng.normal(0.0, 0.003, 3) if noisy else np.zeros(3)
        self.acc_bias = rng.normal(0.0, 0.05, 3) if noisy else np.zeros(3)
        self.gps_queue: list[tuple[float, mavlink.MAVLink_message]] = []

    def noise(self, sigma: float, n: int = 3) -> np.ndarray:
        return self.rng.normal(0.0, sigma, n) if self.kind == "noisy" else np.zeros(n)

    def geodetic(self, p_ned: np.ndarray) -> tuple[float, float, float]:
        lat = HOME[0] + math.degrees(p_ned[0] / R_EARTH)
        lon = HOME[1] + math.degrees(p_ned[1] / (R_EARTH * math.cos(math.radians(HOME[0]))))
        return lat, lon, HOME[2] - p_ned[2]

    def bundle(self, tick: int, rate: float, b: Body, acc_frd: np.ndarray
               ) -> list[mavlink.MAVLink_message]:
        t_s = tick / rate
        t_us = int(round(t_s * 1e6))
        R = np.array(rot(b.q))
        gyro = b.w + self.gyro_bias + self.noise(0.003)
        acc = acc_frd + self.acc_bias + self.noise(0.05)
        mag = R.T @ FIELD_NED + self.noise(0.004)
        lat, lon, alt = self.geodetic(b.p)
        alt_baro = alt + float(self.noise(0.1, 1)[0])
        press = 1013.25 * (1.0 - 2.25577e-5 * alt_baro) ** 5.25588
        bits = 0b111111  # accel, gyro
        if tick % int(rate / 100) == 0:
            bits |= 0b111 << 6
        if tick % int(rate / 50) == 0:
            bits |= (1 << 9) | (1 << 11) | (1 << 12)
        out = [mavlink.MAVLink_hil_sensor_message(
            t_us, *acc, *gyro, *mag, press, 0.0, alt_baro, 15.0, bits, 0)]
        if tick % int(rate / 5) == 0:
            gp = b.p + self.noise(0.02)
            gv = b.v + self.noise(0.01)
            glat, glon, galt = self.geodetic(gp)
            delay = 0.12 if self.kind == "noisy" else 0.0
            msg = mavlink.MAVLink_hil_gps_message(
                t_us, 3, round(glat * 1e7), round(glon * 1e7), round(galt * 1000),
                70 if self.kind == "noisy" else 10, 100 if self.kind == "noisy" else 10,
                round(math.hypot(gv[0], gv[1]) * 100), *(round(c * 100) for c in gv),
                round(math.degrees(math.atan2(gv[1], gv[0])) % 360.0 * 100), 12, 0, 0)
            self.gps_queue.append((t_s + delay, msg))
        while self.gps_queue and self.gps_queue[0][0] <= t_s + 1e-9:
            out.append(self.gps_queue.pop(0)[1])  # (stamped when it was measured)
        if self.kind == "truth":
            cov = [float("nan")] * 21
            pose_cov = [0.0] * 21
            for k in (0, 6, 11, 15, 18, 20):
                pose_cov[k] = 1e-6  # 1 mm, 1 mrad
            out.append(mavlink.MAVLink_hil_state_quaternion_message(
                t_us, list(b.q), *b.w, round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
                *(round(c * 100) for c in b.v), 0, 0,
                *(max(-32767, min(32767, round(a / G * 1000))) for a in acc_frd)))  # mG
            out.append(mavlink.MAVLink_odometry_message(
                t_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, *b.p, list(b.q),
                *(R.T @ b.v), *b.w, pose_cov, cov, 0, mavlink.MAV_ESTIMATOR_TYPE_MOCAP, 100))
        return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, default=4560)
    ap.add_argument("--rate", type=float, default=400.0, help="lockstep tick, Hz")
    ap.add_argument("--sensors", choices=("truth", "noisy"), default="truth")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-sim-s", type=float, default=300.0)
    ap.add_argument("--log", default=None, help="truth log (npz), written when the link closes")
    args = ap.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))  # the log is still written
    srv = socket.create_server(("127.0.0.1", args.port))
    print(f"foreign-sim: listening on port {srv.getsockname()[1]}", flush=True)
    srv.settimeout(60.0)
    conn, _ = srv.accept()
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=51)
    mav.robust_parsing = True
    rng = np.random.default_rng(args.seed)
    body, sens = Body(), Sensors(args.sensors, rng)
    dt = 1.0 / args.rate
    tick, cmd, armed = 0, np.zeros(4), False
    acc = np.array([0.0, 0.0, -G])
    rows: list[list[float]] = []
    try:
        while tick * dt <= args.max_sim_s:
            conn.sendall(b"".join(m.pack(mav) for m in sens.bundle(tick, args.rate, body, acc)))
            answered, deadline = False, time.monotonic() + 30.0
            while not answered:
                r, _, _ = select.select([conn], [], [], 1.0)
                if time.monotonic() > deadline:
                    raise TimeoutError("no HIL_ACTUATOR_CONTROLS for 30 s")
                if not r:
                    continue
                data = conn.recv(65536)
                if not data:
                    raise ConnectionError("closed")
                for m in mav.parse_buffer(data) or []:
                    if m.get_type() == "HIL_ACTUATOR_CONTROLS":
                        answered = True
                        armed = bool(m.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                        c = np.array([float(v) for v in m.controls[:4]])
                        if np.all(np.isfinite(c)):
                            cmd = np.clip(c, 0.0, 1.0) * W_MAX if armed else np.zeros(4)
            v0 = body.v.copy()
            body.step(dt, cmd)
            tick += 1
            # what an accelerometer feels over the tick: the velocity change less gravity,
            # contact impulses included, in the body frame
            acc = np.array(rot(body.q)).T @ ((body.v - v0) / dt - np.array([0.0, 0.0, G]))
            rows.append([tick * dt, *body.p, *body.v, *body.q, *body.w, *body.n, float(armed),
                         float(body.on_ground)])
    except (ConnectionError, OSError, TimeoutError, SystemExit) as exc:
        print(f"foreign-sim: {exc}", file=sys.stderr, flush=True)
    finally:
        conn.close()
        if args.log:
            a = np.array(rows) if rows else np.zeros((0, 20))
            np.savez(args.log, t=a[:, 0], pos_ned=a[:, 1:4], vel_ned=a[:, 4:7], q=a[:, 7:11],
                     rates=a[:, 11:14], rotors=a[:, 14:18], armed=a[:, 18], on_ground=a[:, 19])
    return 0


if __name__ == "__main__":
    sys.exit(main())
