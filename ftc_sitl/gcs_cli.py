"""ftc-gcs: a command-line ground station for ftc-autopilot (standard MAVLink only).

    ftc-gcs fly missions/motor_degraded.yaml [--fault "5:motor --rotor 1 --degrade 0.5"]
    ftc-gcs upload missions/motor_degraded.yaml        # helix as TAKEOFF, SPEED, WAYPOINTs, LAND
    ftc-gcs upload mission.waypoints                   # QGC WPL 110 plain text
    ftc-gcs download --out mission.waypoints
    ftc-gcs arm | disarm [--force] | takeoff [--alt 2] | start | land | rtl | mode loiter
    ftc-gcs param get FTC_CTRL | param set SIM_MASS_MUL 1.3 | param list
    ftc-gcs fault motor --rotor 1 --degrade 0.5 | --off | --stuck | --ok
    ftc-gcs fault channel --channel 4 --bias 0.19 | --eff 0.25
    ftc-gcs fault mass 1.3 | fault gust on
    ftc-gcs monitor --seconds 30
    ftc-gcs record flight.tlog --seconds 60   (Ctrl-C or SIGTERM ends it sooner, tlog kept)

By default it talks to the autopilot's GCS instance at its local port (udpout to
127.0.0.1:18570, PX4's), as one more peer: any number of ftc-gcs commands, a recorder and
QGroundControl on 14550 can be attached at once, each getting the telemetry and the answers
to what it sent. Connection strings are pymavlink's (udpin:HOST:PORT, udpout:HOST:PORT).

Exit status: 0 done, 1 refused or failed (the autopilot's reason is printed), 2 a mistake
in the command line or its input files (nothing was sent).
"""

from __future__ import annotations

import argparse
import io
import math
import shlex
import signal
import sys
import time
from pathlib import Path

from ftc_core.faults import SENSOR_TYPE_BY_NAME, SENSOR_UNIT_BY_NAME, Event, ParamWrite
from ftc_core.mavlink.signing import read_key
from ftc_core.mavlink.mission_items import MissionItem
from ftc_core.mavlink.modes import Mode
from ftc_sitl.gcs import M, Gcs, GcsError, helix_mission, read_wpl, write_wpl
from ftc_sitl.scenario import Scenario, ScenarioError, load_scenario

DEFAULT_CONNECT = "udpout:127.0.0.1:18570"


class UsageError(ValueError):
    """A mistake in the command line or an input file: exit status 2, nothing sent."""


def _items(path: str, per_turn: int, frame: str) -> tuple[list[MissionItem], Scenario | None]:
    if not Path(path).is_file():
        raise UsageError(f"{path}: no such file")
    try:
        if path.endswith((".yaml", ".yml")):
            sc = load_scenario(path)
            return helix_mission(sc, per_turn, frame), sc
        return read_wpl(path), None
    except (ScenarioError, GcsError, ValueError) as exc:
        raise UsageError(str(exc)) from None


def _status_line(m, state: dict) -> str | None:  # noqa: ANN001
    t = m.get_type()
    if t == "HEARTBEAT" and m.autopilot != M.MAV_AUTOPILOT_INVALID:
        armed = bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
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


