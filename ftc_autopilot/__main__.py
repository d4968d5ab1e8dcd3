"""ftc-autopilot: the fault-tolerant controller, connected to sim-vehicle and to a GCS."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from ftc_autopilot.autopilot import Autopilot
from ftc_autopilot.options import AutopilotOptions
from ftc_autopilot.control.cascade import CONTROLLERS
from ftc_autopilot.links.gcs import PortInUse
from ftc_core import lifetime
from ftc_core.defaults import HOME_ARG
from ftc_core.mavlink.codec import prepare_process
from ftc_core.mavlink.endpoints import (API_BIND_PORT, API_REMOTE_PORT, GCS_BIND_PORT,
                                        GCS_REMOTE_PORT, HIL_TCP_PORT, parse_endpoint,
                                        parse_host_port)
from ftc_core.mavlink.signing import read_key
from ftc_core.vehicle import ProfileError, load_profile


def main(argv: list[str] | None = None) -> int:
    lifetime.die_with_parent()  # started by ftc-sitl or a test: end with it (FTC_PARENT_PID)
    ap = argparse.ArgumentParser(prog="ftc-autopilot", description=__doc__,
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--sim", default=f"tcp:127.0.0.1:{HIL_TCP_PORT}", help="simulator (HIL) endpoint")
    ap.add_argument("--gcs", default=f"udpout:127.0.0.1:{GCS_REMOTE_PORT}",
                    help="GCS instance: udpout:HOST:PORT (stream there and to every peer that "
                         "talks to --gcs-bind) or udpin:HOST:PORT (listen there, answer peers); "
                         "QGroundControl listens on 14550")
    ap.add_argument("--gcs-bind", default=f"127.0.0.1:{GCS_BIND_PORT}",
                    help="local HOST:PORT of the GCS instance (PX4's 18570; 0: any free port); "
                         "ftc-gcs commands connect here")
    ap.add_argument("--api", default=f"udpout:127.0.0.1:{API_REMOTE_PORT}",
                    help="API/offboard instance as PX4's (MAVSDK listens on 14540), or 'none'")
    ap.add_argument("--api-bind", default=f"127.0.0.1:{API_BIND_PORT}",
                    help="local HOST:PORT of the API instance (PX4's 14580)")
    ap.add_argument("--profile", default="quad_tw5", help="nominal vehicle model")
    ap.add_argument("--controller", choices=CONTROLLERS, default="mpso_rbf",
                    help="initial FTC_CTRL")
    ap.add_argument("--shapes", default="tuned", help="RBF shapes: tuned, grid or a YAML path")
    ap.add_argument("--state-source", choices=("ekf", "odometry", "hil_state"), default="ekf",
                    help="ekf: the estimator fusing whatever the simulator sends (IMU, GPS, "
                         "baro, mag, vision ODOMETRY); hil_state: the estimator with PX4's "
                         "quantised HIL_STATE_QUATERNION as its pose; odometry: fly on "
                         "ODOMETRY as truth (the paper's assumption 1)")
    ap.add_argument("--home", default=None,
                    help="lat,lon,alt_amsl of home (default: from the simulator's first GPS "
                         "fix, as PX4; PX4's " + HOME_ARG + " until then)")
    ap.add_argument("--sysid", type=int, default=1)
    ap.add_argument("--signing-key", default=None,
                    help="MAVLink 2 signing key file (64 hex digits or 32 raw bytes) for the GCS "
                         "link; SETUP_SIGNING writes new keys there")
    ap.add_argument("--exit-on-sim-close", action="store_true",
                    help="exit when the simulator closes the link (otherwise: reconnect)")
    ap.add_argument("--port-file", default=None, metavar="PATH",
                    help="write the GCS link's UDP port here (with --gcs-bind ...:0: the one "
                         "the kernel chose)")
    ap.add_argument("--log-dir", default="log",
                    help="flight logs: a ULog per armed flight in DIR/YYYY-MM-DD/HH_MM_SS.ulg "
                         "(PX4 SITL's layout; ground stations download them over MAVLink); "
                         "'none': no logs")
    ap.add_argument("--quiet", action="store_true",
                    help="do not print the STATUSTEXTs (arming, refusals, failsafes) on stderr")
    ap.add_argument("--verbose", action="store_true", help=argparse.SUPPRESS)  # the old default
    args = ap.parse_args(argv)
    try:
        kind, host, port = parse_endpoint(args.sim, "tcp")
        if kind != "tcp":
            raise ValueError("--sim must be tcp:HOST:PORT")
        gkind, ghost, gport = parse_endpoint(args.gcs, "udpout")
        if gkind == "tcp":
            raise ValueError("--gcs must be udpout:... or udpin:...")
        gbind = parse_host_port(args.gcs_bind, "--gcs-bind")
        api = None if args.api == "none" else parse_endpoint(args.api, "udpout")
        if api is not None and api[0] != "udpout":
            raise ValueError("--api must be udpout:HOST:PORT or none")
        abind = parse_host_port(args.api_bind, "--api-bind")
        home = tuple(float(v) for v in (args.home or HOME_ARG).split(","))
        if len(home) != 3 or not all(math.isfinite(v) for v in home):
            raise ValueError(f"--home {args.home!r}: expected lat,lon,alt_amsl")
        params = load_profile(args.profile)
        key = read_key(args.signing_key) if args.signing_key and os.path.exists(args.signing_key) else None
    except (ValueError, ProfileError, OSError) as exc:
        print(f"ftc-autopilot: {exc}", file=sys.stderr)
        return 2
    target: tuple[str, int] | None = (ghost, gport)
    if gkind == "udpin":
        target, gbind = None, (ghost, gport)
    opts = AutopilotOptions(hil=(host, port), gcs_target=target, gcs_bind=gbind,
                            api_target=None if api is None else (api[1], api[2]), api_bind=abind,
                            sysid=args.sysid,
                            home=home, home_from_sim=args.home is None, state_source=args.state_source,  # type: ignore[arg-type]
                            controller=args.controller, shapes=args.shapes,
                            verbose=args.verbose or not args.quiet,
                            exit_on_hil_close=args.exit_on_sim_close, signing_key=key,
                            signing_key_file=args.signing_key,
                            log_dir=None if args.log_dir == "none" else Path(args.log_dir))
    ap_ = Autopilot(params, opts)  # binds nothing: open() (or run()) binds the GCS sockets
    try:
        ap_.open()
    except PortInUse as exc:
        print(f"ftc-autopilot: {exc}", file=sys.stderr)
        return 2
    lifetime.write_port_file(args.port_file, ap_.links.links[0].port)  # the GCS instance's

    prepare_process(ap_)
    try:
        return ap_.run()
    finally:  # an armed exit finishes its log
        ap_.logger.close()
        ap_.logs.close()


if __name__ == "__main__":
    sys.exit(main())
