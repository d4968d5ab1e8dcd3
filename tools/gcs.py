"""ftc-gcs: a command-line ground station for ftc-autopilot (standard MAVLink only).

    ftc-gcs upload missions/motor_degraded.yaml        # helix as TAKEOFF, SPEED, WAYPOINTs, LAND
    ftc-gcs upload mission.waypoints                   # QGC WPL 110 plain text
    ftc-gcs download --out mission.waypoints
    ftc-gcs arm | disarm [--force] | takeoff [--alt 2] | start | land | rtl | mode loiter
    ftc-gcs param get FTC_CTRL | param set SIM_MASS_MUL 1.3 | param list
    ftc-gcs fault motor --rotor 1 --degrade 0.5 | --off | --stuck | --ok
    ftc-gcs fault channel --channel 4 --bias 0.19 | --eff 0.25
    ftc-gcs fault mass 1.3 | fault gust on
    ftc-gcs monitor --seconds 30
    ftc-gcs record flight.tlog --seconds 60

Connection strings are pymavlink's (udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT); the
default listens where ftc-autopilot sends by default, like QGroundControl does.
"""

from __future__ import annotations

import argparse
import sys
import time

from ftc_autopilot.__main__ import read_key
from ftc_autopilot.modes import Mode
from ftc_sitl.gcs import Gcs, GcsError, helix_mission, read_wpl, write_wpl
from ftc_sitl.scenario import ScenarioError, load_scenario


def _items(path: str, per_turn: int, frame: str):  # noqa: ANN202
    if path.endswith((".yaml", ".yml")):
        return helix_mission(load_scenario(path), per_turn, frame)
    return read_wpl(path)


def _status_line(m, state: dict) -> str | None:  # noqa: ANN001
    t = m.get_type()
    if t == "HEARTBEAT" and m.autopilot != 8:
        armed = bool(m.base_mode & 128)
        sub = (m.custom_mode >> 24) & 0xFF
        try:
            state["mode"] = Mode(sub).name
        except ValueError:
            state["mode"] = str(sub)
        state["armed"] = "ARMED" if armed else "disarmed"
    elif t == "LOCAL_POSITION_NED":
        state["pos"] = f"E {m.y:+7.2f} N {m.x:+7.2f} U {-m.z:+6.2f} m"
    elif t == "STATUSTEXT":
        return f"[{m.text}]"
    elif t == "NAMED_VALUE_FLOAT" and m.name.startswith("eff_"):
        state[m.name] = f"{m.name}={m.value:.2f}"
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ftc-gcs", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--connect", default="udpin:127.0.0.1:14550")
    ap.add_argument("--signing-key", default=None, help="file holding the 32-byte key (hex or raw)")
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds to wait for the vehicle")
    sub = ap.add_subparsers(dest="cmd", required=True)
    up = sub.add_parser("upload")
    up.add_argument("file")
    up.add_argument("--per-turn", type=int, default=24)
    up.add_argument("--frame", choices=("local_enu", "global"), default="local_enu")
    dl = sub.add_parser("download")
    dl.add_argument("--out", default=None)
    sub.add_parser("clear")
    sub.add_parser("arm")
    da = sub.add_parser("disarm")
    da.add_argument("--force", action="store_true")
    to = sub.add_parser("takeoff")
    to.add_argument("--alt", type=float, default=0.0)
    sub.add_parser("start")
    sub.add_parser("land")
    sub.add_parser("rtl")
    md = sub.add_parser("mode")
    md.add_argument("name", choices=[m.name.lower() for m in Mode])
    pa = sub.add_parser("param")
    pa.add_argument("action", choices=("get", "set", "list"))
    pa.add_argument("name", nargs="?")
    pa.add_argument("value", nargs="?", type=float)
    fa = sub.add_parser("fault")
    fa.add_argument("kind", choices=("motor", "channel", "mass", "gust"))
    fa.add_argument("value", nargs="?", help="mass scale, or gust on/off")
    fa.add_argument("--rotor", type=int, default=1)
    g = fa.add_mutually_exclusive_group()
    g.add_argument("--degrade", type=float)
    g.add_argument("--off", action="store_true")
    g.add_argument("--stuck", action="store_true")
    g.add_argument("--ok", action="store_true")
    fa.add_argument("--channel", type=int, default=1)
    fa.add_argument("--eff", type=float)
    fa.add_argument("--bias", type=float)
    mo = sub.add_parser("monitor")
    mo.add_argument("--seconds", type=float, default=30.0)
    rc = sub.add_parser("record")
    rc.add_argument("tlog")
    rc.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args(argv)

    key = None
    if args.signing_key:
        try:
            key = read_key(args.signing_key)
        except (OSError, ValueError) as exc:
            print(f"ftc-gcs: {exc}", file=sys.stderr)
            return 2
    gcs = Gcs.open(args.connect, tlog=args.tlog if args.cmd == "record" else None, signing_key=key)
    try:
        gcs.wait_heartbeat(args.timeout)
        return _run(gcs, args)
    except (GcsError, ScenarioError, OSError, ValueError) as exc:
        print(f"ftc-gcs: {exc}", file=sys.stderr)
        return 1
    finally:
        gcs.close()