def _parser() -> tuple[argparse.ArgumentParser, argparse.ArgumentParser]:
    ap = argparse.ArgumentParser(prog="ftc-gcs", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--connect", default=DEFAULT_CONNECT,
                    help="where the autopilot is (default %(default)s, its GCS instance)")
    ap.add_argument("--signing-key", default=None, help="file holding the 32-byte key (hex or raw)")
    ap.add_argument("--timeout", type=float, default=20.0,
                    help="seconds to wait for the vehicle's heartbeat (default %(default)s)")
    sub = ap.add_subparsers(dest="cmd", required=True)
    fl = sub.add_parser("fly", help="upload, mission mode, arm, apply faults, wait for the landing")
    fl.add_argument("file", help="mission YAML (its events are applied too) or QGC WPL file")
    fl.add_argument("--fault", action="append", default=[], metavar="T:FAULT",
                    help="at T s after arming, a `fault` command, e.g. "
                         "\"20:motor --rotor 1 --degrade 0.5\" (repeatable)")
    fl.add_argument("--no-events", action="store_true", help="ignore the YAML's own events")
    fl.add_argument("--max-seconds", type=float, default=900.0,
                    help="give up after this much wall time (default %(default)s)")
    up = sub.add_parser("upload", help="upload a mission YAML (as a helix) or a QGC WPL file")
    up.add_argument("file", help="mission YAML or QGC WPL 110 file")
    for p in (up, fl):
        p.add_argument("--per-turn", type=int, default=24, help="helix waypoints per turn")
        p.add_argument("--frame", choices=("local_enu", "global"), default="local_enu")
    dl = sub.add_parser("download", help="print the mission, or write it as QGC WPL")
    dl.add_argument("--out", default=None)
    sub.add_parser("clear")
    sub.add_parser("arm")
    da = sub.add_parser("disarm")
    da.add_argument("--force", action="store_true")
    to = sub.add_parser("takeoff")
    to.add_argument("--alt", type=float, default=0.0, help="m above home (0: FTC_TKO_ALT)")
    sub.add_parser("start")
    sub.add_parser("land")
    sub.add_parser("rtl")
    md = sub.add_parser("mode")
    md.add_argument("name", choices=[m.name.lower() for m in Mode])
    pa = sub.add_parser("param")
    pa.add_argument("action", choices=("get", "set", "list"))
    pa.add_argument("name", nargs="?")
    pa.add_argument("value", nargs="?", type=float)
    fa = sub.add_parser("fault", help="motor / channel / mass / gust faults (SIM_*, INJECT_FAILURE)")
    _fault_args(fa)
    se = sub.add_parser("sensor", help="a sensor failure, as PX4's `failure` command "
                        "(MAV_CMD_INJECT_FAILURE): e.g. `sensor gps off`, `sensor mag ok`")
    se.add_argument("unit", choices=tuple(SENSOR_UNIT))
    se.add_argument("type", choices=tuple(SENSOR_TYPE))
    se.add_argument("-i", "--instance", type=int, default=0,
                    help="the sensor instance, 1-based, 0 all (PX4's `failure -i`; default 0)")
    mo = sub.add_parser("monitor", help="one status line (5 Hz on a terminal, 1 Hz into a pipe)")
    mo.add_argument("--seconds", type=float, default=30.0)
    lg = sub.add_parser("logs", help="the vehicle's flight logs (ULog) over MAVLink's log "
                        "protocol, as QGroundControl's Log Download: list, download, erase")
    lg.add_argument("action", choices=("list", "download", "erase"))
    lg.add_argument("id", nargs="?", default="latest",
                    help="download: the log's id (from list) or 'latest' (default)")
    lg.add_argument("--out", default=None, help="download: the file (default log_<id>.ulg)")
    rc = sub.add_parser("record", help="write every message both ways to a tlog")
    rc.add_argument("tlog")
    rc.add_argument("--seconds", type=float, default=60.0)
    fault_only = argparse.ArgumentParser(prog="--fault", add_help=False, exit_on_error=False)
    _fault_args(fault_only)
    return ap, fault_only


def _fault_args(fa: argparse.ArgumentParser) -> None:
    fa.add_argument("kind", choices=("motor", "channel", "mass", "gust"))
    fa.add_argument("value", nargs="?", help="mass scale, or gust on/off")
    fa.add_argument("--rotor", type=int, default=1, help="1..4, 0 all")
    g = fa.add_mutually_exclusive_group()
    g.add_argument("--degrade", type=float, help="effectiveness in [0, 1]")
    g.add_argument("--off", action="store_true")
    g.add_argument("--stuck", action="store_true")
    g.add_argument("--ok", action="store_true")
    fa.add_argument("--channel", type=int, default=1, help="1 thrust, 2 roll, 3 pitch, 4 yaw")
    fa.add_argument("--eff", type=float)
    fa.add_argument("--bias", type=float)


def _check_fault(f: argparse.Namespace) -> None:
    """Everything the ground station can know is wrong, refused before anything is sent
    (so a refused fault never leaves half of itself applied)."""
    if f.kind == "motor":
        if not 0 <= f.rotor <= 4:
            raise UsageError(f"--rotor {f.rotor}: rotors are 1..4 (0: all)")
        if not (f.off or f.stuck or f.ok):
            if f.degrade is None:
                raise UsageError("fault motor needs --degrade E, --off, --stuck or --ok")
            if not (math.isfinite(f.degrade) and 0.0 <= f.degrade <= 1.0):
                raise UsageError(f"--degrade {f.degrade:g}: effectiveness in [0, 1]")
    elif f.kind == "channel":
        if not 1 <= f.channel <= 4:
            raise UsageError(f"--channel {f.channel}: channels are 1..4")
        if (f.eff is None) == (f.bias is None):
            raise UsageError("fault channel needs one of --eff or --bias")
    elif f.kind == "mass":
        try:
            float(f.value)
        except (TypeError, ValueError):
            raise UsageError(f"fault mass {f.value!r}: give a scale, e.g. 1.3") from None
    elif str(f.value).lower() not in ("on", "off", "1", "0", "true", "false"):
        raise UsageError(f"fault gust {f.value!r}: on or off")


