"""rpfc with NumPy and python-control: the SDRE's gain against control.lqr.

Notebook style (each `# %%` is a cell). Runs in CI: `python examples/python/sdre_gain_with_python_control.py`.

The SDRE controller solves the continuous algebraic Riccati equation online, every control
period, on the state-dependent coefficient (SDC) model of eq (5) frozen at the measured
angle of attack:

    A(alpha) = [[f1(alpha)/alpha, 1, b1(alpha)], [f2(alpha)/alpha, 0, b2], [0, 0, -1/tau]]
    B = [0, 0, 1/tau]',   u = u* - K (x - x*),   K = R^-1 B' P.

Here the same A(alpha) is built in NumPy from the scenario's airframe (Table 1), python-
control's `lqr` computes K independently, and rpfc's controller, asked for one step at
each alpha, reports its K through `telemetry()["gain"]`. Then the two closed loops'
poles, and a fig4 run with the gain along the trajectory.
"""

# %% the scenario and the SDC model in NumPy
import math

import control
import numpy as np

import rpfc

fig4 = rpfc.Scenario.preset("fig4")
sc = fig4.to_dict()
af, sdre = sc["airframe"], sc["sdre"]
q_dyn = 0.5 * af["rho"] * af["v"] ** 2  # dynamic pressure (Pa)
k1 = 180 * q_dyn * af["s"] / (math.pi * af["mass"] * af["v"])
k2 = 180 * q_dyn * af["s"] * af["d"] / (math.pi * af["iyy"])
m = af["mach"]


def sdc_model(alpha):
    """A(alpha), B of eq (5) (alpha in deg; states alpha deg, q deg/s, delta deg)."""
    c = math.cos(math.radians(alpha))
    f1a = k1 * (af["a_n"] * alpha**2 + af["b_n"] * abs(alpha) + af["c_n"] * (2 - m / 3)) * c
    b1 = k1 * af["d_n"] * c
    f2a = k2 * (af["a_m"] * alpha**2 + af["b_m"] * abs(alpha) + af["c_m"] * (-7 + 8 * m / 3))
    b2 = k2 * af["d_m"]
    a = np.array([[f1a, 1.0, b1], [f2a, 0.0, b2], [0.0, 0.0, -1.0 / af["tau"]]])
    b = np.array([[0.0], [0.0], [1.0 / af["tau"]]])
    return a, b


Q, R = np.diag(sdre["q"]), np.array([[sdre["r"]]])

# %% rpfc's online Riccati gain against control.lqr, alpha from -20 to 25 deg
print("alpha (deg) | rpfc K                          | control.lqr K                   | rel. diff")
worst = 0.0
for alpha in np.arange(-20.0, 25.1, 5.0):
    ctrl = rpfc.Controller(fig4, "sdre")  # a fresh controller: a cold Riccati solve
    ctrl.step(0.0, alpha, 0.0, 0.0)
    k_rpfc = np.array(ctrl.telemetry()["gain"])
    a, b = sdc_model(alpha)
    k_lqr, _, _ = control.lqr(a, b, Q, R)
    k_lqr = np.asarray(k_lqr).ravel()
    rel = np.max(np.abs(k_rpfc - k_lqr)) / np.max(np.abs(k_lqr))
    worst = max(worst, rel)
    print(f"{alpha:11.1f} | {np.array2string(k_rpfc, precision=5):31s} | {np.array2string(k_lqr, precision=5):31s} | {rel:.1e}")
assert worst < 1e-8, worst
print(f"largest relative difference: {worst:.1e}")

# %% the frozen closed loop A - B K at the trim of alpha_c = 15 deg: poles and a step
a, b = sdc_model(15.0)
ctrl = rpfc.Controller(fig4, "sdre")
ctrl.step(0.0, 15.0, 0.0, 0.0)
k = np.array([ctrl.telemetry()["gain"]])
closed = control.ss(a - b @ k, b, np.array([[1.0, 0.0, 0.0]]), 0.0)
poles = np.sort_complex(control.poles(closed))
print("closed-loop poles at alpha = 15 deg (1/s):", np.array2string(poles, precision=3))
assert (poles.real < 0).all()
lqr_poles = np.sort_complex(np.linalg.eigvals(a - b @ np.asarray(control.lqr(a, b, Q, R)[0])))
assert np.allclose(poles, lqr_poles, rtol=1e-8)
step = control.step_response(closed, T=np.linspace(0, 1, 201))
print(f"frozen-loop step response (input u -> alpha): settles at {step.outputs[-1]:.4f} deg per deg")

# %% the gain along a nonlinear fig4 run (warm-started solves) against control.lqr
run = rpfc.run(fig4, "sdre")
tr = run.trace
ctrl = rpfc.Controller(fig4, "sdre")
print("t (s) | alpha_meas (deg) | K_alpha rpfc | K_alpha control.lqr")
worst = 0.0
for i in range(len(tr["t"])):
    u = ctrl.step(tr["t"][i], tr["alpha_meas"][i], tr["q_meas"][i], tr["delta_meas"][i])
    assert u == tr["u"][i]  # the replay is the run
    if i % 100 == 0:
        k_rpfc = np.array(ctrl.telemetry()["gain"])
        a, b = sdc_model(tr["alpha_meas"][i])
        k_lqr = np.asarray(control.lqr(a, b, Q, R)[0]).ravel()
        worst = max(worst, np.max(np.abs(k_rpfc - k_lqr)) / np.max(np.abs(k_lqr)))
        print(f"{tr['t'][i]:5.2f} | {tr['alpha_meas'][i]:16.3f} | {k_rpfc[0]:12.5f} | {k_lqr[0]:.5f}")
assert worst < 1e-8, worst
print(f"largest relative difference along the run: {worst:.1e}")
print(f"fig4 / sdre: IAE {run.metrics['iae']:.3f} deg s, max |offset| {run.metrics['max_abs_offset']:.3f} deg")
