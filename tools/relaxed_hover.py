"""The relaxed-hover solver's answers (ftc_core.relaxed): for each profile and each rotor
lost, the spin, the primary axis, the thrusts and the most-loaded rotor's share, or why
there is none; and Mueller & D'Andrea's published equilibrium redone.

    python tools/relaxed_hover.py [--profiles quad_tw5,quad_tw2,quad_tw5_aero]

Markdown, the tables of docs/rotor_loss.md's solver section.
"""

from __future__ import annotations

import argparse
import math
import sys


def main(argv: list[str] | None = None) -> int:
    from ftc_core.relaxed import SPIN_MAX_RAD_S, plant_residual, relaxed_hover
    from ftc_core.vehicle import VehicleParams, load_profile

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--profiles", default="quad_tw5,quad_tw2,quad_tw5_aero")
    args = ap.parse_args(argv)
    print(f"Spin bound {SPIN_MAX_RAD_S:.1f} rad/s (60 % of a 2000 deg/s gyro); the free "
          "parameters chosen for the least loaded most-loaded rotor.\n")
    print("| profile | lost | feasible | spin rad/s | body rates (p, q, r) | axis n | "
          "thrusts N | most loaded | plant residual |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.profiles.split(","):
        p = load_profile(name)
        for rotor in (1, 2, 3, 4):
            h = relaxed_hover(p, (rotor,))
            res = max(abs(v) for v in plant_residual(p, h.omega_body, h.rotor_speed))
            om = ", ".join(f"{v:+.2f}" for v in h.omega_body)
            n = ", ".join(f"{v:+.3f}" for v in h.axis_body)
            f = ", ".join(f"{v:.2f}" for v in h.thrust_n)
            ok = "yes" if h.feasible else f"no: {h.reason}"
            print(f"| {name} | {rotor} | {ok} | {h.spin_rad_s:.2f} | ({om}) | ({n}) | [{f}] | "
                  f"{100 * h.load:.0f} % | {res:.1e} |")
    p = load_profile("quad_tw5")
    free = relaxed_hover(p, (1,), spin_max_rad_s=1e3)
    print(f"\nUnbounded (quad_tw5, rotor 1 lost): spin {free.spin_rad_s:.1f} rad/s, the "
          f"most-loaded rotor at {100 * free.load:.0f} % (the bound: "
          f"{relaxed_hover(p, (1,)).spin_rad_s:.1f} rad/s at "
          f"{100 * relaxed_hover(p, (1,)).load:.0f} %).")
    b, kappa = 6.41e-6, 1.69e-2
    hb = VehicleParams("hummingbird", 0.5, 0.17, 3.2e-3, 3.2e-3, 5.5e-3, 0, 0, 0, 0, 0, 0,
                       b, kappa * b, 1.5e-5, math.sqrt(3.8 / b), 0.015, 9.81,
                       rot_damping=(0.0, 0.0, 2.75e-3))
    h = relaxed_hover(hb, (3,), ratio=0.5)
    print("\nMueller & D'Andrea, ICRA 2014, Sec. V (their propeller 4 lost = this layout's "
          "rotor 3; their q = our p), rho = 0.5:\n")
    print("| | beside (N) | opposite (N) | p | q | r (rad/s) | n_z |")
    print("|---|---|---|---|---|---|---|")
    print("| published | 2.05 | 1.02 | 5.69 (their q) | 0 (their p) | 18.89 | 0.958 |")
    print(f"| solver | {h.thrust_n[1]:.3f} | {h.thrust_n[0]:.3f} | {abs(h.omega_body[0]):.3f} | "
          f"{abs(h.omega_body[1]):.3f} | {h.omega_body[2]:.3f} | {h.axis_body[2]:.4f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