def _parse_faults(specs: list[str], fault_parser: argparse.ArgumentParser
                  ) -> list[tuple[float, argparse.Namespace]]:
    out = []
    for spec in specs:
        when, _, rest = spec.partition(":")
        try:
            t = float(when)
            f = fault_parser.parse_args(shlex.split(rest))
        except (ValueError, argparse.ArgumentError) as exc:
            raise UsageError(f"--fault {spec!r}: {exc}; e.g. \"20:motor --rotor 1 --degrade 0.5\"") from None
        if not (math.isfinite(t) and t >= 0.0):
            raise UsageError(f"--fault {spec!r}: the time must be >= 0 s")
        _check_fault(f)
        out.append((t, f))
    return sorted(out, key=lambda x: x[0])


def _prepare(args: argparse.Namespace, fault_parser: argparse.ArgumentParser) -> dict:
    """Check the input before connecting: files, numbers, fault specs."""
    prep: dict = {}
    if args.timeout <= 0 or not math.isfinite(args.timeout):
        raise UsageError(f"--timeout {args.timeout:g}: give seconds > 0")
    if args.cmd in ("upload", "fly"):
        if not 1 <= args.per_turn <= 360:
            raise UsageError(f"--per-turn {args.per_turn}: 1..360")
        prep["items"], prep["scenario"] = _items(args.file, args.per_turn, args.frame)
    if args.cmd == "fly":
        prep["faults"] = _parse_faults(args.fault, fault_parser)
    if args.cmd == "fault":
        _check_fault(args)
    if args.cmd in ("monitor", "record") and not (0 < args.seconds <= 86400):
        raise UsageError(f"--seconds {args.seconds:g}: give seconds in (0, 86400]")
    if args.cmd == "param" and args.action != "list" and not args.name:
        raise UsageError(f"param {args.action} needs a name")
    if args.cmd == "param" and args.action == "set" and args.value is None:
        raise UsageError("param set needs a value")
    if args.cmd == "logs" and args.id != "latest" and not args.id.isdigit():
        raise UsageError(f"logs {args.action} {args.id}: give a log id (from list) or latest")
    if args.cmd == "takeoff" and not (args.alt == 0.0 or 0.3 <= args.alt <= 100.0):
        raise UsageError(f"--alt {args.alt:g}: 0 (the default altitude) or 0.3..100 m")
    return prep


def main(argv: list[str] | None = None) -> int:
    ap, fault_parser = _parser()
    args = ap.parse_args(argv)
    try:
        key = read_key(args.signing_key) if args.signing_key else None
        prep = _prepare(args, fault_parser)
    except (UsageError, OSError, ValueError) as exc:
        print(f"ftc-gcs: {exc}", file=sys.stderr)
        return 2
    try:
        gcs = Gcs.open(args.connect, tlog=args.tlog if args.cmd == "record" else None,
                       signing_key=key)
    except (OSError, ValueError) as exc:
        print(f"ftc-gcs: cannot open {args.connect}: {exc}", file=sys.stderr)
        return 2
    try:
        gcs.wait_heartbeat(args.timeout)
        return _run(gcs, args, prep)
    except (GcsError, OSError) as exc:
        print(f"ftc-gcs: {exc}", file=sys.stderr)
        return 1
    finally:
        gcs.close()


def _said(gcs: Gcs, mark: int) -> str:
    """The autopilot's STATUSTEXT reasons since mark (it sends them with every refusal)."""
    gcs.text_since(mark, "", timeout=0.3)
    texts = gcs.texts[mark:]
    return ("; ".join(texts)) if texts else ""


def _report(gcs: Gcs, mark: int, result: int) -> int:
    name = M.enums["MAV_RESULT"][result].name
    why = _said(gcs, mark) if result != M.MAV_RESULT_ACCEPTED else ""
    print(name + (f": {why}" if why else ""))
    return 0 if result == M.MAV_RESULT_ACCEPTED else 1


def _command(gcs: Gcs, cmd: int, *params: float) -> int:
    mark = len(gcs.texts)
    return _report(gcs, mark, gcs.command(cmd, *params))


