"""rpfc: robust predictive functional control (PFC + NDO) pitch autopilots, from Python.

The same crates as the ``rpfc`` command line (not a second implementation, not a
subprocess): scenarios, runs, comparisons, campaigns and the paper's reproduction, with
traces as NumPy arrays, plus the controllers themselves for loops of one's own.

>>> import rpfc
>>> fig4 = rpfc.Scenario.preset("fig4")
>>> run = rpfc.run(fig4, "pfc-ndo")
>>> run.trace["alpha"].shape, round(run.metrics["iae"], 3) > 0
((1000,), True)

Units are the paper's: degrees, deg/s, deg/s^2, seconds. Errors in a scenario raise
``rpfc.ScenarioError`` (a ``ValueError``) with the CLI's one-line message.
"""

from ._rpfc import (
    Campaign,
    Controller,
    Margins,
    Run,
    Scenario,
    ScenarioError,
    __version__,
    campaign,
    compare,
    controllers,
    margins,
    presets,
    reproduce,
    run,
    verify,
    worst_case,
)

__all__ = [
    "Campaign",
    "Controller",
    "Margins",
    "Run",
    "Scenario",
    "ScenarioError",
    "__version__",
    "campaign",
    "compare",
    "controllers",
    "margins",
    "presets",
    "reproduce",
    "run",
    "verify",
    "worst_case",
]
