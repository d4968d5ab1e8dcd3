"""Flying on what the sensors say: every controller, scenario and sensor preset through SITL.

    python tools/estimation_bench.py [--presets mocap,px4_gazebo] [--scenarios ...]
                                     [--controllers smc,asmc,mpso_rbf] [--out docs/estimation.md]

Each flight is `ftc-sitl run <scenario> --sensors <preset>`: the autopilot on its estimator
(the default state source; `mocap`'s 10 ms vision latency set as EKF2_EV_DELAY), the
simulator's noisy sensors, lockstep. Tracking is scored from the simulator's truth as every
other table here. The estimate's error is the ground station's LOCAL_POSITION_NED and
ATTITUDE (what the controller flew on, 50 Hz) against the truth at the same simulated time,
RMS over the flight from arming to landing. Prints a markdown table; asserts nothing.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

SCENARIOS = ("nominal", "gust", "mass", "thrust_loss", "yaw_bias", "motor_degraded")


def estimate_errors(workdir: Path) -> tuple[float, float, float]:
    """(position RMS m, attitude RMS deg, heading RMS deg) of the streamed estimate."""
    from pymavlink import mavutil

    from ftc_core import frames as fr

    with np.load(workdir / "truth.npz") as z:
        t, x, armed = z["t_s"], z["x"][:, :12], z["armed"] > 0.5
    conn = mavutil.mavlink_connection(str(workdir / "flight.tlog"))
    pos_err, att_err, yaw_err = [], [], []
    while True:
        m = conn.recv_match(type=["LOCAL_POSITION_NED", "ATTITUDE"])
        if m is None:
            break
        k = int(np.clip(np.searchsorted(t, m.time_boot_ms * 1e-3 - 1e-6), 0, len(t) - 1))
        if not armed[k]:
            continue
        xt = x[k]
        if m.get_type() == "LOCAL_POSITION_NED":
            truth = fr.enu_to_ned((xt[0], xt[2], xt[4]))
            pos_err.append(math.dist((m.x, m.y, m.z), truth))
        else:
            q_true = fr.euler_enu_to_quat_ned(xt[6], xt[8], xt[10])
            q_est = fr.quat_zyx(m.roll, m.pitch, m.yaw)
            dot = abs(sum(a * b for a, b in zip(q_true, q_est)))
            att_err.append(math.degrees(2.0 * math.acos(min(1.0, dot))))
            yaw_true = fr.yaw_enu_to_ned(xt[10])
            yaw_err.append(math.degrees(abs(math.remainder(m.yaw - yaw_true, math.tau))))

    def rms(v: list[float]) -> float:
        return float(np.sqrt(np.mean(np.square(v)))) if v else math.nan
    return rms(pos_err), rms(att_err), rms(yaw_err)


def fly(scenario: str, preset: str, controller: str) -> dict:
    from ftc_sitl.metrics import score
    from ftc_sitl.scenario import load_scenario
    from ftc_sitl.sitl import run_sitl

    sc = replace(load_scenario(scenario), sensors=preset)
    with tempfile.TemporaryDirectory() as d:
        try:
            log = run_sitl(sc, controller, Path(d))
        except Exception as exc:  # a flight that could not complete is a result here
            return {"result": f"failed: {exc}"[:80]}
        onset = log.meta.get("onset_s") or None
        m = score(log, float(onset) if onset else None)
        pos, att, yaw = estimate_errors(Path(d))
    res = "CRASH" if m.crashed else "ok"
    return {"result": res, "rmse": m.rmse_settled, "max": m.max_pos_err_after,
            "dz": m.max_alt_err_after, "rec": m.recovery_pos_s, "rec_yaw": m.recovery_yaw_s,
            "chatter": m.chattering, "sat": m.sat_share, "pos": pos, "att": att, "yaw": yaw}


def _f(v: object, fmt: str) -> str:
    if not isinstance(v, float) or math.isnan(v):
        return "-"
    return fmt.format(v)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--presets", default="mocap,px4_gazebo")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--controllers", default="smc,asmc,mpso_rbf")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    head = ("| sensors | scenario | controller | result | RMSE 5 s-end (m) | max err after (m) "
            "| max dz after (m) | back within 5 cm (s) | yaw back (s) | chatter (N m/s) "
            "| sat share | est. pos err RMS (m) | est. attitude err RMS (deg) |")
    lines = [head, "|" + "---|" * 13]
    t0 = time.monotonic()
    for preset in args.presets.split(","):
        for scenario in args.scenarios.split(","):
            for ctl in args.controllers.split(","):
                r = fly(scenario, preset, ctl)
                lines.append(
                    f"| {preset} | {scenario} | {ctl} | {r['result']} | "
                    f"{_f(r.get('rmse'), '{:.4f}')} | {_f(r.get('max'), '{:.4f}')} | "
                    f"{_f(r.get('dz'), '{:.4f}')} | {_f(r.get('rec'), '{:.2f}')} | "
                    f"{_f(r.get('rec_yaw'), '{:.2f}')} | {_f(r.get('chatter'), '{:.1f}')} | "
                    f"{_f(r.get('sat'), '{:.3f}')} | {_f(r.get('pos'), '{:.4f}')} | "
                    f"{_f(r.get('att'), '{:.2f}')} |")
                print(lines[-1], flush=True)
    text = "\n".join(lines)
    if args.out:
        cmd = "python tools/estimation_bench.py" + "".join(
            f" --{k} {v}" for k, v in (("presets", args.presets), ("scenarios", args.scenarios),
                                       ("controllers", args.controllers)))
        Path(args.out).write_text(
            "# Flying on the estimate: sensor presets through SITL\n\n"
            f"Generated by `{cmd} --out {args.out}` ({time.monotonic() - t0:.0f} s wall). "
            "Do not edit by hand: run the command again.\n\n"
            "The autopilot flies on its error-state EKF (the default state source): `mocap` "
            "sends a noisy IMU and a motion-capture pose 10 ms late (1 mm, 0.1 deg, 1 cm/s); "
            "`px4_gazebo` only HIL_SENSOR (PX4 Gazebo IMU noise and biases, mag, baro) and "
            "HIL_GPS at 10 Hz, 120 ms late (SPEC 8). Tracking is scored from the simulator's "
            "truth; the estimate's error is what the ground station was told "
            "(LOCAL_POSITION_NED, ATTITUDE) against the truth, armed part of the flight "
            "(landed and disarmed by the land detector 1.5-2.5 s after touchdown). The "
            "estimator is told each preset's sensors (`sim_vehicle.sensors.ekf2_params`), "
            "as `ftc-sitl` does; its own defaults are EKF2's.\n\n"
            + text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
