"""Broken HIL links: tracking against frame loss, latency and jitter, in real-time mode.

    python tools/link_impair.py [--duration 20] [--out docs/links.md]

A frame-level proxy sits between ftc-autopilot and sim-vehicle (real-time mode: the
simulator holds the last command and cuts the motors after 0.5 s without one). Each MAVLink
frame, in both directions, is dropped with probability `loss`, and delayed by `delay` plus
uniform jitter up to delay/2 (frames may overtake each other: reordering). The nominal helix
is flown through SITL for every setting and scored from the simulator's truth against the
autopilot's setpoints. `playout` is the fixed loop delay (SIM_ACT_DLY, 4 ms ticks) the
autopilot asked the simulator for after measuring the link, and predicted over (see
ftc_autopilot/control/predictor.py). Prints a markdown table; asserts nothing.
"""

from __future__ import annotations

import argparse
import heapq
import itertools
import select
import socket
import sys
import tempfile
import multiprocessing
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def accept_and_connect(srv: socket.socket, sim_port: int
                       ) -> tuple[socket.socket, socket.socket] | None:
    """The autopilot's connection to a proxy, and the proxy's onward one to the simulator."""
    srv.settimeout(30)
    try:
        ap, _ = srv.accept()
    except OSError:
        return None
    finally:
        srv.close()
    sim = socket.create_connection(("127.0.0.1", sim_port))
    for sock in (ap, sim):  # Nagle would hold small frames back for tens of milliseconds
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return ap, sim


class ImpairProxy:
    def __init__(self, sim_port: int, loss: float, delay_s: float, jitter_s: float,
                 rng: np.random.Generator) -> None:
        self.sim_port, self.loss, self.delay, self.jitter, self.rng = (
            sim_port, loss, delay_s, jitter_s, rng)
        self.srv = socket.socket()
        self.srv.bind(("127.0.0.1", 0))
        self.srv.listen(1)
        self.port = self.srv.getsockname()[1]
        ctx = multiprocessing.get_context("fork")
        self._dropped, self._passed = ctx.Value("q", 0), ctx.Value("q", 0)
        # per direction (0: autopilot to simulator, 1: back): frames passed on, and bytes
        # held that do not start a MAVLink 2 frame (a parse that can never go on)
        self.frames = ctx.Array("q", 2)
        self.stuck = ctx.Array("q", 2)
        self.stop = False
        # its own process: in the runner's, the ground station's parsing held the GIL for
        # milliseconds and the proxy itself became the latency under test
        self.proc = ctx.Process(target=self._run, daemon=True)
        self.proc.start()
        self.srv.close()

    @property
    def dropped(self) -> int:
        return int(self._dropped.value)

    @property
    def passed(self) -> int:
        return int(self._passed.value)

    def describe(self) -> str:
        return (f"proxy: frames up {self.frames[0]} down {self.frames[1]}, unparsable bytes "
                f"up {self.stuck[0]} down {self.stuck[1]}")

    def close(self) -> None:
        if self.proc.is_alive():
            self.proc.terminate()
        self.proc.join(timeout=5)

    def _run(self) -> None:
        pair = accept_and_connect(self.srv, self.sim_port)
        if pair is None:
            return
        ap, sim = pair
        bufs = {ap: b"", sim: b""}
        other = {ap: sim, sim: ap}
        queue: list[tuple[float, int, socket.socket, bytes]] = []
        seq = itertools.count()
        try:
            while not self.stop:
                now = time.monotonic()
                while queue and queue[0][0] <= now:
                    _, _, dst, frame = heapq.heappop(queue)
                    dst.sendall(frame)
                wait = 0.001 if not queue else max(0.0, min(0.001, queue[0][0] - now))
                r, _, _ = select.select([ap, sim], [], [], wait)
                for s in r:
                    data = s.recv(65536)
                    if not data:
                        return
                    buf = bufs[s] + data
                    i = 0
                    while len(buf) - i >= 12 and buf[i] == 0xFD:
                        size = 12 + buf[i + 1] + (13 if buf[i + 2] & 1 else 0)
                        if len(buf) - i < size:
                            break
                        frame = buf[i:i + size]
                        i += size
                        if self.rng.random() < self.loss:
                            self._dropped.value += 1
                            continue
                        self._passed.value += 1
                        self.frames[0 if s is ap else 1] += 1
                        t = time.monotonic() + self.delay + self.rng.uniform(0.0, self.jitter)
                        heapq.heappush(queue, (t, next(seq), other[s], frame))
                    bufs[s] = buf[i:]
                    if bufs[s][:1] not in (b"", b"\xfd"):
                        self.stuck[0 if s is ap else 1] = len(bufs[s])
        except OSError:
            return
        finally:
            ap.close()
            sim.close()


