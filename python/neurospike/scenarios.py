"""Scenarios: a plant, neuron pairs, initial conditions and run options, from TOML or built in.

TOML format (every key except ``[plant]`` and ``[[pairs]]`` is optional)::

    name = "my run"                 # default: file name without extension
    t_final = 20.0                  # default 20
    max_jumps = 10000000
    state_bound = 1e6               # default: unbounded
    flow = "auto"                   # or "taylor", "modal", "block" (ns.simulate's flow)
    initial_state = [20.0]          # default: zeros; length = number of states
    initial_potentials = [[0.0, 0.0]]   # (pairs, 2), default zeros

    [plant]                         # either matrices ...
    A = [[1.0]]                     # scalars allowed for 1x1; B as a flat list is a column,
    B = [[1.0]]                     # C as a flat list is a row
    C = [[1.0]]
    # E = [[1.0]]                   # disturbance matrix (default B)
    # ... or a strictly proper SISO transfer function (python-control realisation):
    # num = [1.0]
    # den = [1.0, -1.0]

    [[pairs]]                       # one table per neuron pair
    alpha = 0.5                     # scalar, or [neuron1, neuron2]
    mu = 0.5
    delta = 0.1
    output = 0                      # default 0
    input = 0                       # default 0

    [disturbance]                   # v(t), optional: explicit breakpoints ...
    times = [0.0, 1.0]
    values = [0.0, 0.1]             # (len(times),) or (len(times), channels)
    after = "hold"                  # or "zero"
    [noise]                         # w(t), optional: ... or uniform random
    random = { step = 0.01, amplitude = 0.1, seed = 2 }

    [output]
    samples_per_flow = 16           # Rerun sampling density between jumps
    steady_state_start = 10.0       # steady-state window [start, end] for the summary and zoom
    steady_state_end = 20.0         # default t_final

Errors (missing file, TOML syntax, unknown keys, wrong shapes, ...) raise
:class:`ScenarioError` (a :class:`ValueError`) with a single-line message.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .errors import ScenarioError
from .neurons import NeuronPair
from .plant import Plant
from .result import SimulationResult
from .signals import PiecewiseLinear
from .simulation import simulate
from .tomlfile import check_keys, number, read_toml, typename

__all__ = ["Scenario", "ScenarioError", "load_scenario", "builtin_scenarios", "scenario_from_dict",
           "BUILTIN_SCENARIOS"]


@dataclasses.dataclass(frozen=True)
class Scenario:
    """Everything needed to run and display one simulation."""

    name: str
    plant: Any  # ns.Plant
    pairs: tuple  # of ns.NeuronPair
    t_final: float = 20.0
    initial_state: np.ndarray | None = None
    initial_potentials: np.ndarray | None = None
    max_jumps: int = 10**7
    state_bound: float = math.inf
    disturbance: Any = None  # ns.PiecewiseLinear or None
    disturbance_matrix: np.ndarray | None = None
    noise: Any = None  # ns.PiecewiseLinear or None
    samples_per_flow: int = 16
    steady_state_start: float | None = None
    steady_state_end: float | None = None
    description: str = ""
    flow: str = "auto"  # ns.simulate's flow: "auto", "taylor", "modal" or "block"

    @property
    def steady_state(self) -> tuple[float, float]:
        """Steady-state window (t0, t1): default the second half of the run."""
        t1 = self.t_final if self.steady_state_end is None else self.steady_state_end
        t0 = 0.5 * self.t_final if self.steady_state_start is None else self.steady_state_start
        return float(t0), float(t1)

    def replace(self, **changes) -> "Scenario":
        return dataclasses.replace(self, **changes)

    def simulate_kwargs(self) -> dict:
        """Keyword arguments for ``ns.simulate`` (besides plant, pairs, t_final, initial_state)."""
        kw: dict[str, Any] = {"max_jumps": int(self.max_jumps)}
        if self.initial_potentials is not None:
            kw["initial_potentials"] = self.initial_potentials
        if math.isfinite(self.state_bound):
            kw["state_bound"] = float(self.state_bound)
        if self.disturbance is not None:
            kw["disturbance"] = self.disturbance
        if self.disturbance_matrix is not None:
            kw["disturbance_matrix"] = self.disturbance_matrix
        if self.noise is not None:
            kw["noise"] = self.noise
        if self.flow != "auto":
            kw["flow"] = self.flow
        return kw

    def x0(self) -> np.ndarray:
        n = int(np.asarray(self.plant.A).shape[0])
        return np.zeros(n) if self.initial_state is None else np.asarray(self.initial_state, float)

    def simulate(self, **extra: Any) -> SimulationResult:
        """Run ``ns.simulate`` for this scenario; ``extra`` keyword arguments are passed through."""
        kw = self.simulate_kwargs()
        kw.update(extra)
        return simulate(self.plant, list(self.pairs), float(self.t_final), self.x0(), **kw)


# ----------------------------------------------------------------------------------------------- helpers
def _err(where: str, msg: str) -> ScenarioError:
    return ScenarioError(f"{where}: {msg}" if where else msg)


def _check_keys(table: Any, allowed: set[str], where: str, required: set[str] | frozenset[str] = frozenset()) -> None:
    check_keys(table, allowed, where, ScenarioError, required)


def _number(v: Any, where: str, *, positive: bool = False, nonneg: bool = False, integer: bool = False) -> float:
    return number(v, where, ScenarioError, positive=positive, nonneg=nonneg, integer=integer)


def _array(v: Any, where: str) -> np.ndarray:
    """Numeric array from nested TOML lists (rectangular, finite)."""
    def bad(x):
        return isinstance(x, bool) or not isinstance(x, (int, float, list))

    stack = [v]
    while stack:
        x = stack.pop()
        if isinstance(x, list):
            stack.extend(x)
        elif bad(x):
            raise _err(where, f"expected numbers, got {typename(x)} {x!r}")
    try:
        a = np.array(v, dtype=float)
    except ValueError:
        raise _err(where, "ragged array (rows of different lengths)") from None
    if not np.all(np.isfinite(a)):
        raise _err(where, "values must be finite")
    return a


def _matrix(v: Any, where: str, *, flat_as: str) -> np.ndarray:
    a = _array(v, where)
    if a.ndim == 0:
        return a.reshape(1, 1)
    if a.ndim == 1:
        if a.size == 0:
            raise _err(where, "empty matrix")
        return a.reshape(-1, 1) if flat_as == "column" else a.reshape(1, -1)
    if a.ndim != 2 or a.size == 0:
        raise _err(where, f"expected a matrix (array of rows), got an array of shape {a.shape}")
    return a


def _pair_value(v: Any, where: str, *, positive: bool = False, nonneg: bool = False) -> tuple[float, float] | float:
    if isinstance(v, list):
        if len(v) != 2:
            raise _err(where, f"expected a number or a list of 2 numbers [neuron1, neuron2], got {len(v)} values")
        return tuple(_number(x, where, positive=positive, nonneg=nonneg) for x in v)  # type: ignore[return-value]
    return _number(v, where, positive=positive, nonneg=nonneg)


# ----------------------------------------------------------------------------------------------- pieces
_PLANT_KEYS = {"A", "B", "C", "E", "num", "den"}
_PAIR_KEYS = {"alpha", "mu", "delta", "output", "input"}
_SIGNAL_KEYS = {"times", "values", "after", "random"}
_RANDOM_KEYS = {"step", "amplitude", "seed", "t_final", "channels"}
_OUTPUT_KEYS = {"samples_per_flow", "steady_state_start", "steady_state_end"}
_TOP_KEYS = {
    "name", "description", "t_final", "max_jumps", "state_bound", "flow", "initial_state", "initial_potentials",
    "plant", "pairs", "disturbance", "noise", "output",
}
FLOWS = ("auto", "taylor", "modal", "block")  # ns.simulate's flow methods


def _plant_from_table(t: Mapping) -> tuple[Plant, np.ndarray | None]:
    _check_keys(t, _PLANT_KEYS, "[plant]")
    has_ss = any(k in t for k in ("A", "B", "C"))
    has_tf = any(k in t for k in ("num", "den"))
    if has_ss and has_tf:
        raise _err("[plant]", "give either matrices A, B, C or a transfer function num, den, not both")
    if has_tf:
        if "num" not in t or "den" not in t:
            raise _err("[plant]", "a transfer function needs both 'num' and 'den'")
        num = np.trim_zeros(np.atleast_1d(_array(t["num"], "[plant].num")), "f")
        den = np.trim_zeros(np.atleast_1d(_array(t["den"], "[plant].den")), "f")
        if np.ndim(t["num"]) > 1 or np.ndim(t["den"]) > 1:
            raise _err("[plant]", "num and den must be flat lists of polynomial coefficients (highest power first)")
        if den.size < 2:
            raise _err("[plant].den", "the denominator must have degree >= 1")
        if num.size == 0:
            raise _err("[plant].num", "the numerator is zero")
        if num.size >= den.size:
            raise _err("[plant]", f"the transfer function must be strictly proper (degree of num < degree of den), "
                                  f"got degrees {num.size - 1} and {den.size - 1}")
        try:
            import control

            sys = control.ss(control.tf(num.tolist(), den.tolist()))
        except Exception as e:  # pragma: no cover - python-control failures
            raise _err("[plant]", f"cannot realise transfer function: {e}") from None
        A, B, C = np.asarray(sys.A, float), np.asarray(sys.B, float), np.asarray(sys.C, float)
        E = None
        if "E" in t:
            E = _matrix(t["E"], "[plant].E", flat_as="column")
    else:
        missing = [k for k in ("A", "B", "C") if k not in t]
        if missing:
            raise _err("[plant]", f"missing {', '.join(missing)} (give A, B, C or num, den)")
        A = _matrix(t["A"], "[plant].A", flat_as="row")
        B = _matrix(t["B"], "[plant].B", flat_as="column")
        C = _matrix(t["C"], "[plant].C", flat_as="row")
        E = _matrix(t["E"], "[plant].E", flat_as="column") if "E" in t else None
    n = A.shape[0]
    if A.shape != (n, n):
        raise _err("[plant].A", f"must be square, got shape {A.shape[0]}x{A.shape[1]}")
    if B.shape[0] != n:
        raise _err("[plant].B", f"must have {n} row{'s' if n > 1 else ''} (A is {n}x{n}), got shape {B.shape[0]}x{B.shape[1]}")
    if C.shape[1] != n:
        raise _err("[plant].C", f"must have {n} column{'s' if n > 1 else ''} (A is {n}x{n}), got shape {C.shape[0]}x{C.shape[1]}")
    if E is not None and E.shape[0] != n:
        raise _err("[plant].E", f"must have {n} row{'s' if n > 1 else ''}, got shape {E.shape[0]}x{E.shape[1]}")
    try:
        plant = Plant(A, B, C)
    except (ValueError, TypeError) as e:
        raise _err("[plant]", str(e)) from None
    return plant, E


def _pairs_from_list(lst: Any, plant: Plant) -> tuple[NeuronPair, ...]:
    if isinstance(lst, Mapping):
        lst = [lst]
    if not isinstance(lst, list) or not lst:
        raise _err("[[pairs]]", "at least one neuron pair is required ([[pairs]] tables with alpha, mu, delta)")
    m = np.asarray(plant.B).shape[1]
    p = np.asarray(plant.C).shape[0]
    pairs = []
    for k, t in enumerate(lst):
        where = f"pairs[{k}]"
        _check_keys(t, _PAIR_KEYS, where, required={"alpha", "mu", "delta"})
        alpha = _pair_value(t["alpha"], f"{where}.alpha", positive=True)
        mu = _pair_value(t["mu"], f"{where}.mu", nonneg=True)
        delta = _pair_value(t["delta"], f"{where}.delta", positive=True)
        out = int(_number(t.get("output", 0), f"{where}.output", integer=True, nonneg=True))
        inp = int(_number(t.get("input", 0), f"{where}.input", integer=True, nonneg=True))
        if out >= p:
            raise _err(f"{where}.output", f"{out} out of range (plant has {p} output{'s' if p > 1 else ''})")
        if inp >= m:
            raise _err(f"{where}.input", f"{inp} out of range (plant has {m} input{'s' if m > 1 else ''})")
        try:
            pairs.append(NeuronPair(alpha, mu, delta, output=out, input=inp))
        except (ValueError, TypeError) as e:
            raise _err(where, str(e)) from None
    return tuple(pairs)


def _signal_from_table(t: Mapping, where: str, t_final: float, channels: int) -> PiecewiseLinear:
    _check_keys(t, _SIGNAL_KEYS, where)
    if "random" in t:
        if any(k in t for k in ("times", "values")):
            raise _err(where, "give either 'random' or 'times'/'values', not both")
        r = t["random"]
        _check_keys(r, _RANDOM_KEYS, f"{where}.random", required={"step", "amplitude"})
        step = _number(r["step"], f"{where}.random.step", positive=True)
        amp = _number(r["amplitude"], f"{where}.random.amplitude", nonneg=True)
        seed = r.get("seed")
        if seed is not None:
            seed = int(_number(seed, f"{where}.random.seed", integer=True, nonneg=True))
        tf = _number(r.get("t_final", t_final), f"{where}.random.t_final", positive=True)
        ch = int(_number(r.get("channels", channels), f"{where}.random.channels", integer=True, positive=True))
        if ch != channels:
            raise _err(f"{where}.random.channels", f"expected {channels} channel{'s' if channels > 1 else ''}, got {ch}")
        sig = PiecewiseLinear.uniform_random(tf, step, amp, seed=seed, channels=ch)
        if t.get("after") is not None:
            raise _err(f"{where}.after", "not supported together with 'random'")
        return sig
    if "times" not in t or "values" not in t:
        raise _err(where, "needs 'times' and 'values' (or 'random = { step, amplitude, seed }')")
    times = _array(t["times"], f"{where}.times")
    values = _array(t["values"], f"{where}.values")
    if times.ndim != 1 or times.size == 0:
        raise _err(f"{where}.times", "expected a non-empty flat list of breakpoint times")
    if np.any(np.diff(times) <= 0):
        raise _err(f"{where}.times", "breakpoint times must be strictly increasing")
    if values.ndim not in (1, 2) or values.shape[0] != times.size:
        raise _err(f"{where}.values", f"expected {times.size} values (one per breakpoint, or one row of channels each), "
                                      f"got shape {values.shape}")
    ch = 1 if values.ndim == 1 else values.shape[1]
    if ch != channels:
        raise _err(f"{where}.values", f"expected {channels} channel{'s' if channels > 1 else ''}, got {ch}")
    after = t.get("after", "hold")
    if after not in ("hold", "zero"):
        raise _err(f"{where}.after", f"must be \"hold\" or \"zero\", got {after!r}")
    try:
        return PiecewiseLinear(times, values, after=after)
    except (ValueError, TypeError) as e:
        raise _err(where, str(e)) from None


def scenario_from_dict(d: Mapping, *, name: str = "scenario") -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML document (raises :class:`ScenarioError`)."""
    _check_keys(d, _TOP_KEYS, "", required=set())
    if "plant" not in d:
        raise _err("", "missing [plant] table")
    if "pairs" not in d:
        raise _err("", "missing [[pairs]] (at least one neuron pair)")
    plant, E = _plant_from_table(d["plant"])
    n = np.asarray(plant.A).shape[0]
    p = np.asarray(plant.C).shape[0]
    pairs = _pairs_from_list(d["pairs"], plant)
    K = len(pairs)
    nm = d.get("name", name)
    if not isinstance(nm, str) or not nm:
        raise _err("name", "must be a non-empty string")
    desc = d.get("description", "")
    if not isinstance(desc, str):
        raise _err("description", "must be a string")
    t_final = _number(d.get("t_final", 20.0), "t_final", positive=True)
    if not math.isfinite(t_final):
        raise _err("t_final", "must be finite")
    max_jumps = int(_number(d.get("max_jumps", 10**7), "max_jumps", integer=True, nonneg=True))
    state_bound = _number(d.get("state_bound", math.inf), "state_bound", positive=True)
    flow = d.get("flow", "auto")
    if flow not in FLOWS:
        raise _err("flow", f"must be one of {', '.join(repr(f) for f in FLOWS)}, got {flow!r}")

    x0 = None
    if "initial_state" in d:
        x0 = _array(d["initial_state"], "initial_state")
        if x0.ndim == 0:
            x0 = x0.reshape(1)
        if x0.ndim != 1 or x0.size != n:
            raise _err("initial_state", f"expected {n} value{'s' if n > 1 else ''} (one per state), got shape {x0.shape}")
    xi0 = None
    if "initial_potentials" in d:
        xi0 = _array(d["initial_potentials"], "initial_potentials")
        if xi0.ndim == 1 and K == 1 and xi0.size == 2:
            xi0 = xi0.reshape(1, 2)
        if xi0.shape != (K, 2):
            raise _err("initial_potentials", f"expected shape ({K}, 2) (one [xi1, xi2] per pair), got {xi0.shape}")

    v = _signal_from_table(d["disturbance"], "[disturbance]", t_final,
                           (E.shape[1] if E is not None else np.asarray(plant.B).shape[1])) if "disturbance" in d else None
    if E is not None and v is None:
        raise _err("[plant].E", "a disturbance matrix needs a [disturbance] signal")
    w = _signal_from_table(d["noise"], "[noise]", t_final, p) if "noise" in d else None

    out = d.get("output", {})
    _check_keys(out, _OUTPUT_KEYS, "[output]")
    spf = int(_number(out.get("samples_per_flow", 16), "[output].samples_per_flow", integer=True, nonneg=True))
    ss0 = _number(out["steady_state_start"], "[output].steady_state_start", nonneg=True) if "steady_state_start" in out else None
    ss1 = _number(out["steady_state_end"], "[output].steady_state_end", positive=True) if "steady_state_end" in out else None
    sc = Scenario(
        name=nm, plant=plant, pairs=pairs, t_final=t_final, initial_state=x0, initial_potentials=xi0,
        max_jumps=max_jumps, state_bound=state_bound, disturbance=v, disturbance_matrix=E, noise=w,
        samples_per_flow=spf, steady_state_start=ss0, steady_state_end=ss1, description=desc, flow=flow,
    )
    t0, t1 = sc.steady_state
    if not t0 < t1:
        raise _err("[output]", f"steady-state window must satisfy start < end, got [{t0:g}, {t1:g}]")
    return sc


