"""Issue 20 through the real Python package: the one output policy (item 1), bounded
conversions (item 7), the one name rule (item 14)."""

import os
import subprocess
import sys

import pytest

import rpfc


def test_reproduce_replaces_only_its_own_report(tmp_path):
    sc = rpfc.Scenario.preset("fig2")
    run = rpfc.run(sc, "pfc")
    out = tmp_path / "r"
    run.save(str(out))
    marker = (out / ".rpfc-output").read_text()
    # a run output is not a report: reproduce refuses it without force (it used to replace it)
    with pytest.raises(FileExistsError, match="force=True"):
        rpfc.reproduce(out=str(out))
    assert (out / ".rpfc-output").read_text() == marker
    assert (out / "trace.csv").exists()
    # a directory rpfc did not write: refused even with force
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("user data")
    with pytest.raises(OSError, match="not an rpfc output"):
        run.save(str(mine), force=True)
    assert (mine / "thesis.tex").read_text() == "user data"
    # force replaces an rpfc output
    assert run.save(str(out), force=True)


def test_nested_and_self_referencing_values_raise():
    sc = rpfc.Scenario.preset("fig2")
    deep = {}
    cur = deep
    for _ in range(10_000):
        cur["x"] = {}
        cur = cur["x"]
    with pytest.raises(rpfc.ScenarioError, match="nested"):
        sc.replace(reference=deep)
    loop = {"kind": "step"}
    loop["self"] = loop
    with pytest.raises(rpfc.ScenarioError, match="nested"):
        sc.replace(reference=loop)
    lst = []
    lst.append(lst)
    with pytest.raises(rpfc.ScenarioError, match="nested"):
        sc.replace(**{"reference.times": lst})
    with pytest.raises(rpfc.ScenarioError):
        sc.replace(**{"reference.times": list(range(2_000_000))})


def test_one_name_rule():
    text = "duration = 1.0\n"
    for bad in ["a\u202eb", "x" * 318, "=cmd", "+1", "@x", "a\x1bb", ""]:
        with pytest.raises(rpfc.ScenarioError, match="name"):
            rpfc.Scenario.from_toml(text, name=bad)
    assert rpfc.Scenario.from_toml(text, name="fine name").name == "fine name"


def test_reference_of_a_non_finite_time_raises():
    sc = rpfc.Scenario.preset("fig2")
    for t in [float("inf"), float("nan"), -float("inf")]:
        with pytest.raises(ValueError, match="finite"):
            sc.reference(t)
    assert sc.reference(1.0) == sc.reference(1.0)