def _run(gcs: Gcs, args: argparse.Namespace, prep: dict) -> int:  # noqa: C901
    c = args.cmd
    if c == "fly":
        return _fly(gcs, args, prep)
    if c == "upload":
        items = prep["items"]
        mark = len(gcs.texts)
        res = gcs.upload(items)
        name = M.enums["MAV_MISSION_RESULT"][res].name
        why = _said(gcs, mark) if res != M.MAV_MISSION_ACCEPTED else ""
        print(f"upload of {len(items)} items: {name}" + (f": {why}" if why else ""))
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
        mark = len(gcs.texts)
        res = gcs.clear()
        print(M.enums["MAV_MISSION_RESULT"][res].name
              + (f": {_said(gcs, mark)}" if res != M.MAV_MISSION_ACCEPTED else ""))
        return 0 if res == M.MAV_MISSION_ACCEPTED else 1
    simple = {"arm": (M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0),
              "start": (M.MAV_CMD_MISSION_START, 0.0),
              "land": (M.MAV_CMD_NAV_LAND, 0.0), "rtl": (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0.0)}
    if c in simple:
        return _command(gcs, *simple[c])
    if c == "disarm":
        return _command(gcs, M.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0 if args.force else 0.0)
    if c == "takeoff":
        return _command(gcs, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, args.alt)
    if c == "mode":
        mode = Mode[args.name.upper()]
        return _command(gcs, M.MAV_CMD_DO_SET_MODE, float(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                        4.0, float(mode.value))
    if c == "param":
        return _param(gcs, args)
    if c == "logs":
        return _logs(gcs, args)
    if c == "fault":
        return _fault(gcs, args)
    if c == "sensor":
        return _command(gcs, M.MAV_CMD_INJECT_FAILURE, SENSOR_UNIT[args.unit],
                        SENSOR_TYPE[args.type], float(args.instance))
    return _watch(gcs, args)


def _logs(gcs: Gcs, args: argparse.Namespace) -> int:
    if args.action == "erase":
        mark = len(gcs.texts)
        gcs.log_erase()
        print(gcs.text_since(mark, "Logs erased", timeout=3.0) or "LOG_ERASE sent (no answer)")
        return 0
    entries = gcs.log_list()
    if args.action == "list":
        for i, t_utc, size in entries:
            stamp = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(t_utc)) if t_utc else "-"
            print(f"{i:4d}  {stamp} UTC  {size:10d} bytes")
        print(f"{len(entries)} logs")
        return 0
    if not entries:
        print("ftc-gcs: the vehicle has no logs", file=sys.stderr)
        return 1
    want = entries[-1][0] if args.id == "latest" else int(args.id)
    found = [e for e in entries if e[0] == want]
    if not found:
        print(f"ftc-gcs: no log {want} (ids 0..{len(entries) - 1})", file=sys.stderr)
        return 1
    out = args.out or f"log_{want}.ulg"
    t0 = time.monotonic()
    buf = io.BytesIO()  # the file is written only once the whole log came
    n = gcs.log_download(want, found[0][2], buf)
    with open(out, "wb") as f:
        f.write(buf.getvalue())
    print(f"log {want}: {n} bytes -> {out} ({time.monotonic() - t0:.1f} s)")
    return 0


def _param(gcs: Gcs, args: argparse.Namespace) -> int:
    if args.action == "list":
        for k, v in sorted(gcs.param_list().items()):
            print(f"{k:16s} {v:g}")
        return 0
    if args.action == "get":
        print(f"{args.name} = {gcs.param_get(args.name):g}")
        return 0
    mark = len(gcs.texts)
    got = gcs.param_set(args.name, args.value)
    if abs(got - args.value) <= 1e-6 * max(1.0, abs(args.value)):
        print(f"{args.name} = {got:g}")
        return 0
    why = _said(gcs, mark)
    print(f"{args.name} = {args.value:g} refused, kept at {got:g}" + (f": {why}" if why else ""))
    return 1


# MAVLink FAILURE_UNIT / FAILURE_TYPE, by PX4's `failure` command's names
SENSOR_UNIT, SENSOR_TYPE = SENSOR_UNIT_BY_NAME, SENSOR_TYPE_BY_NAME


