"""rpfc.margins: the CLI's margins.json and loop.json; the loop for python-control."""

import json

import numpy as np
import pytest

import rpfc
from conftest import run_cli

CASES = [("fig2", c, a) for c in rpfc.controllers() for a in (0.0, 10.0)] + [("nominal", "pfc-ndo", -5.0)]


@pytest.mark.parametrize("preset, controller, alpha", CASES)
def test_margins_equal_the_cli(cli, tmp_path, preset, controller, alpha):
    m = rpfc.margins(rpfc.Scenario.preset(preset), controller, alpha=alpha)
    out = tmp_path / "cli"
    run_cli(cli, "margins", "-s", preset, "-c", controller, "--alpha", str(alpha), "--out", str(out))
    assert m.margins == json.loads((out / "margins.json").read_text())
    loop = json.loads((out / "loop.json").read_text())
    a, b, c, d, dt = m.loop
    for mine, theirs in [(a, loop["a"]), (b, loop["b"]), (c, loop["c"]), (d, loop["d"])]:
        assert mine.dtype == np.float64 and mine.tolist() == theirs
    assert dt == loop["dt"] == 0.01
    assert m.states == [(s["name"], s["unit"]) for s in loop["states"]]
    # save writes the CLI's files
    m.save(tmp_path / "py")
    names = sorted(p.name for p in out.iterdir())
    assert sorted(p.name for p in (tmp_path / "py").iterdir()) == names
    for name in names:
        if name != ".rpfc-output":
            assert (tmp_path / "py" / name).read_bytes() == (out / name).read_bytes(), name


def test_the_loop_for_python_control():
    control = pytest.importorskip("control")
    m = rpfc.margins(rpfc.Scenario.preset("fig2"), "sdre", alpha=0.0)
    L = control.ss(*m.loop)
    assert L.dt == 0.01 and L.nstates == len(m.states) == 3
    cl = np.linalg.eigvals(control.feedback(L, 1).A)
    mine = np.array([complex(re, im) for re, im in m.margins["closed_loop_poles"]])
    assert max(min(abs(mine - p)) for p in cl) < 1e-9
    for crossing in m.margins["crossings"]["gain"]:
        w = crossing["frequency_rad_s"]
        assert abs(abs(complex(L(np.exp(1j * w * L.dt)).squeeze())) - 1) < 1e-9
    assert repr(m).startswith('Margins("fig2", "sdre", alpha 0: GM ')


def test_infeasible_trim_and_verification():
    fig2 = rpfc.Scenario.preset("fig2")
    m = rpfc.margins(fig2.replace(**{"uncertainty.f2": -0.3, "uncertainty.b2": 0.3}), "pfc", alpha=10.0)
    assert not m.margins["trim_feasible"] and m.loop is None and m.states == []
    assert "did not settle" in m.margins["trim"]["failure"]
    v = rpfc.margins(fig2, "sdre", alpha=10.0, verify=True).margins["verification"]
    assert v and all(x["stable"] == x["predicted_stable"] for x in v)
    assert "verification" not in rpfc.margins(fig2, "sdre", alpha=10.0).margins
    with pytest.raises(ValueError, match=r"alpha = 91: expected a number within ±90 deg"):
        rpfc.margins(fig2, "pfc", alpha=91)
    with pytest.raises(ValueError, match="unknown controller"):
        rpfc.margins(fig2, "pd")


@pytest.mark.parametrize("where", ["q-sensor", "delta-sensor"])
def test_margins_at_a_sensor_equal_the_cli(cli, tmp_path, where):
    m = rpfc.margins(rpfc.Scenario.preset("fig2"), "pfc-ndo", alpha=5.0, loop=where)
    out = tmp_path / "cli"
    run_cli(cli, "margins", "-s", "fig2", "-c", "pfc-ndo", "--alpha", "5", "--loop", where, "--out", str(out))
    assert m.margins == json.loads((out / "margins.json").read_text())
    assert m.margins["loop"] == where


def test_verify_at_the_q_sensor_equals_the_cli(cli, tmp_path):
    # one rule for every front end: Python calls the same job, perturbing the q measurement
    m = rpfc.margins(rpfc.Scenario.preset("fig2"), "pfc-ndo", alpha=5.0, verify=True, loop="q-sensor")
    out = tmp_path / "cli"
    run_cli(cli, "margins", "-s", "fig2", "-c", "pfc-ndo", "--alpha", "5", "--loop", "q-sensor", "--verify", "--out", str(out))
    assert m.margins == json.loads((out / "margins.json").read_text())
    n = m.margins["nonlinear_margins"]
    assert n["perturbation"] == "[sensor.q] delay_time + d, gain about the operating point"
    assert n["delay_s"]["nonlinear"] is not None
    assert all(x["stable"] == x["predicted_stable"] for x in m.margins["verification"])


def test_margins_refuse_an_unknown_or_multi_loop_break():
    fig2 = rpfc.Scenario.preset("fig2")
    with pytest.raises(ValueError, match="sensors"):
        rpfc.margins(fig2, "pfc-ndo", loop="sensors")
    with pytest.raises(ValueError):
        rpfc.margins(fig2, "pfc-ndo", loop="elevator")


def test_an_alpha_outside_the_model_warns_as_the_cli():
    fig2 = rpfc.Scenario.preset("fig2")
    with pytest.warns(UserWarning, match=r"alpha = 25 deg is outside the model's validity \(\|alpha\| <= 20 deg\)"):
        rpfc.margins(fig2, "pfc", alpha=25.0)
