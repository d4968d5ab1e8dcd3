"""A mission flown by `ftc-autopilot` with its defaults on the foreign simulator
(tests/foreign_sim.py), as a user would fly it on a PX4-style simulator we did not write.

    python -m tests.foreign_flight --sensors truth [--state-source odometry]
"""

from __future__ import annotations

import argparse
import math
import select
import subprocess
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ftc_autopilot.reference import Helix
from ftc_sitl.gcs import Gcs
from ftc_sitl.scenario import load_scenario
from ftc_sitl.sitl import FlightRecord, fly_mission

HERE = Path(__file__).resolve().parent
MISSIONS = HERE.parent / "missions"


@dataclass
class ForeignFlight:
    texts: list[tuple[float, str]]
    t0: float  # simulated time the helix began
    duration_s: float
    truth: dict[str, np.ndarray]
    setpoints: np.ndarray  # t, x, y, z (NED), yaw
    landed_states: list[tuple[float, int]] = field(default_factory=list)
    armed: list[tuple[float, bool]] = field(default_factory=list)
    land_det: list[tuple[float, int]] = field(default_factory=list)  # (t, LandState) changes

    def rejected(self) -> list[str]:
        return [t for _, t in self.texts if "rejected" in t]

    def helix_errors(self) -> np.ndarray:
        """|truth - setpoint| over the helix, m."""
        t = self.truth["t"]
        sel = (t >= self.t0 + 2.0) & (t <= self.t0 + self.duration_s)
        sp = self.setpoints
        ref = np.column_stack([np.interp(t[sel], sp[:, 0], sp[:, i]) for i in (1, 2, 3)])
        return np.linalg.norm(self.truth["pos_ned"][sel] - ref, axis=1)

    def touchdown_s(self) -> float:
        """The last time the vehicle came onto the ground, armed, after the helix."""
        t, g, armed = self.truth["t"], self.truth["on_ground"], self.truth["armed"]
        after = (t > self.t0 + self.duration_s) & (g > 0.5) & (armed > 0.5)
        idx = np.flatnonzero(after)
        if not len(idx):
            return math.nan
        # the start of the last run of ground contact
        i = idx[-1]
        while i > 0 and g[i - 1] > 0.5:
            i -= 1
        return float(t[i])

    def moved_after(self, t0_s: float) -> float:
        """How far the vehicle moved from where it was at t0_s, at most, m."""
        t, p = self.truth["t"], self.truth["pos_ned"]
        after = t >= t0_s
        if not after.any():
            return math.nan
        return float(np.max(np.linalg.norm(p[after] - p[after][0], axis=1)))

    def disarmed_s(self) -> float:
        t, armed = self.truth["t"], self.truth["armed"]
        idx = np.flatnonzero((t > self.t0) & (armed < 0.5))
        return float(t[idx[0]]) if len(idx) else math.nan


def _port_line(proc: subprocess.Popen, marker: str, timeout_s: float = 60.0) -> int:
    """The port a foreign simulator prints (it knows no --port-file): its first line with
    marker, read within timeout_s."""
    assert proc.stdout is not None
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and proc.poll() is None:
        r, _, _ = select.select([proc.stdout], [], [], 0.2)
        if r:
            line = proc.stdout.readline()
            if marker in line:
                return int(line.split(marker)[1].split()[0].strip(" ;,"))
    raise RuntimeError(f"the foreign simulator printed no {marker!r} line")


