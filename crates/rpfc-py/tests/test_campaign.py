"""Campaigns: the CLI's runs.csv and summary.json; threads, the GIL, Ctrl-C."""

import csv
import json
import math
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import rpfc
from conftest import run_cli, same_float


def assert_runs_equal_csv(runs, path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, rows = rows[0], rows[1:]
    assert list(runs) == header
    for j, name in enumerate(header):
        col = runs[name]
        assert len(col) == len(rows)
        for k, row in enumerate(rows):
            cell = row[j]
            if name in ("signs", "controller", "limit_cycle_signal"):
                assert col[k] == cell
            elif name == "run":
                assert col.dtype == np.int64 and col[k] == int(cell)
            elif name in ("diverged", "trim_feasible", "limit_cycle"):
                assert col.dtype == np.bool_ and bool(col[k]) == (cell == "true")
            else:
                want = math.nan if cell == "" else float(cell)
                assert col.dtype == np.float64 and same_float(float(col[k]), want), (name, k, cell, col[k])


def test_monte_carlo_equals_the_cli(cli, tmp_path):
    fig4 = rpfc.Scenario.preset("fig4")
    c = rpfc.campaign(fig4, samples=12, controllers=["pfc", "pfc-ndo", "iol-eso"], seed=7, threads=2)
    run_cli(cli, "campaign", "-s", "fig4", "--samples", "12", "--controllers", "pfc,pfc-ndo,iol-eso",
            "--seed", "7", "--out", str(tmp_path / "mc"))
    assert_runs_equal_csv(c.runs, tmp_path / "mc" / "runs.csv")
    assert c.summary == json.loads((tmp_path / "mc" / "summary.json").read_text())
    assert (len(c), c.seed, c.controllers, c.scenario) == (36, 7, ["pfc", "pfc-ndo", "iol-eso"], fig4)
    assert repr(c) == 'Campaign("fig4", seed 7, 36 rows, controllers pfc,pfc-ndo,iol-eso)'
    # threads never change a number
    one = rpfc.campaign(fig4, samples=12, controllers=["pfc", "pfc-ndo", "iol-eso"], seed=7, threads=1)
    assert one.summary == c.summary
    assert all(np.array_equal(one.runs[k], c.runs[k], equal_nan=c.runs[k].dtype == np.float64) for k in c.runs)


def test_corners_normal_and_equal_noise_equal_the_cli(cli, tmp_path):
    fig5 = rpfc.Scenario.preset("fig5")
    c = rpfc.campaign(fig5, corners=True, controllers=["pfc-ndo"])
    run_cli(cli, "campaign", "-s", "fig5", "--corners", "--controllers", "pfc-ndo", "--out", str(tmp_path / "k"))
    assert_runs_equal_csv(c.runs, tmp_path / "k" / "runs.csv")
    assert c.summary == json.loads((tmp_path / "k" / "summary.json").read_text())
    assert len(c) == 257 and c.runs["signs"][256] == "centre"
    c = rpfc.campaign(fig5, samples=5, distribution="normal", equal_noise=True, controllers=["iol-eso", "sdre"])
    run_cli(cli, "campaign", "-s", "fig5", "--samples", "5", "--distribution", "normal", "--equal-noise",
            "--controllers", "iol-eso,sdre", "--out", str(tmp_path / "n"))
    assert_runs_equal_csv(c.runs, tmp_path / "n" / "runs.csv")
    assert c.summary == json.loads((tmp_path / "n" / "summary.json").read_text())


def test_to_pandas():
    pd = pytest.importorskip("pandas")
    c = rpfc.campaign(rpfc.Scenario.preset("fig4"), samples=3, controllers=["pfc"])
    df = c.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == 3 and list(df.columns) == list(c.runs)


def test_bad_settings():
    fig4 = rpfc.Scenario.preset("fig4")
    with pytest.raises(ValueError, match="corners"):
        rpfc.campaign(fig4, samples=10, corners=True)
    # as the CLI requires --samples or --corners: no silent 1000-run default
    with pytest.raises(ValueError, match=r"samples = None: give samples=N .* or corners=True"):
        rpfc.campaign(fig4)
    with pytest.raises(ValueError, match="samples = 0: expected between 1 and 10000000"):
        rpfc.campaign(fig4, samples=0)
    with pytest.raises(ValueError, match="threads = 0"):
        rpfc.campaign(fig4, samples=2, threads=0)
    with pytest.raises(ValueError, match="distribution"):
        rpfc.campaign(fig4, samples=2, distribution="cauchy")
    with pytest.raises(ValueError, match="unknown controller"):
        rpfc.campaign(fig4, samples=2, controllers=["pfc", "pd"])
    with pytest.raises(ValueError, match="uncertainty.f1 = 1.5: expected a bound below 1"):
        rpfc.campaign(fig4.replace(**{"uncertainty.f1": 1.5}), samples=2)


def _timed(fn):
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def test_campaigns_release_the_gil(capsys):
    """Python runs while a campaign flies; two campaigns in two Python threads take about
    the time of one on two cores (reported, asserted only loosely)."""
    fig4 = rpfc.Scenario.preset("fig4")
    job = lambda: rpfc.campaign(fig4, samples=60, threads=1)  # noqa: E731
    counted = 0
    t = threading.Thread(target=job)
    t.start()
    while t.is_alive():
        counted += 1
        time.sleep(0)
    t.join()
    assert counted > 100, counted
    one = min(_timed(job) for _ in range(2))

    def two_threads():
        ts = [threading.Thread(target=job) for _ in range(2)]
        for x in ts:
            x.start()
        for x in ts:
            x.join()

    two = min(_timed(two_threads) for _ in range(2))
    with capsys.disabled():
        print(f"\n[timing] one campaign (60 runs x 4 controllers, 1 thread) {one:.3f} s; "
              f"two in two Python threads {two:.3f} s ({two / one:.2f}x)")
    assert two < 2.5 * one  # a held GIL would serialize them (>= 2x), plus load from others


def test_ctrl_c_interrupts_a_long_campaign():
    """A real SIGINT during a campaign that would take hours: KeyboardInterrupt at once."""
    code = textwrap.dedent("""
        import rpfc
        sc = rpfc.Scenario.preset("fig4")
        print("ready", flush=True)
        rpfc.campaign(sc, samples=1_000_000, threads=2)
        print("finished", flush=True)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "ready"
        time.sleep(0.5)
        sent = time.perf_counter()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
        took = time.perf_counter() - sent
    finally:
        p.kill()
    assert "KeyboardInterrupt" in err and "finished" not in out, (out, err)
    assert p.returncode != 0
    assert took < 5.0, took


def test_interrupt_in_process_then_carry_on():
    """The interrupt is an ordinary KeyboardInterrupt: catch it and go on using rpfc."""
    import _thread

    fig4 = rpfc.Scenario.preset("fig4")
    timer = threading.Timer(0.3, _thread.interrupt_main)
    start = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        rpfc.campaign(fig4, samples=1_000_000, threads=1)
    assert time.perf_counter() - start < 5.0
    assert len(rpfc.campaign(fig4, samples=2, controllers=["pfc"])) == 2
