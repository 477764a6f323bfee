"""Timings of the Python package, for the README (reported, not asserted).

    python crates/rpfc-py/bench/timing.py [--cli target/release/rpfc]

1. rpfc.run(fig4, "pfc-ndo") from Python (trace arrays + metrics dict), against the Rust
   closed loop as `rpfc timing` measures it (the same loop with the online metrics).
2. Controller.step: the time per call from Python, against the Rust control step's
   median (`rpfc timing`): the difference is the Python call overhead.
3. The same fig4 run as a plain Python/NumPy loop (the reference style of a Python
   study: RK4 of the truth plant in NumPy, the controller through Controller.step), noise
   off, for scale; and how close its u comes to rpfc.run's.
"""

import argparse
import math
import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np

import rpfc

ROOT = Path(__file__).resolve().parents[3]


def best_and_median(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    times.sort()
    return times[0], times[len(times) // 2]


def rust_timing(cli, preset, controller):
    """(closed loop ms, control step median us) from `rpfc timing`."""
    out = subprocess.run(
        [str(cli), "timing", "-s", preset, "--controllers", controller, "--repeats", "200"],
        check=True, capture_output=True, text=True,
    ).stdout
    row = next(line for line in out.splitlines() if line.startswith(f"| {controller} |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    return float(cells[4]), float(cells[1])


def numpy_loop(sc, controller):
    """fig4 flown in Python: the truth plant of rpfc_sim::plant (eq 1, servo limits) in
    NumPy, RK4 sub-steps as the CLI's loop, the controller through Controller.step."""
    d = sc.to_dict()
    af, unc, dist, servo = d["airframe"], d["uncertainty"], d["disturbance"], d["servo"]
    q_dyn = 0.5 * af["rho"] * af["v"] ** 2
    k1 = 180.0 * q_dyn * af["s"] / (math.pi * af["mass"] * af["v"])
    k2 = 180.0 * q_dyn * af["s"] * af["d"] / (math.pi * af["iyy"])
    m = af["mach"]
    c1 = (1 + unc["f1"]) * k1 * np.array([af["a_n"], af["b_n"], af["c_n"] * (2 - m / 3)])
    bb1 = (1 + unc["b1"]) * k1 * af["d_n"]
    c2 = (1 + unc["f2"]) * k2 * np.array([af["a_m"], af["b_m"], af["c_m"] * (-7 + 8 * m / 3)])
    bb2 = (1 + unc["b2"]) * k2 * af["d_m"]
    inv_tau = 1.0 / ((1 + unc["tau"]) * af["tau"])
    rate, pos = servo["rate_limit"], servo["position_limit"]

    def f(x, u):
        alpha, q, delta = x
        c = np.cos(np.radians(alpha))
        poly1 = c1 @ np.array([alpha * alpha, abs(alpha), 1.0])
        poly2 = c2 @ np.array([alpha * alpha, abs(alpha), 1.0])
        ddot = np.clip(u * inv_tau + dist["d3"] - delta * inv_tau, -rate, rate)
        if (delta >= pos and ddot > 0) or (delta <= -pos and ddot < 0):
            ddot = 0.0
        return np.array([(poly1 * alpha + bb1 * delta) * c + q + dist["d1"], poly2 * alpha + bb2 * delta + dist["d2"], ddot])

    ts, n = sc.control_period, sc.steps
    sub = round(ts / sc.integration_step)
    h = ts / sub
    ctrl = rpfc.Controller(sc, controller)
    x = np.zeros(3)
    us = np.empty(n)
    for k in range(n):
        t = round(k * ts * 1e9) / 1e9
        u = ctrl.step(t, x[0], x[1], x[2])
        us[k] = u
        for _ in range(sub):
            s1 = f(x, u)
            s2 = f(x + s1 * (h / 2), u)
            s3 = f(x + s2 * (h / 2), u)
            s4 = f(x + s3 * h, u)
            x = x + (s1 + 2 * s2 + 2 * s3 + s4) * (h / 6)
            x[2] = min(max(x[2], -pos), pos)
    return us


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cli", type=Path, default=ROOT / "target" / "release" / "rpfc")
    args = ap.parse_args()
    fig4 = rpfc.Scenario.preset("fig4")
    for _ in range(20):
        rpfc.run(fig4, "pfc-ndo")  # warm up
    best, median = best_and_median(lambda: rpfc.run(fig4, "pfc-ndo"), 300)
    print(f"rpfc.run(fig4, 'pfc-ndo'): best {best * 1e3:.3f} ms, median {median * 1e3:.3f} ms")
    cli = args.cli if args.cli.exists() else shutil.which("rpfc")
    step_rust_us = None
    if cli:
        loop_ms, step_rust_us = rust_timing(cli, "fig4", "pfc-ndo")
        print(f"Rust closed loop (rpfc timing, best of 200): {loop_ms:.3f} ms -> Python/Rust {best * 1e3 / loop_ms:.2f}x")
    else:
        print("no rpfc CLI (cargo build --release -p rpfc, or --cli): Rust loop not timed")

    run = rpfc.run(fig4, "pfc-ndo")
    tr = run.trace
    meas = list(zip(tr["t"].tolist(), tr["alpha_meas"].tolist(), tr["q_meas"].tolist(), tr["delta_meas"].tolist()))

    def replay():
        c = rpfc.Controller(fig4, "pfc-ndo")
        step = c.step
        for t, a, q, d in meas:
            step(t, a, q, d)

    def empty_loop():
        for t, a, q, d in meas:
            pass

    best_step, _ = best_and_median(replay, 50)
    best_empty, _ = best_and_median(empty_loop, 50)
    per_call = (best_step - best_empty) / len(meas) * 1e6
    line = f"Controller.step (pfc-ndo): {per_call:.3f} us per call (loop overhead removed)"
    if step_rust_us is not None:
        line += f"; Rust control step median {step_rust_us:.3f} us -> Python call overhead {per_call - step_rust_us:.3f} us"
    print(line)

    quiet = fig4.replace(**{"noise.alpha": 0.0, "noise.q": 0.0, "noise.delta": 0.0, "noise.iol_eso_alpha": None})
    start = time.perf_counter()
    us = numpy_loop(quiet, "pfc-ndo")
    took = time.perf_counter() - start
    native = rpfc.run(quiet, "pfc-ndo")
    native_best, _ = best_and_median(lambda: rpfc.run(quiet, "pfc-ndo"), 50)
    print(
        f"plain Python/NumPy loop of fig4 (noise off): {took * 1e3:.0f} ms = {took / native_best:.0f}x rpfc.run; "
        f"max |u - rpfc.run's u| = {np.max(np.abs(us - native.trace['u'])):.2e} deg"
    )


if __name__ == "__main__":
    main()