def fly(workdir: Path, sensors: str = "truth", rate_hz: float = 400.0, mission: str = "nominal",
        after_landing_s: float = 10.0, extra_ap: list[str] | None = None,
        seed: int = 0, duration_s: float | None = None) -> ForeignFlight:
    """Fly the mission's helix (shortened to duration_s) on the foreign simulator."""
    workdir.mkdir(parents=True, exist_ok=True)
    log = workdir / "foreign_truth.npz"
    sim = subprocess.Popen([sys.executable, str(HERE / "foreign_sim.py"), "--port", "0",
                            "--rate", f"{rate_hz:g}", "--sensors", sensors, "--seed", str(seed),
                            "--log", str(log)], stdout=subprocess.PIPE, text=True)
    procs = None
    gcs = Gcs.open("udpin:127.0.0.1:0", tlog=str(workdir / "flight.tlog"))
    rec = FlightRecord()
    landed_states: list[tuple[float, int]] = []
    armed: list[tuple[float, bool]] = []
    land_det: list[tuple[float, int]] = []

    def on_message(m, g: Gcs) -> None:  # noqa: ANN001
        rec.on_message(m, g)
        t = m.get_type()
        if t == "EXTENDED_SYS_STATE":
            landed_states.append((g.t_sim, int(m.landed_state)))
        elif t == "NAMED_VALUE_FLOAT" and m.name == "land_det":
            if not land_det or land_det[-1][1] != int(m.value):
                land_det.append((m.time_boot_ms * 1e-3, int(m.value)))
        elif t == "HEARTBEAT" and m.get_srcComponent() == 1:
            armed.append((g.t_sim, bool(m.base_mode & 128)))

    gcs.on_message = on_message
    sc = load_scenario(MISSIONS / f"{mission}.yaml")
    if duration_s is not None:
        h = sc.helix
        sc = replace(sc, duration_s=duration_s,
                     helix=Helix(h.radius_m, h.omega_rad_s, h.z0_m, h.climb_m_s, h.yaw_rad,
                                 duration_s, h.centre_m))
    try:
        port = _port_line(sim, "listening on port ")
        ap_cmd = [sys.executable, "-m", "ftc_autopilot", "--sim", f"tcp:127.0.0.1:{port}",
                  "--gcs", f"udpout:127.0.0.1:{gcs.local_port}", "--gcs-bind", "127.0.0.1:0",
                  "--api", "none", "--exit-on-sim-close", "--quiet",
                  "--log-dir", str(workdir / "log"), *(extra_ap or [])]
        ap = subprocess.Popen(ap_cmd, stdout=subprocess.PIPE, text=True)
        procs = (sim, ap)
        gcs.wait_heartbeat(30.0)

        def alive() -> None:
            for p, name in ((sim, "foreign-sim"), (ap, "ftc-autopilot")):
                if p.poll() is not None:
                    raise RuntimeError(f"{name} exited ({p.returncode})")

        fly_mission(gcs, sc, rec, alive=alive, timeout_wall_s=400.0)
        t_land = gcs.t_sim
        end = time.monotonic() + 60.0
        while gcs.t_sim < t_land + after_landing_s and time.monotonic() < end:
            gcs.recv(None, 0.2)
    finally:
        for p in ([procs[1]] if procs else []) + [sim]:
            if p is sim:
                try:
                    p.wait(timeout=20)  # it sees the autopilot go and writes its log
                except subprocess.TimeoutExpired:
                    pass
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=5)
            if p.stdout is not None:
                p.stdout.close()
        gcs.close()
    with np.load(log) as z:
        truth = {k: z[k] for k in z.files}
    assert rec.t0 is not None, "the helix was never reached"
    if rec.crash:
        print(f"crash: {rec.crash}", file=sys.stderr)
    return ForeignFlight(rec.texts, rec.t0, sc.duration_s, truth, np.array(rec.setpoints),
                         landed_states, armed, land_det)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sensors", default="truth")
    ap.add_argument("--rate", type=float, default=400.0)
    ap.add_argument("--mission", default="nominal")
    ap.add_argument("--out", default="out/foreign")
    ap.add_argument("--duration", type=float, default=None, help="shorten the helix")
    ap.add_argument("ap_args", nargs="*")
    a = ap.parse_args()
    f = fly(Path(a.out), a.sensors, a.rate, a.mission, extra_ap=a.ap_args, duration_s=a.duration)
    err = f.helix_errors()
    for t, text in f.texts:
        print(f"{t:8.2f} {text}")
    print(f"helix RMSE {math.sqrt(float(np.mean(err ** 2))) * 1000:.1f} mm, max "
          f"{float(err.max()) * 1000:.1f} mm; rejected texts {len(f.rejected())}")
    print("land detector:", " ".join(f"{t:.2f}:{s}" for t, s in f.land_det))
    td, da = f.touchdown_s(), f.disarmed_s()
    print(f"touchdown {td:.2f} s, disarmed {da:.2f} s ({da - td:.2f} s after)")
    print(f"after touchdown: moved {f.moved_after(td) * 1000:.1f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
