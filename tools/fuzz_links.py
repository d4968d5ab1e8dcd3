"""Hostile input against both processes, both links; prints the robustness table.

    python tools/fuzz_links.py [--per-class 200] [--seed 1] [--out docs/robustness.md]

Starts sim-vehicle and ftc-autopilot with a byte-level proxy on the HIL link, flies the gust
helix, and while it flies sends each class of hostile input: on the GCS link from a second
ground station, on the HIL link injected by the proxy in both directions. For every class it
reports how many were sent, how many were refused (an error ACK, a refusing PARAM_VALUE or
MISSION_ACK) or ignored, whether a process died, whether the vehicle's state changed
(parameters, mission, arming, mode) and whether the mission kept flying. Seeded and bounded.
"""

from __future__ import annotations

import argparse
import math
import select
import socket
import struct
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

import ftc_core.mavlink.codec  # noqa: F401,E402 (sets MAVLINK20 before pymavlink is imported)
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v10 import common as mav1  # noqa: E402

from ftc_sitl.report import write_section  # noqa: E402

M = mavutil.mavlink
MISSIONS = Path(__file__).resolve().parents[1] / "missions"
HOLD_ABOVE = 2000  # frames per class beyond which the vehicle holds instead of flying the helix


class HilProxy:
    """TCP proxy between autopilot and simulator that can inject frames both ways."""

    def __init__(self, sim_port: int) -> None:
        self.sim_port = sim_port
        self.srv = socket.socket()
        self.srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.srv.bind(("127.0.0.1", 0))
        self.srv.listen(1)
        self.port = self.srv.getsockname()[1]
        self.to_sim: list[bytes] = []
        self.to_ap: list[bytes] = []
        self.lock = threading.Lock()
        self.stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def inject(self, data: bytes, to_sim: bool) -> None:
        with self.lock:
            (self.to_sim if to_sim else self.to_ap).append(data)

    def close(self) -> None:
        self.stop = True
        self.thread.join(timeout=5)
        self.srv.close()

    def _run(self) -> None:
        try:
            from tools.link_impair import accept_and_connect
        except ImportError:  # run as a script: tools/ is sys.path[0]
            from link_impair import accept_and_connect  # type: ignore[no-redef]

        pair = accept_and_connect(self.srv, self.sim_port)
        if pair is None:
            return
        ap, sim = pair
        peers = {ap: sim, sim: ap}
        while not self.stop:
            r, _, _ = select.select([ap, sim], [], [], 0.05)
            for s in r:
                try:
                    data = s.recv(65536)
                except OSError:
                    data = b""
                if not data:
                    self.stop = True
                    break
                out = peers[s]
                with self.lock:
                    # hostile frames go in between whole writes of the real stream
                    extra = self.to_sim if out is sim else self.to_ap
                    pending, extra[:] = list(extra), []
                out.sendall(data + b"".join(pending))
        for s in (ap, sim):
            s.close()


@dataclass
class ClassResult:
    name: str
    link: str
    sent: int = 0
    refused: int = 0
    ignored: int = 0  # sent, and neither refused nor accepted: no answer
    accepted: int = 0  # answered ACCEPTED: hostile input taken as a command (must stay 0)
    state_changed: bool = False
    notes: list[str] = field(default_factory=list)

    def mission_ack(self, ack) -> None:  # noqa: ANN001
        """A MISSION_ACK answering one of this class's messages (None: no answer)."""
        if ack is not None:
            self.accepted += ack.type == M.MAV_MISSION_ACCEPTED
            self.refused += ack.type != M.MAV_MISSION_ACCEPTED

    def tally(self) -> None:
        """What was neither refused nor accepted was ignored."""
        self.ignored = max(0, self.sent - self.refused - self.accepted)


