"""rpfc.Controller in a loop of one's own: the same code path as the CLI's loop."""

import math

import pytest

import rpfc
from conftest import cell_value, read_trace_csv, run_cli

# the climb's controllers are scheduled on the flight condition, which Controller.step is
# not told (the Python API has no air data yet): its loop is not replayed here
CASES = [(p, c) for p in rpfc.presets() if p != "climb" for c in rpfc.controllers()]
QUIET = {"noise.alpha": 0.0, "noise.q": 0.0, "noise.delta": 0.0, "noise.iol_eso_alpha": None}


def replay(controller, rows, header):
    """Feed a trace's measured states to step(); the commands and d_hat it returns."""
    col = {name: j for j, name in enumerate(header)}
    us, hats = [], []
    for row in rows:
        t, a, q, d = (float(row[col[n]]) for n in ("t", "alpha_meas", "q_meas", "delta_meas"))
        us.append(controller.step(t, a, q, d))
        hats.append(controller.telemetry()["d_hat"])
    return us, hats


@pytest.mark.parametrize("preset, controller", CASES)
def test_a_python_loop_reproduces_the_cli_trace(cli, tmp_path, preset, controller):
    """Noise off, the CLI flies the scenario; replaying its measured states through
    Controller.step gives its u (to 1e-12; in fact bit for bit) and its d_hat."""
    sc = rpfc.Scenario.preset(preset).replace(**QUIET)
    path = tmp_path / "quiet.toml"
    path.write_text(sc.to_toml())
    run_cli(cli, "run", "-s", str(path), "-c", controller, "--out", str(tmp_path / "o"))
    header, rows = read_trace_csv(tmp_path / "o" / "trace.csv")
    col = {name: j for j, name in enumerate(header)}
    # noise off: the measured state is the true state
    assert all(row[col["alpha_meas"]] == row[col["alpha"]] for row in rows)
    c = rpfc.Controller(sc, controller)
    us, hats = replay(c, rows, header)
    err = max(abs(u - float(row[col["u"]])) for u, row in zip(us, rows))
    assert err <= 1e-12, err
    assert us == [float(row[col["u"]]) for row in rows]  # bit for bit, in fact
    for hat, row in zip(hats, rows):
        want = [cell_value(row[col[n]]) for n in ("d1_hat", "d2_hat", "d3_hat")]
        assert (hat is None and all(math.isnan(w) for w in want)) or hat == want
    # reset: the same commands again
    c.reset()
    assert replay(c, rows[:50], header)[0] == us[:50]


def test_noisy_replay_and_telemetry():
    """With noise, the recorded measurements (noise included) replay to the same u."""
    fig4 = rpfc.Scenario.preset("fig4")
    for name in rpfc.controllers():
        run = rpfc.run(fig4, name)
        c = rpfc.Controller(fig4, name)
        tr = run.trace
        us = [c.step(*(float(tr[k][i]) for k in ("t", "alpha_meas", "q_meas", "delta_meas"))) for i in range(len(tr["t"]))]
        assert us == tr["u"].tolist(), name
        tel = c.telemetry()
        assert set(tel) == {"d_hat", "eso", "gain", "fallbacks", "bad_measurements", "timing_faults"}
        assert (tel["d_hat"] is not None) == (name == "pfc-ndo")
        assert (tel["gain"] is not None) == (name == "sdre")
        assert (tel["eso"] is not None) == (name == "iol-eso")
        assert tel["fallbacks"] == run.metrics["fallbacks"]
    c = rpfc.Controller(fig4)
    assert (c.name, c.scenario, repr(c)) == ("pfc-ndo", fig4, 'Controller("fig4", "pfc-ndo")')
    # a non-finite measurement holds the last command and is counted
    u = c.step(0.0, 1.0, 0.0, 0.0)
    assert c.step(0.01, float("nan"), 0.0, 0.0) == u and c.telemetry()["bad_measurements"] == 1
    # a call 2.5 periods after the last valid sample breaks the fixed-rate contract: counted
    c.step(0.025, 1.0, 0.0, 0.0)
    assert c.telemetry()["timing_faults"] == 1
    with pytest.raises(ValueError, match="unknown controller"):
        rpfc.Controller(fig4, "lqr")
