"""Type stubs of rpfc (the native module rpfc._rpfc, re-exported). Units: deg, deg/s,
deg/s^2, s."""

import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union, final

import numpy as np
import numpy.typing as npt

__version__: str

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

_PathLike = Union[str, "os.PathLike[str]"]

class ScenarioError(ValueError):
    """A scenario that cannot be loaded or validated, or a bad scenario key; the message
    is the CLI's one line, naming the file and field."""

def presets() -> List[str]:
    """The built-in preset names: "nominal", "fig2" ... "fig7", "climb"."""

def controllers() -> List[str]:
    """The controller names: "pfc", "pfc-ndo", "sdre", "iol-eso"."""

@final
class Scenario:
    """A validated scenario (immutable; `replace` returns a new one)."""

    @staticmethod
    def preset(name: str) -> "Scenario":
        """A built-in preset by name (see `presets()`)."""
    @staticmethod
    def from_toml(text: str, name: str = "scenario") -> "Scenario":
        """Parse and validate scenario TOML text; `name` when the text has no `name`."""
    @staticmethod
    def from_file(path: _PathLike) -> "Scenario":
        """Load and validate a scenario TOML file (always a file, never a preset)."""
    def to_toml(self) -> str:
        """The validated file as TOML, every default filled in."""
    def to_dict(self) -> Dict[str, Any]:
        """The TOML's tables and keys as a dict."""
    def replace(self, **changes: Any) -> "Scenario":
        """A new scenario with dotted TOML keys replaced (`**{"noise.alpha": 0.0}`); a dict
        replaces a table, None removes a key (its default). Raises ScenarioError."""
    def reference(self, t: float) -> float:
        """The command alpha_c(t) (deg) at time t (s)."""
    @property
    def name(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def duration(self) -> float:
        """Simulated time (s)."""
    @property
    def control_period(self) -> float:
        """Control period Ts (s)."""
    @property
    def integration_step(self) -> float:
        """RK4 step of the truth plant (s)."""
    @property
    def seed(self) -> int:
        """The scenario's noise seed (the default of run, compare and campaign)."""
    @property
    def steps(self) -> int:
        """Control periods simulated (rows of a complete trace)."""

@final
class Run:
    """One controller flown on a scenario."""

    @property
    def scenario(self) -> Scenario: ...
    @property
    def controller(self) -> str: ...
    @property
    def seed(self) -> int: ...
    @property
    def trace(self) -> Dict[str, npt.NDArray[np.float64]]:
        """trace.csv's columns as 1-D float64 arrays (t, alpha_ref, alpha, q, delta, u,
        alpha_meas, q_meas, delta_meas, d1, d2, d3, d1_hat, d2_hat, d3_hat); NaN where the
        CSV is empty."""
    @property
    def metrics(self) -> Dict[str, Any]:
        """metrics.json as a dict."""
    def to_pandas(self) -> Any:
        """The trace as a pandas.DataFrame (needs pandas)."""
    def save(self, dir: _PathLike, force: bool = False, plot: bool = False) -> str:
        """Write trace.csv and metrics.json (and with plot the figure) as `rpfc run --out`;
        returns the absolute path."""

@final
class Campaign:
    """A finished robustness campaign."""

    @property
    def runs(self) -> Dict[str, npt.NDArray[Any]]:
        """runs.csv's columns: run (int64), signs and controller (str), parameters and
        statistics (float64, NaN where empty), diverged (bool)."""
    @property
    def summary(self) -> Dict[str, Any]:
        """summary.json as a dict."""
    @property
    def scenario(self) -> Scenario: ...
    @property
    def seed(self) -> int: ...
    @property
    def controllers(self) -> List[str]: ...
    def __len__(self) -> int: ...
    def to_pandas(self) -> Any:
        """runs as a pandas.DataFrame (needs pandas)."""

@final
class Controller:
    """A controller for a loop of one's own (the same code as the CLI's loop)."""

    def __new__(cls, scenario: Scenario, controller: str = "pfc-ndo") -> "Controller": ...
    def step(self, t: float, alpha: float, q: float, delta: float) -> float:
        """The command u (deg) at time t (s) from the measured alpha (deg), q (deg/s),
        delta (deg); once per control period, t = k Ts."""
    def telemetry(self) -> Dict[str, Any]:
        """d_hat, eso, gain (lists or None), fallbacks, bad_measurements, timing_faults."""
    def reset(self) -> None:
        """Back to the initial state."""
    @property
    def name(self) -> str: ...
    @property
    def scenario(self) -> Scenario: ...

@final
class Margins:
    """The stability margins of one operating point (`rpfc.margins`)."""

    @property
    def margins(self) -> Dict[str, Any]:
        """margins.json as a dict."""
    @property
    def loop(
        self,
    ) -> Optional[
        Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64], float]
    ]:
        """(a, b, c, d, dt) of L(z) broken at the plant input: `control.ss(*m.loop)`;
        None without an operating point."""
    @property
    def states(self) -> List[Tuple[str, str]]:
        """The loop's states: (name, unit)."""
    def save(self, dir: _PathLike, force: bool = False) -> str:
        """Write what `rpfc margins --out DIR` writes for one operating point."""

