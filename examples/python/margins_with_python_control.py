"""rpfc's stability margins, handed to python-control.

Notebook style (each `# %%` is a cell). Runs in CI: `python examples/python/margins_with_python_control.py`.

`rpfc.margins(scenario, controller, alpha)` settles the noise-free closed loop at the
constant command `alpha`, linearizes it at the plant input from the real code (the truth
plant over one control period and the controller's real `update`, every internal state),
and computes the exact frequency response and the margins. `m.loop = (a, b, c, d, dt)` is
that discrete loop L(z) (input: the plant input, deg; output: minus the command, deg), so
`control.ss(*m.loop)` is python-control's view of it and `control.feedback(L, 1)` the
closed loop. Here python-control checks rpfc's numbers independently, then takes over.
"""

# %% the margins of the four controllers on fig2 (+30 % uncertainties) at alpha = 0
import control
import numpy as np

import rpfc

fig2 = rpfc.Scenario.preset("fig2")


def fmt(v, scale=1.0, width=7):
    """A margin, or '-' where there is none (e.g. no gain margin below 0 dB)."""
    return f"{v * scale:{width}.2f}" if v is not None else f"{'-':>{width}s}"


print("controller | states | GM low / high (dB) | PM (deg) | delay margin (ms) | disk margin (dB, deg)")
results = {}
for name in rpfc.controllers():
    m = rpfc.margins(fig2, name, alpha=0.0)
    results[name] = m
    g, p, d, k = m.margins["gain_margin"], m.margins["phase_margin"], m.margins["delay_margin"], m.margins["disk_margin"]
    print(
        f"{name:10s} | {len(m.states):6d} | {fmt(g['lower_db'])} / {fmt(g['upper_db'], width=6)}    | {fmt(p['deg'], width=8)} | "
        f"{fmt(d['s'], 1e3, 17)} | ±{fmt(k['gain_db'][1], width=0)}, {fmt(k['phase_deg'], width=0)}"
    )


# %% python-control checks rpfc: closed-loop poles, the crossings, the disk margin
def check(m):
    L = control.ss(*m.loop)
    dt = L.dt

    def at(w):
        return complex(L(np.exp(1j * w * dt)).squeeze())

    cl = np.linalg.eigvals(control.feedback(L, 1).A)
    mine = np.array([complex(re, im) for re, im in m.margins["closed_loop_poles"]])
    pole_gap = max(min(abs(mine - p)) for p in cl)
    assert bool(np.all(abs(cl) < 1)) == m.margins["stable"]
    worst = 0.0
    for c in m.margins["crossings"]["gain"]:  # |L| = 1, and the phase margin there
        l = at(c["frequency_rad_s"])
        pm = (np.degrees(np.angle(l)) + 360.0) % 360.0 - 180.0
        worst = max(worst, abs(abs(l) - 1), abs(((pm - c["phase_margin_deg"]) + 180) % 360 - 180) / 180)
    for c in m.margins["crossings"]["phase"]:  # L real and negative, and the gain margin there
        l = at(c["frequency_rad_s"])
        worst = max(worst, abs(l.imag) / abs(l), abs(-20 * np.log10(abs(l)) - c["gain_margin_db"]) / 100)
    omega = np.logspace(-1, np.log10(np.pi / dt), 4000)
    dm, _, _ = control.disk_margins(L, omega, skew=0.0)
    disk = m.margins["disk_margin"]["alpha"]
    return pole_gap, worst, float(dm), disk


print("\ncontroller | closed-loop poles: largest gap | crossings: worst error | disk alpha: python-control grid / rpfc")
for name, m in results.items():
    pole_gap, worst, dm, disk = check(m)
    print(f"{name:10s} | {pole_gap:30.1e} | {worst:22.1e} | {dm:.6f} / {disk:.6f}")
    # a repeated pole (IOL + ESO's prefilter) is computed to about eps^(1/3) by any solver
    assert pole_gap < 1e-4 and worst < 1e-7
    assert disk <= dm * (1 + 1e-9) and abs(dm - disk) < 1e-3 * disk  # a grid minimum >= the refined one

# %% python-control takes over: sensitivity peak and closed-loop bandwidth of PFC + NDO
L = control.ss(*results["pfc-ndo"].loop)
S = control.feedback(1, L)  # input sensitivity at the plant input
omega = np.logspace(-1, np.log10(np.pi / L.dt), 3000)
resp = control.frequency_response(S, omega)
peak = np.max(resp.magnitude)
print(f"\nPFC + NDO on fig2: max |S| = {peak:.3f} ({20 * np.log10(peak):.2f} dB) at {omega[np.argmax(resp.magnitude)]:.1f} rad/s;"
      f" 1/max|S| = {1 / peak:.3f} (the distance of L from -1)")
# python-control's own margins, for information: on this 13-state discrete loop 0.10.2's
# stability_margins reports crossings where L does not cross (evaluate L there): rpfc
# computes every crossing itself, and python-control confirmed each of them above
gm, pm, _, wpc, wgc, _ = control.stability_margins(L)
l_gc = complex(L(np.exp(1j * wgc * L.dt)).squeeze())
l_pc = complex(L(np.exp(1j * wpc * L.dt)).squeeze())
print(f"python-control stability_margins: PM {pm:.2f} deg at {wgc:.2f} rad/s (|L| there {abs(l_gc):.3f}), "
      f"GM {20 * np.log10(gm):.2f} dB at {wpc:.2f} rad/s (arg L there {np.degrees(np.angle(l_pc)):.1f} deg); "
      f"rpfc: PM {results['pfc-ndo'].margins['phase_margin']['deg']:.2f} deg at "
      f"{results['pfc-ndo'].margins['phase_margin']['frequency_rad_s']:.2f} rad/s")

# %% the margins along the command, and checked on the nonlinear loop
print("\nalpha (deg) | PFC + NDO PM (deg) | delay margin (ms) | SDRE PM (deg)")
for alpha in (-10.0, 0.0, 10.0, 20.0):
    a = rpfc.margins(fig2, "pfc-ndo", alpha=alpha).margins
    b = rpfc.margins(fig2, "sdre", alpha=alpha).margins
    print(f"{alpha:11.1f} | {fmt(a['phase_margin']['deg'], width=18)} | {fmt(a['delay_margin']['s'], 1e3, 17)} | {fmt(b['phase_margin']['deg'])}")
v = rpfc.margins(fig2, "sdre", alpha=10.0, verify=True).margins["verification"]
print("\nSDRE at alpha = 10, the nonlinear loop flown at 0.8x and 1.25x of each margin:")
for x in v:
    print(f"  {x['perturbation']:10s} x{x['factor']:.2f} ({x['value']:.4g}): stable {x['stable']} (linear prediction {x['predicted_stable']})")
assert all(x["stable"] == x["predicted_stable"] for x in v)
print("python-control agrees with rpfc")