def fault_event(f: argparse.Namespace) -> Event:
    """The `fault` arguments as the mission event they mean (checked by _check_fault)."""
    if f.kind == "motor":
        state = "off" if f.off else "stuck" if f.stuck else "ok" if f.ok else "degraded"
        return Event(0.0, "motor", rotor=f.rotor, state=state,
                     value=1.0 if f.degrade is None else float(f.degrade))
    if f.kind == "channel":
        return Event(0.0, "channel", channel=f.channel, value=1.0 if f.eff is None else f.eff,
                     bias=f.bias)
    if f.kind == "mass":
        return Event(0.0, "mass", value=float(f.value))
    return Event(0.0, "gust", enabled=str(f.value).lower() in ("on", "1", "true"))


def _fault(gcs: Gcs, f: argparse.Namespace) -> int:
    ev = fault_event(f)
    gcs.apply_fault(ev.commands(None))
    if ev.kind == "motor":
        who = f"rotor {ev.rotor or 'all'}"
        print(f"{who} at {ev.value:g} effectiveness" if ev.state == "degraded" else f"{who}: {ev.state}")
    else:
        print("; ".join(f"{c.name} = {c.value:g}" for c in ev.commands(None)
                        if isinstance(c, ParamWrite)))
    return 0


def _fly(gcs: Gcs, args: argparse.Namespace, prep: dict) -> int:
    """The whole flight in one command; the heartbeat goes on throughout (Gcs.recv sends it)."""
    from ftc_sitl.sitl import FlightRecord, apply_event

    items, sc, faults = prep["items"], prep["scenario"], list(prep["faults"])
    rec = FlightRecord()
    gcs.on_message = rec.on_message
    mark = len(gcs.texts)
    res = gcs.upload(items)
    if res != M.MAV_MISSION_ACCEPTED:
        print(f"upload refused: {M.enums['MAV_MISSION_RESULT'][res].name}: {_said(gcs, mark)}")
        return 1
    print(f"uploaded {len(items)} items")
    gcs.set_mode(Mode.MISSION)
    gcs.arm()
    t_arm = gcs.t_sim
    print(f"armed at t={t_arm:.2f} s: flying the mission")
    events = [] if sc is None or args.no_events else list(sc.events)
    end = time.monotonic() + args.max_seconds
    shown = len(gcs.texts)
    while not rec.landed and rec.crash is None:
        if time.monotonic() > end:
            print(f"gave up after {args.max_seconds:g} s (wall) without a landing")
            return 1
        gcs.recv(None, 0.2)
        for text in gcs.texts[shown:]:
            print(f"[t={gcs.t_sim:7.2f}] {text}")
        shown = len(gcs.texts)
        while faults and gcs.t_sim >= t_arm + faults[0][0]:
            t, f = faults.pop(0)
            print(f"[t={gcs.t_sim:7.2f}] fault at arm + {t:g} s: ", end="")
            _fault(gcs, f)
        while events and rec.t0 is not None and gcs.t_sim >= rec.t0 + events[0].t_s:
            ev = events.pop(0)
            print(f"[t={gcs.t_sim:7.2f}] mission event: {ev}")
            apply_event(gcs, ev, sc.vehicle)  # type: ignore[union-attr]
    if rec.crash is not None:
        print(f"CRASH: {rec.crash}")
        return 1
    print(f"landed at t={gcs.t_sim:.2f} s")
    return 0


def _watch(gcs: Gcs, args: argparse.Namespace) -> int:
    """monitor / record: status on a terminal redrawn in place at 5 Hz; into a pipe or a
    file, one plain line a second (no carriage returns)."""
    tty = sys.stdout.isatty()
    end = time.monotonic() + args.seconds
    state: dict[str, str] = {}
    shown = 0.0
    period = 0.2 if tty else 1.0
    stopped: list[int] = []  # Ctrl-C or SIGTERM: the recording so far kept, exit 0
    before = {sig: signal.signal(sig, lambda signum, _frame: stopped.append(signum))
              for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        while time.monotonic() < end and not stopped:
            m = gcs.recv(None, 0.5)
            if m is None:
                continue
            line = _status_line(m, state)
            if line:
                print(("\n" if tty else "") + line, flush=True)
            if args.cmd == "monitor" and time.monotonic() - shown >= period:
                shown = time.monotonic()
                status = "  ".join(state.values()) + f"  t={gcs.t_sim:8.2f} s"
                print("\r" + status if tty else status, end="" if tty else "\n", flush=True)
    finally:
        for sig, handler in before.items():  # the caller's own (main() run in-process)
            signal.signal(sig, handler)
    if tty:
        print()
    if args.cmd == "record":
        gcs.drain()  # what had already arrived when it was told to stop is recorded too
        print(f"tlog: {args.tlog}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
