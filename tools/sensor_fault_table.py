"""The sensor-fault table of docs/estimation.md: redundant IMUs and GPS receivers, voted.

    python tools/sensor_fault_table.py                 # print the table (about 8 minutes)
    python tools/sensor_fault_table.py --write docs/estimation.md
    python tools/sensor_fault_table.py --only gyro     # rows whose name contains "gyro"

Every row is one SITL flight (`ftc_sitl.sitl.run_sitl`: the two processes in lockstep, the
px4_gazebo sensors, the autopilot on its estimator, MPSO-RBF on quad_tw5), with its fault
a mission event on the helix clock (`kind: sensor`, sent as INJECT_FAILURE when the
ground station sees the simulated time pass it):

- IMU rows: three IMUs (`--imus 3`); the gyro or the accelerometer OFF / STUCK / GARBAGE /
  WRONG on instance 1 (one of three) or on all (instance 0), while hovering at 2 m (a
  point "helix", the fault at 6 s) and mid-helix (Helix A, the fault at 12 s);
- GPS rows: WRONG (1, 10 and 100 m east) and GARBAGE on receiver 1 of two and on the only
  receiver, mid-helix.

Columns: the position RMSE over the whole helix (and, for the faults voted out, against the
same flight without the fault: the target is 2x), what the autopilot said first and when
(simulated seconds after the fault), the farthest the vehicle went from where it was at
the fault, and how the flight ended. Asserts nothing; the integration tests
(tests/integration/test_sensor_voting.py) assert four rows.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- sensor-fault-table:begin -->", "<!-- sensor-fault-table:end -->"
HOVER = {"type": "helix", "radius_m": 0.0, "omega_rad_s": 0.0, "z0_m": 2.0, "climb_m_s": 0.0,
         "yaw_rad": 0.0}
HELIX = {"type": "helix", "radius_m": 1.0, "omega_rad_s": 0.5, "z0_m": 1.0, "climb_m_s": 0.1,
         "yaw_rad": 0.13}


@dataclass(frozen=True)
class Row:
    name: str
    phase: str  # hover | helix
    event: dict | None  # the mission event (None: the no-fault reference)
    imus: int = 3
    gpss: int = 1


def rows() -> list[Row]:
    out = [Row("no fault, 3 IMUs", ph, None) for ph in ("hover", "helix")]
    for unit in ("gyro", "accel"):
        for state in ("off", "stuck", "garbage", "wrong"):
            for inst, which in ((1, "1 of 3"), (0, "all 3")):
                for ph in ("hover", "helix"):
                    out.append(Row(f"{unit} {state.upper()} on {which}", ph,
                                   {"kind": "sensor", "unit": unit, "state": state,
                                    "instance": inst}))
    out.append(Row("no fault, 2 GPS", "helix", None, 1, 2))
    for gpss, which in ((2, "1 of 2"), (1, "the only one")):
        for state, off in (("wrong", 1.0), ("wrong", 10.0), ("wrong", 100.0), ("garbage", None)):
            ev = {"kind": "sensor", "unit": "gps", "state": state, "instance": 1}
            label = f"GPS {state.upper()}" + (f" {off:g} m" if off is not None else "")
            if off is not None:
                ev["offset_m"] = off
            out.append(Row(f"{label} on {which}", "helix", ev, 1, gpss))
    return out


def scenario(row: Row):  # noqa: ANN201
    import yaml

    from ftc_sitl.scenario import scenario_from_dict

    raw = yaml.safe_load((ROOT / "missions" / "nominal.yaml").read_text())
    raw.update(name=row.name, sensors="px4_gazebo", imus=row.imus, gpss=row.gpss,
               trajectory=HOVER if row.phase == "hover" else HELIX,
               duration_s=16.0 if row.phase == "hover" else 24.0, seed=3)
    raw["pass"] = {}  # (the table judges; the nominal mission's criteria are not its)
    t_fault = 6.0 if row.phase == "hover" else 12.0
    raw["events"] = [] if row.event is None else [{"t_s": t_fault, **row.event}]
    return scenario_from_dict(raw, ROOT / "missions" / "nominal.yaml"), t_fault


def fly(row: Row) -> dict[str, object]:
    from pyulog import ULog

    from ftc_sitl.metrics import score
    from ftc_sitl.sitl import run_sitl

    sc, t_event = scenario(row)
    work = Path(tempfile.mkdtemp(prefix="ftc-sensor-table-"))
    try:
        log = run_sitl(sc, "mpso_rbf", work)
    except Exception as exc:  # a flight that could not be flown is a row that says so
        return {"rmse": math.nan, "said": f"flight failed: {exc}"[:80], "away": math.nan,
                "end": "not flown"}
    s = score(log, None)
    with np.load(work / "truth.npz") as z:  # simulated time, the whole flight
        t, x = z["t_s"], z["x"][:, :12]
        ev = [float(te) for te, tx in zip(z["event_t"], z["event_text"])
              if "INJECT_FAILURE" in str(tx)]
    t_fault = ev[0] if ev else (float(t[-1]) if row.event is not None else math.nan)
    texts = []
    if (work / "flight.ulg").exists():
        texts = [(m.timestamp * 1e-6, m.message) for m in ULog(str(work / "flight.ulg")).logged_messages]
    said, t_said = next(((m, ts) for ts, m in texts if ts >= t_fault and m.startswith(
        ("IMU", "GPS", "EKF", "EMERGENCY", "Failsafe", "Rotor"))), ("", math.nan))
    away = math.nan
    if math.isfinite(t_fault):  # horizontally, from the fault to the helix's end
        after = (t >= t_fault) & (t <= t_fault + sc.duration_s - t_event)
        p0 = x[np.argmax(after), [0, 2]]
        away = float(np.max(np.linalg.norm(x[after][:, [0, 2]] - p0, axis=1)))
    ends = list(dict.fromkeys(m for ts, m in texts if ts >= t_fault and m.startswith(
        ("EMERGENCY", "IMU lost", "Landed", "Failsafe"))))
    end = log.crash or ("; ".join(ends) if ends else "mission flown")
    return {"rmse": s.rmse_pos, "said": said, "t_said": t_said - t_fault, "away": away,
            "end": end}


def table(selected: list[Row]) -> str:
    ref: dict[tuple[str, int], float] = {}
    lines = ["| fault | phase | position RMSE (m) | x no-fault | first said (s after) "
             "| farthest from the fault point, horizontally (m) | end |", "|---|---|---|---|---|---|---|"]
    for row in selected:
        r = fly(row)
        print(f"  {row.name} / {row.phase}: {r}", file=sys.stderr, flush=True)
        key = (row.phase, row.gpss)
        if row.event is None:
            ref[key] = float(r["rmse"])  # type: ignore[arg-type]
        base = ref.get(key, math.nan)
        ratio = float(r["rmse"]) / base if base and math.isfinite(base) else math.nan  # type: ignore[arg-type]
        said = r["said"] or "nothing"
        t_said = r.get("t_said", math.nan)
        when = f"{said} ({t_said:.2f})" if isinstance(t_said, float) and math.isfinite(t_said) else said
        lines.append(f"| {row.name} | {row.phase} | {float(r['rmse']):.3f} | "  # type: ignore[arg-type]
                     f"{'' if row.event is None else f'{ratio:.2f}'} | {when} | "
                     f"{float(r['away']):.2f} | {r['end']} |")  # type: ignore[arg-type]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", default=None, help="replace the table between its markers here")
    ap.add_argument("--only", default=None, help="only the rows whose name contains this "
                                                  "(the no-fault references always fly)")
    args = ap.parse_args(argv)
    sel = [r for r in rows() if r.event is None or args.only is None or args.only in r.name]
    text = table(sel)
    print(text)
    if args.write:
        doc = Path(args.write)
        body = doc.read_text()
        block = (f"{BEGIN}\n<!-- regenerated by: python tools/sensor_fault_table.py --write "
                 f"{args.write} -->\n{text}\n{END}")
        if BEGIN in body:
            body = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: block, body,
                          flags=re.S)
        else:
            body += "\n" + block + "\n"
        doc.write_text(body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