def margins(
    scenario: Scenario, controller: str = "pfc-ndo", alpha: float = 0.0, verify: bool = False, loop: str = "plant-input"
) -> Margins:
    """The stability margins at the command alpha (deg), as `rpfc margins` (`loop`: where
    the loop is broken, as `--loop`: plant-input, alpha-sensor, q-sensor, delta-sensor;
    `verify`: the nonlinear checks, perturbed at that point)."""

def run(scenario: Scenario, controller: str = "pfc-ndo", seed: Optional[int] = None) -> Run:
    """Fly one controller, as `rpfc run` (seed None: the scenario's)."""

def compare(
    scenario: Scenario, controllers: Optional[Sequence[str]] = None, seed: Optional[int] = None
) -> Dict[str, Run]:
    """Fly several controllers on the same noise, as `rpfc compare` (None: all four)."""

def campaign(
    scenario: Scenario,
    samples: Optional[int] = None,
    corners: bool = False,
    seed: Optional[int] = None,
    controllers: Optional[Sequence[str]] = None,
    threads: Optional[int] = None,
    distribution: str = "uniform",
    equal_noise: bool = False,
) -> Campaign:
    """A robustness campaign, as `rpfc campaign`: `samples` Monte Carlo runs or `corners`
    (257 runs), exactly one (as `--samples` / `--corners`); Ctrl-C stops it with
    KeyboardInterrupt."""

def reproduce(
    out: _PathLike = "report",
    seed: Optional[int] = None,
    force: bool = False,
    requirements: Optional[_PathLike] = None,
) -> Dict[str, Any]:
    """The paper's Section 4, as `rpfc reproduce --out OUT`: {"out", "passed", "claims"}."""

def verify(
    requirements: _PathLike,
    scenario: Scenario,
    controller: str = "pfc-ndo",
    out: Optional[_PathLike] = None,
    threads: Optional[int] = None,
    force: bool = False,
) -> List[Dict[str, Any]]:
    """Verify a controller against a requirements file, as `rpfc verify`: the matrix rows
    {"requirement", "metric", "bound", "condition", "value", "margin_to_bound", "pass",
    "note"}; with `out`, the CLI's files too."""

def worst_case(
    scenario: Scenario,
    controller: str = "pfc-ndo",
    metric: str = "dm",
    at: Optional[str] = None,
    alpha: Optional[float] = None,
    vary: Optional[Sequence[str]] = None,
    seed: int = 1,
    starts: int = 3,
    evaluations: int = 800,
    time: Optional[float] = None,
    line_points: int = 41,
    threads: Optional[int] = None,
    out: Optional[_PathLike] = None,
    force: bool = False,
    alpha_range: Optional[Tuple[float, float]] = None,
) -> Dict[str, Any]:
    """The worst point of the uncertainty box for one metric, as `rpfc worst-case`:
    {"metric", "unit", "worst", "worst_corner", "evaluations", "ended"}; with `out`, the
    CLI's files too. `alpha_range=(lo, hi)` (deg) makes the command level a dimension of
    the box (`--alpha LO:HI`)."""
