"""rpfc.verify and rpfc.worst_case: the jobs of `rpfc verify` and `rpfc worst-case`, the
same rows, values and files."""

import csv
import math
import subprocess

import pytest

import rpfc
from conftest import run_cli

# fig2's own plant at alpha 0: PFC + NDO's delay margin at the plant input is under one
# period (9.5 ms), its gain margins over 1 dB; and the steady offset of a run
REQUIREMENTS = """[conditions]
plants = ["scenario", "nominal"]
alpha = [0.0]

[[requirement]]
name = "dm-input"
metric = "dm"
at = "plant-input"
bound = ">= 10 ms"

[[requirement]]
name = "gm"
metric = "gm"
bound = ">= 1 dB"

[[requirement]]
name = "offset"
metric = "offset"
bound = "<= 0.1 deg"
conditions = { plants = ["scenario"] }
"""


def files_of(d):
    return sorted(p.relative_to(d) for p in d.rglob("*") if p.is_file() and p.name != ".rpfc-output")


def test_verify_equals_the_cli(cli, tmp_path):
    reqs = tmp_path / "r.toml"
    reqs.write_text(REQUIREMENTS)
    fig2 = rpfc.Scenario.preset("fig2")
    rows = rpfc.verify(reqs, fig2, "pfc-ndo", out=tmp_path / "py", threads=1)
    p = subprocess.run(
        [str(cli), "verify", str(reqs), "-s", "fig2", "-c", "pfc-ndo", "--out", str(tmp_path / "cli")],
        capture_output=True, text=True,
    )
    assert p.returncode == 1, p.stderr  # a requirement fails
    with open(tmp_path / "cli" / "matrix.csv", newline="") as f:
        matrix = list(csv.DictReader(f))
    assert len(rows) == len(matrix) == 5
    for mine, theirs in zip(rows, matrix):
        for k in ["requirement", "metric", "bound", "condition"]:
            assert mine[k] == theirs[k]
        assert ("PASS" if mine["pass"] else "FAIL") == theirs["pass"]
        for k in ["value", "margin_to_bound"]:
            if theirs[k] == "":
                assert mine[k] is None or math.isinf(mine[k])
            else:
                assert math.isclose(mine[k], float(theirs[k]), rel_tol=1e-8)
    dm = [r for r in rows if r["requirement"] == "dm-input" and r["condition"] == "alpha=0 plant=scenario"][0]
    assert not dm["pass"] and 9.0 < dm["value"] < 10.0 and dm["margin_to_bound"] < 0 and dm["note"] is None
    # the files: the CLI's, byte for byte; without out nothing is written
    assert files_of(tmp_path / "py") == files_of(tmp_path / "cli")
    for rel in files_of(tmp_path / "cli"):
        assert (tmp_path / "py" / rel).read_bytes() == (tmp_path / "cli" / rel).read_bytes(), rel
    assert rpfc.verify(str(reqs), fig2, "pfc-ndo") == rows
    # an earlier output is replaced only with force
    with pytest.raises(FileExistsError, match="force=True"):
        rpfc.verify(reqs, fig2, "pfc-ndo", out=tmp_path / "py")
    assert rpfc.verify(reqs, fig2, "pfc-ndo", out=tmp_path / "py", force=True) == rows


def test_verify_refuses_bad_input_with_the_cli_line(tmp_path):
    fig2 = rpfc.Scenario.preset("fig2")
    bad = tmp_path / "bad.toml"
    bad.write_text('[[requirement]]\nname = "x"\nmetric = "dm"\nbound = ">= 10 parsecs"\n')
    with pytest.raises(ValueError, match=r"requirements file .*bad.toml: requirement\[0\]\.bound"):
        rpfc.verify(bad, fig2, out=tmp_path / "out")
    assert not (tmp_path / "out").exists()
    with pytest.raises(ValueError, match="threads = 0"):
        rpfc.verify(bad, fig2, threads=0)
    with pytest.raises(ValueError, match="controller"):
        rpfc.verify(bad, fig2, "lqr")