def frames_gcs(rng: np.random.Generator, n: int) -> dict[str, list[bytes | Callable]]:
    """Hostile inputs for the GCS link, by class (bytes, or (message, expected) builders)."""
    enc = M.MAVLink(None, srcSystem=250, srcComponent=190)
    good = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
    v1 = mav1.MAVLink(None, srcSystem=250, srcComponent=190)
    out: dict[str, list] = {}
    out["random bytes"] = [rng.bytes(int(rng.integers(1, 300))) for _ in range(n)]
    base = good.pack(enc)
    flips = []
    for _ in range(n):
        b = bytearray(good.pack(enc))
        i = int(rng.integers(0, len(b)))
        b[i] ^= 1 << int(rng.integers(0, 8))
        flips.append(bytes(b))
    out["bit-flipped frames"] = flips
    out["truncated frames"] = [base[: int(rng.integers(1, len(base) - 1))] for _ in range(n)]
    bad = []
    for _ in range(n):
        b = bytearray(good.pack(enc))
        b[-1] ^= 0xFF
        bad.append(bytes(b))
    out["bad CRC"] = bad
    out["MAVLink 1 frames"] = [mav1.MAVLink_command_long_message(
        1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0).pack(v1) for _ in range(n)]
    unk = []
    for _ in range(n):
        payload = rng.bytes(20)
        hdr = struct.pack("<BBBBBBB", 0xFD, len(payload), 0, 0, 0, 250, 190) + (
            int(rng.integers(20000, 2**24)).to_bytes(3, "little"))
        unk.append(hdr + payload + rng.bytes(2))
    out["unknown message ids"] = unk
    out["other systems"] = [M.MAVLink_command_long_message(
        int(rng.integers(2, 255)), 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0,
        0).pack(enc) for _ in range(n)]
    specials = [float("nan"), float("inf"), -float("inf")]
    cmds = [M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_DO_SET_MODE,
            M.MAV_CMD_INJECT_FAILURE, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAV_CMD_NAV_LAND,
            M.MAV_CMD_MISSION_START, M.MAV_CMD_DO_SET_MISSION_CURRENT]
    # non-finite where the command needs a number (its required params), or infinity anywhere
    # (NaN past the required params means "default" in MAVLink and is not hostile)
    from ftc_autopilot.services.commands import COMMANDS

    nanc = []
    for k in range(n):
        cmd = cmds[k % len(cmds)]
        need = COMMANDS[cmd][1]
        p = [0.0] * 7
        if need and k % 2:
            p[k % need] = specials[k % 2]  # NaN or inf in a required param
        else:
            p[k % 7] = specials[1 + k % 2]  # +-inf anywhere
        nanc.append(M.MAVLink_command_long_message(1, 1, cmd, 0, *p).pack(enc))
    out["NaN/inf COMMAND_LONG"] = nanc
    names = [b"FTC_TKO_ALT", b"FTC_Z_G1", b"SIM_MASS_MUL", b"SIM_ENGINE_MUL", b"FTC_CTRL"]
    out["NaN/inf PARAM_SET"] = [M.MAVLink_param_set_message(
        1, 1, names[k % len(names)], specials[k % 3], M.MAV_PARAM_TYPE_REAL32).pack(enc)
        for k in range(n)]
    out["bad parameter names"] = [M.MAVLink_param_set_message(
        1, 1, (b"NO_SUCH_%d" % k) if k % 2 else rng.bytes(16).replace(b"\x00", b"A"), 1.0,
        M.MAV_PARAM_TYPE_REAL32).pack(enc) for k in range(n)]
    return out


def nan_items(n: int) -> list:
    specials = [float("nan"), float("inf"), -float("inf")]
    out = []
    for k in range(n):
        p = [1.0, 2.0, 0.0, 0.0, 3.0]
        i = k % 5
        p[i] = specials[k % 3] if i == 4 else specials[1 + k % 2]  # NaN z, or +-inf anywhere
        out.append(M.MAVLink_mission_item_int_message(
            1, 1, 0, M.MAV_FRAME_LOCAL_ENU, M.MAV_CMD_NAV_WAYPOINT, 0, 1, p[0], p[1], p[2], p[3],
            10000, 0, p[4], 0))
    return out


def snapshot(g, names: list[str] | None = None) -> dict:  # noqa: ANN001
    """Parameters (read one by one: a streamed list can lose datagrams), mission, arming, mode."""
    names = names or sorted(g.param_list(timeout=5.0))
    params = {n: g.param_get(n) for n in names}
    items = g.download()
    hb = g.recv("HEARTBEAT", 5, lambda m: m.autopilot != M.MAV_AUTOPILOT_INVALID)
    return {"params": params, "mission": [(i.seq, i.command, i.x, i.y, i.z) for i in items],
            "armed": bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED),
            "mode": hb.custom_mode}


