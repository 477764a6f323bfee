"""No panic crosses into Python: a panic anywhere is a RuntimeError."""

import pytest

import rpfc
from rpfc import _rpfc


@pytest.mark.parametrize("where", ["here", "detached", "worker"])
def test_a_panic_is_a_runtime_error(where):
    with pytest.raises(RuntimeError, match=r"^internal error in rpfc \(a bug, please report it\): a test panic"):
        _rpfc._panic_for_test(where)
    # and the module still works
    assert rpfc.run(rpfc.Scenario.preset("fig2"), "pfc").metrics["samples"] == 1000


def test_exception_types():
    assert issubclass(rpfc.ScenarioError, ValueError)
    assert rpfc.ScenarioError.__module__ == "rpfc"
    with pytest.raises(ValueError, match="where"):
        _rpfc._panic_for_test("nowhere")


def test_docstrings_everywhere():
    for obj in [rpfc, rpfc.Scenario, rpfc.Run, rpfc.Campaign, rpfc.Controller, rpfc.Margins, rpfc.ScenarioError,
                rpfc.margins, rpfc.run, rpfc.compare, rpfc.campaign, rpfc.reproduce, rpfc.presets, rpfc.controllers]:
        assert obj.__doc__ and len(obj.__doc__) > 20, obj
    for cls in [rpfc.Scenario, rpfc.Run, rpfc.Campaign, rpfc.Controller, rpfc.Margins]:
        for name, member in vars(cls).items():
            if not name.startswith("_"):
                assert member.__doc__, f"{cls.__name__}.{name}"
