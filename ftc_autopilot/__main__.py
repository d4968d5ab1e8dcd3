"""ftc-autopilot: the fault-tolerant controller, connected to sim-vehicle and to a GCS."""

from __future__ import annotations

import argparse
import os
import sys

from ftc_autopilot.autopilot import Autopilot, AutopilotOptions
from ftc_autopilot.control.cascade import CONTROLLERS
from sim_vehicle.mavio import prepare_process
from sim_vehicle.params import ProfileError, load_profile


def parse_endpoint(text: str, default_kind: str) -> tuple[str, str, int]:
    """pymavlink-style 'udpout:HOST:PORT', 'udpin:HOST:PORT', 'tcp:HOST:PORT' or 'HOST:PORT'."""
    parts = text.split(":")
    if len(parts) == 2:
        parts = [default_kind, *parts]
    if len(parts) != 3 or parts[0] not in ("udpout", "udpin", "udp", "tcp"):
        raise ValueError(f"endpoint {text!r}: expected KIND:HOST:PORT (udpout, udpin, tcp)")
    return parts[0], parts[1], int(parts[2])


def read_key(path: str) -> bytes:
    """A signing key file: 64 hex digits, or exactly 32 raw bytes."""
    with open(path, "rb") as fh:
        raw = fh.read().strip()
    try:
        key = bytes.fromhex(raw.decode("ascii")) if len(raw) == 64 else raw
    except (UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{path}: not a signing key (64 hex digits or 32 bytes)") from exc
    if len(key) != 32:
        raise ValueError(f"{path}: a signing key is 32 bytes, got {len(key)}")
    return key


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ftc-autopilot", description=__doc__)
    ap.add_argument("--sim", default="tcp:127.0.0.1:4560", help="simulator (HIL) endpoint")
    ap.add_argument("--gcs", default="udpout:127.0.0.1:14550",
                    help="ground station: udpout:HOST:PORT (send there, answer senders) or "
                         "udpin:HOST:PORT (listen there)")
    ap.add_argument("--profile", default="quad_tw5", help="nominal vehicle model")
    ap.add_argument("--controller", choices=CONTROLLERS, default="mpso_rbf",
                    help="initial FTC_CTRL")
    ap.add_argument("--shapes", default="tuned", help="RBF shapes: tuned, grid or a YAML path")
    ap.add_argument("--state-source", choices=("odometry", "hil_state"), default="odometry")
    ap.add_argument("--home", default="47.397742,8.545594,488.0", help="lat,lon,alt_amsl")
    ap.add_argument("--sysid", type=int, default=1)
    ap.add_argument("--signing-key", default=None,
                    help="MAVLink 2 signing key file (64 hex digits or 32 raw bytes) for the GCS "
                         "link; SETUP_SIGNING writes new keys there")
    ap.add_argument("--exit-on-sim-close", action="store_true")
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args(argv)
    try:
        kind, host, port = parse_endpoint(args.sim, "tcp")
        if kind != "tcp":
            raise ValueError("--sim must be tcp:HOST:PORT")
        gkind, ghost, gport = parse_endpoint(args.gcs, "udpout")
        if gkind == "tcp":
            raise ValueError("--gcs must be udpout:... or udpin:...")
        home = tuple(float(v) for v in args.home.split(","))
        params = load_profile(args.profile)
        key = read_key(args.signing_key) if args.signing_key and os.path.exists(args.signing_key) else None
    except (ValueError, ProfileError, OSError) as exc:
        print(f"ftc-autopilot: {exc}", file=sys.stderr)
        return 2
    if gkind == "udpin":
        target, bind = (ghost, gport), (ghost, gport)
    else:
        target, bind = (ghost, gport), ("127.0.0.1" if ghost.startswith("127.") else "0.0.0.0", 0)
    opts = AutopilotOptions(hil=(host, port), gcs_target=target, gcs_bind=bind, sysid=args.sysid,
                            home=home, state_source=args.state_source,  # type: ignore[arg-type]
                            controller=args.controller, shapes=args.shapes, verbose=args.verbose,
                            exit_on_hil_close=args.exit_on_sim_close, signing_key=key,
                            signing_key_file=args.signing_key)
    ap_ = Autopilot(params, opts)

    prepare_process(ap_)
    return ap_.run()


if __name__ == "__main__":
    sys.exit(main())