def _run(gcs: Gcs, args: argparse.Namespace) -> int:  # noqa: C901
    from pymavlink import mavutil

    M = mavutil.mavlink
    c = args.cmd
    if c == "upload":
        items = _items(args.file, args.per_turn, args.frame)
        res = gcs.upload(items)
        name = M.enums["MAV_MISSION_RESULT"][res].name
        print(f"upload of {len(items)} items: {name}")
        return 0 if res == M.MAV_MISSION_ACCEPTED else 1
    if c == "download":
        items = gcs.download()
        if args.out:
            write_wpl(items, args.out)
            print(f"{len(items)} items -> {args.out}")
        else:
            for it in items:
                print(it)
        return 0
    if c == "clear":
        return 0 if gcs.clear() == M.MAV_MISSION_ACCEPTED else 1
    simple = {"arm": (M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0),
              "start": (M.MAV_CMD_MISSION_START, 0.0),
              "land": (M.MAV_CMD_NAV_LAND, 0.0), "rtl": (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0.0)}
    if c in simple:
        cmd, p1 = simple[c]
        return _report(gcs.command(cmd, p1), M)
    if c == "disarm":
        return _report(gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0.0,
                                   21196.0 if args.force else 0.0), M)
    if c == "takeoff":
        return _report(gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, args.alt), M)
    if c == "mode":
        mode = Mode[args.name.upper()]
        return _report(gcs.command(M.MAV_CMD_DO_SET_MODE, float(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                                   4.0, float(mode.value)), M)
    if c == "param":
        if args.action == "list":
            for k, v in sorted(gcs.param_list().items()):
                print(f"{k:16s} {v:g}")
            return 0
        if not args.name:
            raise ValueError("param get/set needs a name")
        if args.action == "get":
            print(f"{args.name} = {gcs.param_get(args.name):g}")
            return 0
        if args.value is None:
            raise ValueError("param set needs a value")
        got = gcs.param_set(args.name, args.value)
        print(f"{args.name} = {got:g}")
        return 0 if abs(got - args.value) <= 1e-6 * max(1.0, abs(args.value)) else 1
    if c == "fault":
        return _fault(gcs, args)
    if c in ("monitor", "record"):
        end = time.monotonic() + args.seconds
        state: dict[str, str] = {}
        shown = 0.0
        while time.monotonic() < end:
            m = gcs.recv(None, 0.5)
            if m is None:
                continue
            line = _status_line(m, state)
            if line:
                print(f"\n{line}", flush=True)
            if c == "monitor" and time.monotonic() - shown >= 0.2:  # a status line, 5 Hz
                shown = time.monotonic()
                print("\r" + "  ".join(state.values()) + f"  t={gcs.t_sim:8.2f} s", end="",
                      flush=True)
        print()
        return 0
    return 2


def _report(result: int, M) -> int:  # noqa: ANN001
    print(M.enums["MAV_RESULT"][result].name)
    return 0 if result == M.MAV_RESULT_ACCEPTED else 1


def _fault(gcs: Gcs, args: argparse.Namespace) -> int:
    if args.kind == "motor":
        if args.off or args.stuck or args.ok:
            gcs.inject_motor(args.rotor, "off" if args.off else "stuck" if args.stuck else "ok")
            print(f"rotor {args.rotor or 'all'}: {'off' if args.off else 'stuck' if args.stuck else 'ok'}")
            return 0
        if args.degrade is None:
            raise ValueError("fault motor needs --degrade E, --off, --stuck or --ok")
        mask = 15 if args.rotor == 0 else 1 << (args.rotor - 1)
        for name, v in (("SIM_ENGINE_MUL", args.degrade), ("SIM_ENGINE_FAIL", mask)):
            if abs(gcs.param_set(name, v) - v) > 1e-6:
                raise GcsError(f"{name} = {v:g} refused")
        print(f"rotor {args.rotor or 'all'} at {args.degrade:g} effectiveness")
        return 0
    if args.kind == "channel":
        if args.eff is None and args.bias is None:
            raise ValueError("fault channel needs --eff or --bias")
        name, v = ((f"SIM_CH_EFF{args.channel}", args.eff) if args.eff is not None
                   else (f"SIM_CH_BIAS{args.channel}", args.bias))
    elif args.kind == "mass":
        name, v = "SIM_MASS_MUL", float(args.value)
    else:
        name, v = "SIM_GUST_ENA", 1.0 if str(args.value).lower() in ("on", "1", "true") else 0.0
    got = gcs.param_set(name, v)
    print(f"{name} = {got:g}")
    return 0 if abs(got - v) <= 1e-6 else 1


if __name__ == "__main__":
    sys.exit(main())