def run(per_class: int, seed: int, workdir: Path) -> tuple[list[ClassResult], dict]:
    from ftc_core.mavlink.modes import Mode
    from ftc_autopilot.reference import Helix
    from ftc_sitl.gcs import Gcs, helix_mission
    from ftc_sitl.scenario import load_scenario
    from ftc_sitl.sitl import Processes
    from ftc_core.mavlink.codec import Codec

    rng = np.random.default_rng(seed)
    sc = load_scenario(MISSIONS / "gust.yaml")
    h = sc.helix
    sc = replace(sc, helix=Helix(h.radius_m, h.omega_rad_s, h.z0_m, h.climb_m_s, h.yaw_rad, 200.0))
    gcs = Gcs.open("udpin:127.0.0.1:0")
    proxy: HilProxy | None = None

    def via(sim_port: int) -> int:
        nonlocal proxy
        proxy = HilProxy(sim_port)
        return proxy.port

    procs = Processes(workdir, "quad_tw5", "mpso_rbf", hil_via=via)
    results: list[ClassResult] = []
    crashes = {}
    failsafes: list[str] = []
    try:
        procs.start(gcs.local_port)
        gcs.wait_heartbeat()
        assert gcs.upload(helix_mission(sc)) == M.MAV_MISSION_ACCEPTED
        gcs.set_mode(Mode.MISSION)
        gcs.arm()
        gcs.wait_sim_time(gcs.t_sim + 15.0)
        if per_class > HOLD_ABOVE:
            # a long run outlasts any helix (lockstep runs ~10x real time): hold position
            # and fuzz a hovering vehicle instead of a climbing one
            gcs.set_mode(Mode.LOITER)
            gcs.wait_sim_time(gcs.t_sim + 2.0)
        before = snapshot(gcs)
        hostile = Gcs.open(f"udpout:127.0.0.1:{procs.ap_gcs_port}", source_system=250)
        hostile.wait_heartbeat()
        sock = hostile.conn.port
        addr = ("127.0.0.1", procs.ap_gcs_port)
        for name, frames in frames_gcs(rng, per_class).items():
            res = ClassResult(name, "GCS")
            for f in frames:
                sock.sendto(f, addr)
                res.sent += 1
                if res.sent % 10 == 0:
                    hostile.recv(None, 0.005)
                    gcs.recv(None, 0.005)  # the operator's GCS stays alive meanwhile
            _tally(hostile, res, 1.0)
            gcs.recv(None, 0.01)
            results.append(res)
        # mission protocol abuse
        res = ClassResult("NaN/inf MISSION_ITEM_INT", "GCS")
        for it in nan_items(per_class):
            hostile.conn.mav.mission_count_send(1, 1, 1, M.MAV_MISSION_TYPE_MISSION)
            hostile.recv("MISSION_REQUEST_INT", 1)
            hostile.conn.mav.send(it)
            res.sent += 1
            res.mission_ack(hostile.recv("MISSION_ACK", 1))
            gcs.recv(None, 0.002)
        res.tally()
        results.append(res)
        res = ClassResult("absurd mission counts (0, 65535)", "GCS")
        for k in range(per_class):
            hostile.conn.mav.mission_count_send(1, 1, 0 if k % 2 else 65535, M.MAV_MISSION_TYPE_MISSION)
            res.sent += 1
            res.mission_ack(hostile.recv("MISSION_ACK", 1))
            gcs.recv(None, 0.002)
        res.tally()
        results.append(res)
        res = ClassResult("duplicate / out-of-range sequence numbers", "GCS")
        for k in range(per_class):
            seq = [0, 999, 65535][k % 3]
            hostile.conn.mav.send(M.MAVLink_mission_item_int_message(
                1, 1, seq, M.MAV_FRAME_LOCAL_ENU, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 0, 0,
                1.0, 0))
            hostile.conn.mav.mission_request_int_send(1, 1, 60000 + k % 5536, M.MAV_MISSION_TYPE_MISSION)
            res.sent += 2
            res.mission_ack(hostile.recv("MISSION_ACK", 0.5))
            gcs.recv(None, 0.002)
        res.tally()
        results.append(res)
        # the HIL link, both ways
        enc_ap = Codec(1, 1)
        enc_sim = Codec(1, 51)
        hil = {
            "NaN/inf HIL_ACTUATOR_CONTROLS -> sim": lambda k: enc_ap.pack(
                M.MAVLink_hil_actuator_controls_message(0, [float("nan") if k % 2 else float("inf")] * 16,
                                                        129, 1)),
            "NaN/inf ODOMETRY -> autopilot": lambda k: enc_sim.pack(M.MAVLink_odometry_message(
                10**12 + k, 1, 12, float("nan"), 0, 0, [1, 0, 0, 0], 0, 0, float("inf"), 0, 0, 0,
                [float("nan")] * 21, [float("nan")] * 21, 0, 0, 100)),
            "NaN/inf HIL_SENSOR -> autopilot": lambda k: enc_sim.pack(M.MAVLink_hil_sensor_message(
                10**12 + k, *([float("nan")] * 13), 0x1FFF, 0)),
            "random bytes -> both": lambda k: rng.bytes(int(rng.integers(1, 200))),
        }
        for name, make in hil.items():
            res = ClassResult(name, "HIL")
            for k in range(per_class):
                proxy.inject(make(k), to_sim="sim" in name or (name.startswith("random") and k % 2 == 0))
                res.sent += 1
                if k % 10 == 0:
                    gcs.recv(None, 0.01)
            res.ignored = res.sent  # nothing answers on the HIL link: dropped and counted
            results.append(res)
        # a fresh ground station for the "after" picture: the first one has a socket full of
        # telemetry it did not read while the fuzzing ran
        checker = Gcs.open(f"udpout:127.0.0.1:{procs.ap_gcs_port}", source_system=249)
        checker.wait_heartbeat()
        after = snapshot(checker, sorted(before["params"]))
        failsafes = [t for t in gcs.texts if "ailsafe" in t or "EMERGENCY" in t]
        changed = {k for k in before if before[k] != after[k]}
        for r in results:
            r.state_changed = bool(changed)
        crashes = {"sim-vehicle": procs.sim.poll(), "ftc-autopilot": procs.ap.poll()}
        failsafes = failsafes + [t for t in checker.texts if "ailsafe" in t]
        hostile.close()
        checker.wait_sim_time(checker.t_sim + 5.0)  # and it still flies
        checker.close()
    finally:
        procs.stop()
        gcs.close()
        if proxy is not None:
            proxy.close()
    with np.load(procs.truth_path) as z:
        t, x, armed = z["t_s"], z["x"], z["armed"]
    flying = armed[-1] > 0.5 and x[-1, 4] > 0.5
    diff = [k for k in before.get("params", {}) if before["params"][k] != after["params"].get(k)]
    summary = {"failsafes": failsafes, "crashes": crashes, "changed": sorted(changed) + diff, "flying": bool(flying),
               "max_tilt_deg": float(np.degrees(np.abs(x[:, [6, 8]]).max())),
               "sim_s": float(t[-1]), "held": per_class > HOLD_ABOVE}
    return results, summary


