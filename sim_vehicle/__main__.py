"""sim-vehicle: the simulated quadrotor, serving PX4-style HIL MAVLink on TCP 4560."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ftc_core import lifetime
from ftc_core.defaults import CONTROL_HZ, HOME_ARG, PHYSICS_HZ
from ftc_core.mavlink.codec import prepare_process
from ftc_core.vehicle import ProfileError, load_profile
from sim_vehicle.schedule import load_events
from sim_vehicle.sensors import PRESETS, check_instances
from sim_vehicle.server import ServerOptions, SimServer, listen
from sim_vehicle.simulator import InitialState


def main(argv: list[str] | None = None) -> int:
    lifetime.die_with_parent()  # started by ftc-sitl or a test: end with it (FTC_PARENT_PID)
    ap = argparse.ArgumentParser(prog="sim-vehicle", description=__doc__,
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--profile", default="quad_tw5", help="vehicle profile name or YAML path")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=4560, help="TCP port (0: pick a free one)")
    ap.add_argument("--speed", type=float, default=1.0,
                    help="simulated seconds per wall second (PX4_SIM_SPEED_FACTOR)")
    ap.add_argument("--fast", action="store_true",
                    help="lockstep as fast as the two processes go (ftc-sitl's choice)")
    ap.add_argument("--realtime", action="store_true",
                    help="free-running, no lockstep: hold the last command, cut the motors "
                         "after 0.5 s without one (paced at --speed)")
    ap.add_argument("--no-idle-pacing", action="store_true",
                    help="lockstep: run at full speed even while disarmed")
    ap.add_argument("--rate", type=float, default=CONTROL_HZ, help="control/HIL rate, Hz")
    ap.add_argument("--physics-hz", type=float, default=PHYSICS_HZ)
    ap.add_argument("--plant", choices=("rigid", "paper"), default="rigid",
                    help="the full rigid body, or the paper's Eq. 29 (its hover approximation)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the gust and sensor noise")
    ap.add_argument("--sensors", default="ideal", choices=PRESETS,
                    help="what the autopilot receives (SPEC 8): ideal truth, mocap (noisy "
                         "IMU + motion-capture ODOMETRY, 10 ms old), px4_gazebo (noisy "
                         "HIL_SENSOR + HIL_GPS only)")
    ap.add_argument("--imus", type=int, default=1, choices=(1, 2, 3),
                    help="IMU instances (HIL_SENSOR id 0..N-1), each with its own noise and "
                         "biases; a noisy preset only")
    ap.add_argument("--gpss", type=int, default=1, choices=(1, 2),
                    help="GPS receivers (HIL_GPS id 0..M-1); px4_gazebo only")
    ap.add_argument("--home", default=HOME_ARG, help="lat,lon,alt_amsl")
    ap.add_argument("--start", default="0,0,0,0", help="start x,y,z (ENU m), yaw (rad)")
    ap.add_argument("--truth-log", default=None, help="write every tick's truth here (npz)")
    ap.add_argument("--truth-udp", default=None, metavar="HOST:PORT",
                    help="also send the truth (ODOMETRY, 50 Hz) to this UDP address")
    ap.add_argument("--max-sim-s", type=float, default=None, help="stop after this long")
    ap.add_argument("--exit-on-disconnect", action="store_true",
                    help="exit when the autopilot disconnects (otherwise: serve the next one)")
    ap.add_argument("--events", default=None, metavar="YAML",
                    help="a fault schedule: a mission file's events (or a file of just "
                         "`events:`), applied on simulated time once SIM_EVT_T0 says where "
                         "its t = 0 falls")
    ap.add_argument("--hold", action="store_true",
                    help="lockstep: start with the clock held at t = 0 (SIM_HOLD_T) until a "
                         "ground station lets it go, so it acts on ticks of its choosing")
    ap.add_argument("--port-file", default=None, metavar="PATH",
                    help="write the TCP port bound here (with --port 0: the one the kernel chose)")
    ap.add_argument("--verbose", action="store_true",
                    help="print every fault change and link event on stderr")
    args = ap.parse_args(argv)
    try:
        params = load_profile(args.profile)
        home = tuple(float(v) for v in args.home.split(","))
        sx, sy, sz, syaw = (float(v) for v in args.start.split(","))
        if len(home) != 3:
            raise ValueError("--home needs lat,lon,alt")
        if not (math.isfinite(args.speed) and 0.01 <= args.speed <= 1000.0):
            raise ValueError(f"--speed {args.speed:g}: give a factor in [0.01, 1000]")
        truth_udp = None
        if args.truth_udp:
            thost, _, tport = args.truth_udp.rpartition(":")
            truth_udp = (thost or "127.0.0.1", int(tport))
        check_instances(args.sensors, args.imus, args.gpss)
        if args.fast and args.realtime:
            raise ValueError("--fast is lockstep, --realtime is not: choose one")
        if args.hold and args.realtime:
            raise ValueError("--hold stops a lockstep clock; --realtime has none to stop")
        events = load_events(Path(args.events), args.imus, args.gpss) if args.events else ()
    except (ProfileError, ValueError, OSError) as exc:
        print(f"sim-vehicle: {exc}", file=sys.stderr)
        return 2
    opts = ServerOptions(
        host=args.host, port=args.port, lockstep=not args.realtime, speed=args.speed,
        pace=not args.fast,
        idle_pacing=not args.no_idle_pacing, ctrl_hz=args.rate, physics_hz=args.physics_hz,
        plant=args.plant,
        seed=args.seed, home=home,  # type: ignore[arg-type]
        truth_log=Path(args.truth_log) if args.truth_log else None,
        init=InitialState((sx, sy, sz), syaw, airborne=sz > 0.0), max_sim_s=args.max_sim_s,
        exit_on_disconnect=args.exit_on_disconnect, verbose=args.verbose,
        sensors=args.sensors, imus=args.imus, gpss=args.gpss, truth_udp=truth_udp,
        events=events, hold=args.hold, port_file=args.port_file)
    srv = listen(opts)
    if srv is None:
        return 2
    server = SimServer(params, opts)
    prepare_process(server)
    return server.serve(srv)


if __name__ == "__main__":
    sys.exit(main())