def test_worst_case_equals_the_cli(cli, tmp_path):
    fig2 = rpfc.Scenario.preset("fig2")
    args = dict(metric="dm", evaluations=300, line_points=5, threads=1)
    found = rpfc.worst_case(fig2, "pfc-ndo", out=tmp_path / "py", **args)
    run_cli(cli, "worst-case", "-s", "fig2", "-c", "pfc-ndo", "--metric", "dm", "--evaluations", "300",
            "--line-points", "5", "--threads", "1", "--out", str(tmp_path / "cli"))
    assert files_of(tmp_path / "py") == files_of(tmp_path / "cli")
    for rel in files_of(tmp_path / "cli"):
        assert (tmp_path / "py" / rel).read_bytes() == (tmp_path / "cli" / rel).read_bytes(), rel
    assert found["metric"] == "dm@plant-input" and found["unit"] == "s" and found["ended"] == "budget"
    w, c = found["worst"], found["worst_corner"]
    assert set(w["x"]) == {f"uncertainty.{k}" for k in ["f1", "b1", "f2", "b2", "tau"]} | {
        f"disturbance.{k}" for k in ["d1", "d2", "d3"]}
    # the search never ends above its worst corner, and history.csv holds every evaluation
    assert w["value"] <= c["value"] and 0.0 < w["value"] < 0.01
    with open(tmp_path / "cli" / "history.csv", newline="") as f:
        assert len(list(csv.reader(f))) - 1 == found["evaluations"]
    # the worst point's value, flown again from worst.toml by the margins job
    m = rpfc.margins(rpfc.Scenario.from_toml((tmp_path / "py" / "worst.toml").read_text()), "pfc-ndo", alpha=0.0)
    assert math.isclose(m.margins["delay_margin"]["s"], w["value"], rel_tol=1e-6)
    # deterministic without out, whatever the threads
    again = rpfc.worst_case(fig2, "pfc-ndo", metric="dm", evaluations=300, line_points=5, threads=2)
    assert again == found


def test_worst_case_refuses_bad_input():
    fig2 = rpfc.Scenario.preset("fig2")
    with pytest.raises(ValueError, match="metric"):
        rpfc.worst_case(fig2, metric="speed")
    with pytest.raises(ValueError, match="at"):
        rpfc.worst_case(fig2, metric="iae", at="q-sensor")
    with pytest.raises(ValueError, match="vary"):
        rpfc.worst_case(fig2, vary=["nonsense"])


def test_ctrl_c_keeps_the_best_point_of_a_worst_case_search(tmp_path):
    """A real SIGINT during a search that would run for hours: the best point so far is
    written whole to `out` (the corners are always evaluated first), then
    KeyboardInterrupt; nothing temporary is left behind."""
    import signal
    import sys
    import textwrap
    import time

    out = tmp_path / "wc"
    code = textwrap.dedent(f"""
        import rpfc
        sc = rpfc.Scenario.preset("fig2")
        print("ready", flush=True)
        rpfc.worst_case(sc, "pfc-ndo", metric="dm", evaluations=100000, threads=2, out={str(out)!r})
        print("finished", flush=True)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "ready"
        # once the search's temporary directory exists, the search is under way
        start = time.perf_counter()
        while not any(e.name.startswith(".rpfc-tmp") for e in tmp_path.iterdir()):
            assert time.perf_counter() - start < 60, "no temporary directory appeared"
            time.sleep(0.01)
        time.sleep(0.5)
        p.send_signal(signal.SIGINT)
        stdout, err = p.communicate(timeout=120)
    finally:
        p.kill()
    assert "KeyboardInterrupt" in err and "finished" not in stdout, (stdout, err)
    assert p.returncode != 0
    assert sorted(e.name for e in tmp_path.iterdir()) == ["wc"]
    names = {e.name for e in out.iterdir()}
    assert {"worst.toml", "history.csv", "summary.md", "line.svg", "line.png"} <= names, names
    assert "a stop request (the best point so far)" in (out / "summary.md").read_text()
    with open(out / "history.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    # every corner (2^8) and the centre before the stop, far fewer than the budget
    assert 257 <= len(rows) < 100000
    # worst.toml flies the worst point in the history
    worst = min(float(r["value"]) for r in rows if r["status"] == "ok")
    m = rpfc.margins(rpfc.Scenario.from_toml((out / "worst.toml").read_text()), "pfc-ndo", alpha=0.0)
    assert math.isclose(m.margins["delay_margin"]["s"], worst, rel_tol=1e-9)