# ----------------------------------------------------------------------------------------------- built-ins
def _paper() -> Scenario:
    return Scenario(
        name="paper",
        description="Numerical example of the paper: A = B = C = 1, alpha = 0.5, mu = 0.5, delta = 0.1, x0 = 20",
        plant=Plant([[1.0]], [[1.0]], [[1.0]]),
        pairs=(NeuronPair(0.5, 0.5, 0.1),),
        t_final=20.0,
        initial_state=np.array([20.0]),
        initial_potentials=np.zeros((1, 2)),
        steady_state_start=10.0,
    )


def _paper_noisy(seed: int = 1) -> Scenario:
    t_final = 20.0
    return Scenario(
        name="paper-noisy",
        description="Asymmetric neurons with disturbance v and measurement noise w (uniform in [-0.1, 0.1] every 0.01 s)",
        plant=Plant([[1.0]], [[1.0]], [[1.0]]),
        pairs=(NeuronPair((0.3, 0.5), (0.2, 0.5), (0.1, 0.2)),),
        t_final=t_final,
        initial_state=np.array([20.0]),
        initial_potentials=np.zeros((1, 2)),
        disturbance=PiecewiseLinear.uniform_random(t_final, 0.01, 0.1, seed=seed),
        noise=PiecewiseLinear.uniform_random(t_final, 0.01, 0.1, seed=seed + 1),
        steady_state_start=10.0,
    )


BUILTIN_SCENARIOS: dict[str, Callable[[], Scenario]] = {
    "paper": _paper,
    "paper-noisy": _paper_noisy,
}


def builtin_scenarios() -> dict[str, str]:
    """Names and one-line descriptions of the built-in scenarios."""
    return {k: f().description for k, f in BUILTIN_SCENARIOS.items()}


def load_scenario(spec: str | os.PathLike) -> Scenario:
    """A built-in scenario by name (``"paper"``, ``"paper-noisy"``) or a TOML file path."""
    s = os.fspath(spec)
    if s in BUILTIN_SCENARIOS and not os.path.exists(s):
        return BUILTIN_SCENARIOS[s]()
    path = Path(s)
    if not path.exists() and not s.endswith(".toml"):
        raise ScenarioError(f"{s}: no such file (and not a built-in scenario: {', '.join(BUILTIN_SCENARIOS)})")
    doc = read_toml(path, ScenarioError)
    try:
        return scenario_from_dict(doc, name=path.stem)
    except ScenarioError as e:
        raise ScenarioError(f"{s}: {e}") from None