def fly(loss: float, delay_s: float, duration: float, seed: int) -> dict:
    from ftc_autopilot.reference import Helix
    from ftc_sitl.metrics import score
    from ftc_sitl.scenario import load_scenario
    from ftc_sitl.sitl import run_sitl

    sc = load_scenario(MISSIONS / "nominal.yaml")
    h = sc.helix
    sc = replace(sc, duration_s=duration, helix=Helix(h.radius_m, h.omega_rad_s, h.z0_m,
                                                      h.climb_m_s, h.yaw_rad, duration))
    rng = np.random.default_rng(seed)
    proxies: list[ImpairProxy] = []

    def via(port: int) -> int:
        proxies.append(ImpairProxy(port, loss, delay_s, delay_s / 2.0, rng))
        return proxies[-1].port

    try:
        with tempfile.TemporaryDirectory() as d:
            log = run_sitl(sc, "mpso_rbf", Path(d), realtime=True, hil_via=via)
            with np.load(Path(d) / "truth.npz") as z:  # the playout the autopilot asked for
                sets = [str(e) for e in z["event_text"] if str(e).startswith("SIM_ACT_DLY")]
        m = score(log, None)
        out = {"crashed": m.crashed, "rmse": m.rmse_settled, "max": m.max_pos_err_after,
               "cause": m.crash_cause,
               "playout": int(float(sets[-1].split("=")[1])) if sets else 0}
    except Exception as exc:  # a flight that could not complete is a result, not a crash here
        said = "; ".join(p.describe() for p in proxies)  # what the link did meanwhile
        out = {"crashed": True, "rmse": float("nan"), "max": float("nan"),
               "cause": f"{exc} ({said})"}
    finally:
        for p in proxies:
            p.close()
    p = proxies[0] if proxies else None
    out["dropped"] = (p.dropped / max(1, p.dropped + p.passed)) if p else float("nan")
    out.setdefault("playout", 0)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    settings = ([(x, 0.0) for x in (0.0, 0.05, 0.10, 0.20, 0.40)]
                + [(0.0, d) for d in (0.010, 0.020, 0.050, 0.100)] + [(0.10, 0.020)])
    lines = ["| frame loss | delay (ms) | jitter (ms) | measured drop | playout (ticks) | result "
             "| RMSE 5 s-end (m) | max err (m) |", "|---|---|---|---|---|---|---|---|"]
    for loss, delay in settings:
        r = fly(loss, delay, args.duration, args.seed)
        if r["crashed"]:
            res = "CRASH / lost"
        elif not r["rmse"] < 0.05:
            res = "flying, tracking lost"
        else:
            res = "flown"
        lines.append(f"| {loss:.0%} | {delay * 1e3:.0f} | {delay * 5e2:.0f} | {r['dropped']:.1%} | "
                     f"{r['playout']} | {res} | {r['rmse']:.4f} | {r['max']:.4f} |")
        print(lines[-1], flush=True)
    text = "\n".join(lines)
    if args.out:
        Path(args.out).write_text(
            "# Broken HIL links: loss, latency, jitter (real-time mode)\n\n"
            f"`python tools/link_impair.py --duration {args.duration:g} --seed {args.seed} "
            f"--out {args.out}`: nominal helix A, {args.duration:g} s, frame-level impairment in "
            "both directions.\n\n" + text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
