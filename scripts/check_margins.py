#!/usr/bin/env python3
"""Cross-check the output of `rpfc margins --out DIR` (one operating point) against
python-control, as a check of evaluations only (the issue's warning: python-control
0.10.2's `margin` / `stability_margins` miss crossings of discrete loops like these).

Checked, from DIR/loop.json loaded as `control.ss(a, b, c, d, dt)`:
  * L(e^{j w dt}) at every point of DIR/freq.csv (real, imag);
  * the closed-loop poles, eig(feedback(L, 1)), against margins.json;
  * |L| = 1 at every gain crossing and arg L = 180 + PM there; L real and negative with
    -20 log10 |L| = GM at every phase crossing;
  * the balanced disk margin, control.disk_margins(L, omega, skew=0), on the freq.csv
    grid (its minimum over a grid is at most rpfc's refined minimum, and close to it).

Usage: python3 scripts/check_margins.py DIR   (exit 0: agree or skipped, 1: disagree)
Skips (exit 0, a message) when python-control or numpy is not installed.
"""
import json
import sys

try:
    import numpy as np
    import control
except ImportError as e:  # pragma: no cover
    print(f"skipped: {e.name} is not installed (pip install control)")
    sys.exit(0)


def main(d):
    try:
        loop = json.load(open(f"{d}/loop.json"))
    except FileNotFoundError:
        print(f"{d}/loop.json: not the output of one feasible operating point (rpfc margins without a sweep)")
        return 2
    m = json.load(open(f"{d}/margins.json"))
    L = control.ss(np.array(loop["a"]), np.array(loop["b"]), np.array(loop["c"]), np.array(loop["d"]), loop["dt"])
    dt = loop["dt"]
    bad = []

    def ev(w):
        return complex(L(np.exp(1j * w * dt)).squeeze())

    rows = np.genfromtxt(f"{d}/freq.csv", delimiter=",", names=True)
    worst = 0.0
    for r in rows:
        want = ev(r["omega_rad_s"])
        got = complex(r["real"], r["imag"])
        worst = max(worst, abs(got - want) / max(1.0, abs(want)))
    print(f"L at {len(rows)} frequencies: largest relative difference {worst:.2e}")
    if worst > 1e-9:
        bad.append("frequency response")

    cl = np.linalg.eigvals(control.feedback(L, 1).A)
    mine = np.array([complex(p[0], p[1]) for p in m["closed_loop_poles"]])
    dist = max(min(abs(mine - p)) for p in cl)
    print(f"closed-loop poles: {len(cl)} (rpfc {len(mine)}), largest distance {dist:.2e}; stable {all(abs(cl) < 1)} (rpfc {m['stable']})")
    # a repeated pole (IOL + ESO's prefilter: a triple pole) is computed to about
    # eps^(1/3) by any eigenvalue solver
    if dist > 1e-4 or len(cl) != len(mine) or all(abs(cl) < 1) != m["stable"]:
        bad.append("closed-loop poles")

    for c in m["crossings"]["gain"]:
        l = ev(c["frequency_rad_s"])
        pm = (np.degrees(np.angle(l)) + 180.0 + 180.0) % 360.0 - 180.0
        ok = abs(abs(l) - 1) < 1e-9 and abs(((pm - c["phase_margin_deg"]) + 180) % 360 - 180) < 1e-7
        print(f"gain crossing {c['frequency_rad_s']:.4f} rad/s: |L| - 1 = {abs(l) - 1:.1e}, PM {pm:.4f} deg (rpfc {c['phase_margin_deg']:.4f}) {'ok' if ok else 'DIFFERS'}")
        if not ok:
            bad.append("gain crossing")
    for c in m["crossings"]["phase"]:
        l = ev(c["frequency_rad_s"])
        gm = -20 * np.log10(abs(l))
        ok = l.real < 0 and abs(l.imag) < 1e-9 * abs(l) and abs(gm - c["gain_margin_db"]) < 1e-7
        print(f"phase crossing {c['frequency_rad_s']:.4f} rad/s: L = {l:.6g}, GM {gm:.4f} dB (rpfc {c['gain_margin_db']:.4f}) {'ok' if ok else 'DIFFERS'}")
        if not ok:
            bad.append("phase crossing")

    dm, dgm, dpm = control.disk_margins(L, rows["omega_rad_s"], skew=0.0)
    alpha = m["disk_margin"]["alpha"]
    dgm_mine, dpm_mine = m["disk_margin"]["gain_db"][1], m["disk_margin"]["phase_deg"]
    print(
        f"disk margin on the freq.csv grid: alpha {float(dm):.6f}, DGM {float(dgm):.4f} dB, DPM {float(dpm):.4f} deg "
        f"(rpfc, refined: {alpha:.6f}, {dgm_mine:.4f} dB, {dpm_mine:.4f} deg)"
    )
    # a minimum over the grid is at least the refined minimum, and close to it
    close = lambda a, b: abs(a - b) <= 1e-3 * abs(b)
    if m["stable"] and not (alpha <= float(dm) * (1 + 1e-9) and close(float(dm), alpha)
                            and close(float(dgm), dgm_mine) and close(float(dpm), dpm_mine)):
        bad.append("disk margin")

    # for information: python-control's own margins (see the module docstring)
    try:
        gm, pm, _, wpc, wgc, _ = control.stability_margins(L)
        print(f"(python-control's stability_margins, for information: GM {20 * np.log10(gm):.2f} dB at {wpc:.2f} rad/s, "
              f"PM {pm:.2f} deg at {wgc:.2f} rad/s; rpfc: PM {m['phase_margin']['deg']:.2f} deg at "
              f"{m['phase_margin']['frequency_rad_s']:.2f} rad/s)")
    except Exception as e:  # noqa: BLE001 - information only
        print(f"(python-control's stability_margins failed: {e})")

    if bad:
        print("DISAGREE:", ", ".join(bad))
        return 1
    print("python-control agrees")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print(__doc__)
        sys.exit(2)
    sys.exit(main(sys.argv[1]))