def _tally(g, res: ClassResult, wait_s: float, quiet_s: float = 0.4) -> None:  # noqa: ANN001
    """The answers to a class's frames, until quiet_s passes without one (the autopilot
    answers within its loop's millisecond) or wait_s in all."""
    end = time.monotonic() + wait_s
    heard = time.monotonic()
    while time.monotonic() < end and time.monotonic() - heard < quiet_s:
        m = g.recv(["COMMAND_ACK", "PARAM_VALUE", "MISSION_ACK"], 0.05)
        if m is None:
            continue
        heard = time.monotonic()
        if m.get_type() == "COMMAND_ACK":
            if m.result == M.MAV_RESULT_ACCEPTED:
                res.accepted += 1
            else:
                res.refused += 1
        elif m.get_type() == "PARAM_VALUE" and math.isfinite(m.param_value):
            res.refused += 1  # the unchanged value comes back: the set was refused
        elif m.get_type() == "MISSION_ACK":
            res.mission_ack(m)
    res.tally()


def table(results: list[ClassResult], summary: dict) -> str:
    crashed = [k for k, v in summary["crashes"].items() if v is not None]
    lines = ["| link | class | sent | refused | ignored | process crashes | state changed | mission kept flying |",
             "|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r.link} | {r.name} | {r.sent} | {r.refused} | {r.ignored} | {len(crashed)} | "
                     f"{'yes' if r.state_changed else 'no'} | {'yes' if summary['flying'] else 'NO'} |")
    lines.append("")
    lines.append(f"Processes that died: {', '.join(crashed) or 'none'}. State compared before and "
                 f"after (parameters, mission, arming, mode): "
                 f"{'changed: ' + ', '.join(summary['changed']) if summary['changed'] else 'unchanged'}. "
                 f"Largest tilt during the run {summary['max_tilt_deg']:.1f} deg; "
                 f"{summary['sim_s']:.0f} s simulated. Failsafes triggered: "
                 f"{'; '.join(summary['failsafes']) or 'none'}."
                 + (" The vehicle flew 15 s of the gust helix, then held position (LOITER)"
                    " while the run lasted." if summary.get("held") else ""))
    accepted = [f"{r.name} {r.accepted}" for r in results if r.accepted]
    lines.append("")
    lines.append("Answered ACCEPTED (counted neither refused nor ignored): "
                 + (", ".join(accepted) or "none")
                 + ". The MAVLink 1 frames are valid commands in the older framing (ARM of the"
                   " armed vehicle); any other class answered ACCEPTED is hostile input taken as"
                   " a command.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--per-class", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=None, help="also write the table (markdown) here")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        results, summary = run(args.per_class, args.seed, Path(d))
    text = table(results, summary)
    print(text)
    if args.out:
        write_section(args.out, "fuzz_links",
                      "## Hostile input while flying\n\n"
                      f"`python tools/fuzz_links.py --per-class {args.per_class} --seed {args.seed} "
                      f"--out {args.out}`\n\n" + text, title="Robustness")
    ok = not summary["changed"] and summary["flying"] and all(
        v is None for v in summary["crashes"].values())
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
