"""Scenarios: presets, TOML text and files, replace, errors naming the field."""

import pickle

import numpy as np
import pytest

import rpfc


def test_presets_and_controllers():
    assert rpfc.presets() == ["nominal", "fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "climb"]
    assert rpfc.controllers() == ["pfc", "pfc-ndo", "sdre", "iol-eso"]
    for name in rpfc.presets():
        s = rpfc.Scenario.preset(name)
        # the paper's runs take 10 s, the climb 20 s
        duration = 20.0 if name == "climb" else 10.0
        assert s.name == name and s.steps == round(duration / 0.01) and s.duration == duration
        assert s.control_period == 0.01 and s.integration_step == 0.001 and s.seed == 1
        assert s.description and repr(s).startswith(f'Scenario("{name}"')


def test_toml_round_trip_and_dict():
    fig6 = rpfc.Scenario.preset("fig6")
    again = rpfc.Scenario.from_toml(fig6.to_toml())
    assert again == fig6 and again is not fig6
    d = fig6.to_dict()
    assert d["name"] == "fig6" and d["reference"] == {"kind": "eq28"}
    assert d["ndo"]["gains"] == [20.0, 30.0, 40.0]
    s = rpfc.Scenario.from_toml("duration = 2.0", name="short")
    assert (s.name, s.steps, s.to_dict()["integration_step"]) == ("short", 200, 0.001)
    assert rpfc.Scenario.from_toml("duration = 2.0").name == "scenario"
    assert pickle.loads(pickle.dumps(fig6)) == fig6
    assert pickle.loads(pickle.dumps(s)) == s


def test_reference():
    fig4 = rpfc.Scenario.preset("fig4")
    assert [fig4.reference(t) for t in (0.0, 2.5, 5.0)] == [15.0, -10.0, 0.0]


def test_from_file(tmp_path, monkeypatch):
    path = tmp_path / "mine.toml"
    path.write_text("duration = 3.0\n[noise]\nalpha = 0.2\n")
    s = rpfc.Scenario.from_file(path)
    assert (s.name, s.duration, s.to_dict()["noise"]["alpha"]) == ("mine", 3.0, 0.2)
    assert rpfc.Scenario.from_file(str(path)) == s
    # a file named like a preset is the file, never the preset
    (tmp_path / "fig4").write_text("duration = 2.0\n")
    monkeypatch.chdir(tmp_path)
    assert rpfc.Scenario.from_file("fig4").duration == 2.0
    with pytest.raises(rpfc.ScenarioError, match=r"^cannot read scenario file \./fig2: No such file"):
        rpfc.Scenario.from_file("fig2")
    with pytest.raises(rpfc.ScenarioError, match=r"^cannot read scenario file nope\.toml: No such file"):
        rpfc.Scenario.from_file("nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = 10.0\n\n[servo]\nrate_limit = -5\n")
    with pytest.raises(rpfc.ScenarioError) as e:
        rpfc.Scenario.from_file(bad)
    assert str(e.value) == f"scenario {bad}: servo.rate_limit = -5: expected a number in (0, 1e5] deg/s"


def test_replace():
    fig4 = rpfc.Scenario.preset("fig4")
    s = fig4.replace(**{"uncertainty.f1": 0.2, "noise.alpha": 0.0})
    d = s.to_dict()
    assert (d["uncertainty"]["f1"], d["noise"]["alpha"], s.name) == (0.2, 0.0, "fig4")
    assert fig4.to_dict()["uncertainty"]["f1"] == 0.3  # immutable
    assert fig4.replace() == fig4
    # plain keyword for top-level keys; ints for floats; NumPy values; None = default
    s = fig4.replace(duration=4, **{"pfc.coincidence": np.array([5, 9]), "noise.q": np.float64(0.5)})
    assert (s.steps, s.to_dict()["pfc"]["coincidence"], s.to_dict()["noise"]["q"]) == (400, [5, 9], 0.5)
    assert "iol_eso_alpha" not in fig4.replace(**{"noise.iol_eso_alpha": None}).to_dict()["noise"]
    # a dict replaces the whole table
    s = fig4.replace(reference={"kind": "step", "final": 5.0, "time": 1.0}, name="step5")
    assert (s.name, s.reference(0.5), s.reference(1.0), s.to_dict()["reference"]["kind"]) == ("step5", 0.0, 5.0, "step")
    # the same as the edited file
    text = fig4.to_toml().replace("f1 = 0.3", "f1 = 0.2")
    assert fig4.replace(**{"uncertainty.f1": 0.2}) == rpfc.Scenario.from_toml(text)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"noise.alpha": -1.0}, "scenario fig4: noise.alpha = -1: expected a number in [0, 10] deg"),
        ({"uncertainty.f1": -1.5}, "scenario fig4: uncertainty.f1 = -1.5: expected a fraction in (-1, 10]"),
        ({"nosie.alpha": 0.0}, "scenario fig4: nosie.alpha: unknown field `nosie`, expected one of"),
        ({"noise.alhpa": 0.0}, "scenario fig4: noise.alhpa: unknown field `alhpa`, expected one of"),
        ({"noise.alpha": "loud"}, 'scenario fig4: noise.alpha: invalid type: string "loud", expected f64'),
        ({"ndo.gains": [1, 2]}, "scenario fig4: ndo.gains: expected exactly 3 numbers"),
        (
            {"ndo.gains": {"mach": [2.0, 4.0], "values": [[[20, 30, 40], [20, 30]]]}},
            "scenario fig4: ndo.gains.values[0][1] = 2 numbers: expected exactly 3 numbers",
        ),
        (
            {"sdre.r": {"mach": [3.0, 2.0], "values": [[10, 10]]}},
            "scenario fig4: sdre.r.mach[1] = 2: expected strictly increasing",
        ),
        ({"duration.x": 1}, "scenario fig4: duration.x = 1: expected a key of the scenario file"),
        ({"noise.alpha": object()}, "noise.alpha: a object is not a scenario value"),
        ({"seed": 2**70}, "seed: the integer 1180591620717411303424 does not fit in 64 bits"),
    ],
)
def test_replace_errors_name_the_key(changes, message):
    with pytest.raises(rpfc.ScenarioError) as e:
        rpfc.Scenario.preset("fig4").replace(**changes)
    assert str(e.value).startswith(message), str(e.value)
    assert isinstance(e.value, ValueError) and "\n" not in str(e.value)


