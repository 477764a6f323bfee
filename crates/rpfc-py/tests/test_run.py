"""rpfc.run / compare equal the CLI's files to the last digit; save writes the CLI's files."""

import json
import threading
import time

import numpy as np
import pytest

import rpfc
from conftest import cell_value, read_trace_csv, run_cli, same_float

CASES = [(p, c) for p in rpfc.presets() for c in rpfc.controllers()]


def assert_trace_equals_csv(trace, path):
    header, rows = read_trace_csv(path)
    assert list(trace) == header
    assert all(a.dtype == np.float64 and a.ndim == 1 and a.shape == (len(rows),) for a in trace.values())
    for j, name in enumerate(header):
        col = trace[name]
        bad = [k for k, row in enumerate(rows) if not same_float(cell_value(row[j]), float(col[k]))]
        assert not bad, f"{path}: column {name}, rows {bad[:5]}"


@pytest.fixture(scope="module")
def cli_runs(cli, tmp_path_factory):
    """`rpfc run --out` of every preset and controller."""
    base = tmp_path_factory.mktemp("cli")
    out = {}
    for preset, controller in CASES:
        d = base / f"{preset}-{controller}"
        run_cli(cli, "run", "-s", preset, "-c", controller, "--out", str(d))
        out[preset, controller] = d
    return out


@pytest.mark.parametrize("preset, controller", CASES)
def test_run_equals_the_cli(cli_runs, preset, controller, tmp_path):
    run = rpfc.run(rpfc.Scenario.preset(preset), controller)
    d = cli_runs[preset, controller]
    assert run.metrics == json.loads((d / "metrics.json").read_text())
    assert_trace_equals_csv(run.trace, d / "trace.csv")
    # save writes the CLI's files, byte for byte
    out = run.save(tmp_path / "saved")
    for name in ("trace.csv", "metrics.json"):
        assert (tmp_path / "saved" / name).read_bytes() == (d / name).read_bytes(), name
    assert out == str((tmp_path / "saved").resolve())
    assert sorted(p.name for p in (tmp_path / "saved").iterdir()) == sorted(p.name for p in d.iterdir())


def test_run_object():
    fig4 = rpfc.Scenario.preset("fig4")
    run = rpfc.run(fig4)
    assert (run.controller, run.seed, run.scenario) == ("pfc-ndo", 1, fig4)
    assert repr(run).startswith('Run("fig4", "pfc-ndo", seed 1: IAE ')
    assert run.metrics["controller"] == "pfc-ndo" and run.metrics["samples"] == 1000
    assert not np.isnan(run.trace["d1_hat"]).any()
    assert np.isnan(rpfc.run(fig4, "sdre").trace["d1_hat"]).all()
    # the seed changes the noise, not the command
    other = rpfc.run(fig4, seed=2)
    assert other.seed == 2 and other.metrics["seed"] == 2
    assert (other.trace["alpha_ref"] == run.trace["alpha_ref"]).all()
    assert not (other.trace["alpha_meas"] == run.trace["alpha_meas"]).all()
    # a scenario's own seed is the default
    assert rpfc.run(fig4.replace(seed=2)).metrics == other.metrics
    # a diverging run is a result (its trace holds the rows before it diverged)
    wild = fig4.replace(**{"disturbance.d1": 1000.0, "disturbance.d2": 10000.0})
    wild_run = rpfc.run(wild, "pfc")
    m = wild_run.metrics
    assert m["diverged"] and m["termination"].startswith("diverged at t = 0.08")
    assert len(wild_run.trace["t"]) == m["samples"] == 9


def test_to_pandas():
    pd = pytest.importorskip("pandas")
    run = rpfc.run(rpfc.Scenario.preset("fig2"), "pfc")
    df = run.to_pandas()
    assert isinstance(df, pd.DataFrame) and list(df.columns) == list(run.trace) and len(df) == 1000
    assert (df["u"].to_numpy() == run.trace["u"]).all()


def test_save_rules(tmp_path):
    run = rpfc.run(rpfc.Scenario.preset("fig2"), "pfc")
    run.save(tmp_path / "a", plot=True)
    names = {p.name for p in (tmp_path / "a").iterdir()}
    assert {"trace.csv", "metrics.json", "figure.svg", "figure.png"} <= names
    with pytest.raises(OSError, match="force"):
        run.save(tmp_path / "a")
    run.save(tmp_path / "a", force=True)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    with pytest.raises(OSError):
        run.save(tmp_path / "mine", force=True)
    assert (tmp_path / "mine" / "notes.txt").read_text() == "mine"


def test_compare(cli, tmp_path):
    fig3 = rpfc.Scenario.preset("fig3")
    runs = rpfc.compare(fig3)
    assert list(runs) == rpfc.controllers()
    run_cli(cli, "compare", "-s", "fig3", "--out", str(tmp_path / "c"))
    for name, run in runs.items():
        assert run.controller == name
        assert run.metrics == json.loads((tmp_path / "c" / name / "metrics.json").read_text())
        assert_trace_equals_csv(run.trace, tmp_path / "c" / name / "trace.csv")
    two = rpfc.compare(fig3, ["sdre", "pfc", "sdre"], seed=5)
    assert list(two) == ["sdre", "pfc"] and two["pfc"].metrics == rpfc.run(fig3, "pfc", seed=5).metrics
    with pytest.raises(ValueError, match="at least one"):
        rpfc.compare(fig3, [])


def test_runs_release_the_gil():
    """Python keeps running while a long run flies in another thread."""
    long = rpfc.Scenario.preset("fig4").replace(duration=600.0)
    counted = 0
    t = threading.Thread(target=rpfc.run, args=(long,))
    t.start()
    while t.is_alive():
        counted += 1
        time.sleep(0)
    t.join()
    assert counted > 100, counted
