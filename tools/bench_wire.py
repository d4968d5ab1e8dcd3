"""The hot messages' codec (ftc_core.mavlink.wire) against pymavlink's, side by side in one run.

    python tools/bench_wire.py                 # per frame, and a whole SITL tick's frames
    python tools/bench_wire.py --flights 3     # also the main job as the README types it

Per frame: pack (Codec.pack) and parse (Codec.feed) of HIL_SENSOR, HIL_GPS, ODOMETRY and
HIL_ACTUATOR_CONTROLS, each way (``Codec(hot=False)`` is pymavlink alone), the median of
--repeat timings of --n calls. Per tick: what one lockstep tick of the main job carries on
the simulator link (the simulator packs a HIL_SENSOR and, at 10 Hz of 250, a HIL_GPS, the
autopilot parses them; it packs one HIL_ACTUATOR_CONTROLS, the simulator parses it).
--flights N: `ftc-sitl run missions/motor_degraded.yaml --sensors px4_gazebo` N times each
way, alternating (FTC_WIRE=pymavlink in the environment is the baseline), with each
command's wall time, its armed lockstep tick and the largest process's peak RSS. Prints
figures; asserts nothing (a shared machine: compare the ratios).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def frames() -> dict[str, object]:
    from ftc_core.mavlink.codec import mavlink as M

    nan = float("nan")
    return {
        "HIL_SENSOR": M.MAVLink_hil_sensor_message(
            123456789, 0.11, -0.21, -9.79, 0.012, -0.023, 0.034, 0.21, 0.01, 0.43, 1012.9,
            0.0, 12.3, 20.0, 0x1FFF, 0),
        "HIL_GPS": M.MAVLink_hil_gps_message(123456789, 3, 473977420, 85455940, 488123, 30, 40,
                                             12, 10, -5, 2, 9000, 12, 0, 0),
        "ODOMETRY": M.MAVLink_odometry_message(
            123456789, 1, 8, 1.5, -2.25, -3.0, [0.99, 0.01, -0.02, 0.1], 0.5, -0.25, 0.1,
            0.01, -0.02, 0.03, [nan] * 21, [nan] * 21, 0, 0, 100),
        "HIL_ACTUATOR_CONTROLS": M.MAVLink_hil_actuator_controls_message(
            123456789, [0.51, 0.52, 0.49, 0.5] + [0.0] * 12, 1, 0),
    }


def per_frame(n: int, repeat: int) -> dict[tuple[str, bool], tuple[float, float]]:
    """(message, hot) -> (pack us, parse us), medians."""
    from ftc_core.mavlink.codec import Codec

    out = {}
    for name, msg in frames().items():
        for hot in (False, True):
            tx, rx = Codec(1, 1, hot=hot), Codec(1, 1, hot=hot)
            frame = tx.pack(msg)
            pack = _median_us(lambda tx=tx, m=msg: tx.pack(m), n, repeat)
            feed = _median_us(lambda rx=rx, f=frame: rx.feed(f), n, repeat)
            out[(name, hot)] = (pack, feed)
    return out


def _median_us(call: object, n: int, repeat: int) -> float:
    """The median over ``repeat`` timings of ``n`` calls, in us per call."""
    return statistics.median(timeit.repeat(call, number=n, repeat=repeat)) / n * 1e6  # type: ignore[arg-type]


def main_job(flights: int) -> dict[bool, list[tuple[float, float, int, int]]]:
    from tools.benchmarks import sitl_armed_factor

    got: dict[bool, list[tuple[float, float, int, int]]] = {False: [], True: []}
    for _ in range(flights):
        for hot in (False, True):
            env = {} if hot else {"FTC_WIRE": "pymavlink"}
            got[hot].append(sitl_armed_factor(ROOT, "px4_gazebo", "missions/motor_degraded.yaml",
                                              env=env))
            factor, wall, rss, tick = got[hot][-1]
            print(f"  {'struct   ' if hot else 'pymavlink'}  {wall:6.1f} s whole command, "
                  f"armed tick {tick} us ({factor:.1f}x), peak RSS {rss} MiB", flush=True)
    return got


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=20000, help="calls per timing")
    ap.add_argument("--repeat", type=int, default=5, help="timings per figure (the median)")
    ap.add_argument("--flights", type=int, default=0, help="main-job flights each way")
    args = ap.parse_args(argv)
    got = per_frame(args.n, args.repeat)
    print("| message | pack: pymavlink / struct (us) | parse: pymavlink / struct (us) |")
    print("|---|---|---|")
    for name in frames():
        (p0, f0), (p1, f1) = got[(name, False)], got[(name, True)]
        print(f"| {name} | {p0:.2f} / {p1:.2f} ({p0 / p1:.1f}x) | "
              f"{f0:.2f} / {f1:.2f} ({f0 / f1:.1f}x) |")
    # one main-job tick on the simulator link: its IMU packed and parsed, its GPS at 10 Hz of
    # 250 Hz, one actuator command packed and parsed
    weights = {"HIL_SENSOR": 1.0, "HIL_GPS": 10 / 250, "HIL_ACTUATOR_CONTROLS": 1.0}
    tick = {hot: sum(w * sum(got[(name, hot)]) for name, w in weights.items())
            for hot in (False, True)}
    print(f"\none main-job tick's frames on the simulator link: pymavlink {tick[False]:.1f} us, "
          f"struct {tick[True]:.1f} us ({tick[False] / tick[True]:.1f}x less)")
    if args.flights:
        print(f"\nthe main job, {args.flights} flights each way, alternating:")
        runs = main_job(args.flights)
        med = {hot: (statistics.median(r[1] for r in runs[hot]),
                     statistics.median(r[3] for r in runs[hot]),
                     max(r[2] for r in runs[hot])) for hot in runs}
        (w0, t0, m0), (w1, t1, m1) = med[False], med[True]
        print(f"medians: whole command {w0:.1f} s -> {w1:.1f} s ({w0 / w1:.2f}x), armed tick "
              f"{t0:.0f} -> {t1:.0f} us ({t0 / t1:.2f}x); peak RSS {m0} / {m1} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
