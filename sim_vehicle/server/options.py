"""sim-vehicle's options, its link constants and the listening socket."""

from __future__ import annotations

import socket
import sys
from dataclasses import dataclass, field
from pathlib import Path

from ftc_core import lifetime
from ftc_core.defaults import CONTROL_HZ, HOME_GEO, PHYSICS_HZ
from ftc_core.faults import Event
from ftc_core.mavlink.codec import mavlink
from sim_vehicle.simulator import InitialState

SIM_SYSID, SIM_COMPID = 1, mavlink.MAV_COMP_ID_USER1
LINK_LOST_S = 0.5  # real time: the motors are cut after this long without a command
IDLE_MAX = 0.15  # rotor command at or below which an armed vehicle on the ground is idling
SEND_STALL_S = 5.0  # an autopilot that takes no bytes for this long is taken as gone
RESEND_S = 0.25  # lockstep: wall time before a tick's state is sent again

Events = list[tuple[float, str]]  # the truth log's (simulated time, what happened)


@dataclass
class ServerOptions:
    host: str = "127.0.0.1"
    port: int = 4560
    lockstep: bool = True
    speed: float = 1.0  # simulated seconds per wall second when paced (PX4_SIM_SPEED_FACTOR)
    pace: bool = True  # lockstep: pace to the wall clock at `speed` (False: --fast)
    idle_pacing: bool = True
    ctrl_hz: float = CONTROL_HZ
    physics_hz: float = PHYSICS_HZ
    plant: str = "rigid"  # SPEC 2b: the rigid body, or the paper's Eq. 29
    seed: int = 0
    home: tuple[float, float, float] = HOME_GEO
    truth_log: Path | None = None
    init: InitialState = field(default_factory=lambda: InitialState((0.0, 0.0, 0.0), 0.0, False))
    max_sim_s: float | None = None
    exit_on_disconnect: bool = False
    verbose: bool = False
    sensors: str = "ideal"  # sensors.PRESETS
    imus: int = 1  # IMU instances (HIL_SENSOR id 0..imus-1)
    gpss: int = 1  # GPS receivers (HIL_GPS id 0..gpss-1)
    # also send the truth, as ODOMETRY at TRUTH_HZ, to this UDP address (a test's observer:
    # ftc_sitl.vehicle); None: the truth only in the log
    truth_udp: tuple[str, int] | None = None
    # the fault schedule (--events): applied at its ticks once SIM_EVT_T0 places its t = 0
    events: tuple[Event, ...] = ()
    hold: bool = False  # start held at t = 0 (SIM_HOLD_T = 0) until a ground station lets go
    port_file: str | None = None  # the bound port written here (--port-file)


def listen(o: ServerOptions) -> socket.socket | None:
    """The HIL port bound and listening, its number in o.port_file: done before the simulator
    is built (numba's start, about a second), so that an autopilot started on the port file
    builds itself meanwhile; its connection waits in the backlog. None (said) if the port
    is taken."""
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        srv.bind((o.host, o.port))
    except OSError as exc:
        srv.close()
        print(f"sim-vehicle: TCP {o.host}:{o.port} is in use ({exc.strerror}): "
              "another sim-vehicle or PX4 simulator running? choose another with --port "
              "(0: any free port)", file=sys.stderr, flush=True)
        return None
    srv.listen(1)
    srv.settimeout(0.5)
    lifetime.write_port_file(o.port_file, srv.getsockname()[1])
    return srv