def test_bad_text_and_names():
    with pytest.raises(rpfc.ScenarioError, match=r"^scenario <toml>: noise\.alpha = -1: expected"):
        rpfc.Scenario.from_toml("[noise]\nalpha = -1")
    with pytest.raises(rpfc.ScenarioError, match=r"^scenario <toml>: line 2, column 1: unknown field `durations`"):
        rpfc.Scenario.from_toml("\ndurations = 3")
    with pytest.raises(rpfc.ScenarioError, match=r"^unknown scenario 'fig9': not a preset \(available: nominal, fig2"):
        rpfc.Scenario.preset("fig9")
    with pytest.raises(ValueError, match=r"^unknown controller 'pid' \(valid: pfc, pfc-ndo, sdre, iol-eso\)"):
        rpfc.run(rpfc.Scenario.preset("fig2"), "pid")


def test_a_key_as_a_grid_over_mach_and_altitude():
    # the grid's value at the flight condition (a grid point) is the fixed design's: the
    # same run; a grid that varies over the profile is another run
    fixed = rpfc.Scenario.from_toml("duration = 3.0\n[flight]\nmach = 3.0\naltitude = 10000.0\n", "grid")
    node = [[[20, 30, 40], [20, 30, 40], [20, 30, 40]]] * 2
    grid = {"mach": [2.0, 3.0, 4.0], "altitude": [0.0, 10000.0], "values": node}
    s = fixed.replace(**{"ndo.gains": grid})
    assert s.to_dict()["ndo"]["gains"]["altitude"] == [0.0, 10000.0]
    assert rpfc.Scenario.from_toml(s.to_toml(), "grid") == s
    a, b = rpfc.run(fixed).trace, rpfc.run(s).trace
    np.testing.assert_array_equal(a["u"], b["u"])
    rows = [[[20, 30, 40], [25, 35, 45], [30, 40, 50]], [[20, 30, 40], [40, 50, 60], [30, 40, 50]]]
    varying = dict(grid, values=rows)
    c = rpfc.run(fixed.replace(**{"ndo.gains": varying})).trace
    assert not np.array_equal(a["u"], c["u"])
