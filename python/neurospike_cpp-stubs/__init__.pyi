"""
Compiled exact-timing engine of neurospike.

Simulates a continuous-time LTI plant in closed loop with leaky integrate-and-fire neuron
pairs as a hybrid system: flows in closed form (rigorous Taylor models of the augmented
linear flow), every threshold crossing and output sign switch located to machine precision.
Most users want the `neurospike` package, which wraps this module; it is documented so that
it can also be used on its own.
"""
from __future__ import annotations
import collections.abc
import enum
import numpy
import numpy.typing
import typing
__all__: list[str] = ['BatchOutcome', 'BatchResult', 'FlowMethod', 'Metrics', 'NeuronPair', 'PiecewiseLinear', 'RandomSignal', 'Simulator', 'System', 'Termination', 'apply_jumps', 'auto_flow', 'block_decomposition', 'run', 'run_batch', 'run_sweep', 'sample_arc']
class NeuronPair:
    """
    A pair of leaky integrate-and-fire neurons on one output and one input of the plant.
    
    Index 0 of each parameter is neuron 1 (integrates max(0, y), fires -alpha[0]), index 1 is
    neuron 2 (integrates max(0, -y), fires +alpha[1]).
    """
    def __getstate__(self) -> tuple:
        ...
    def __init__(self, *, alpha: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(2)"], mu: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(2)"], delta: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(2)"], output: typing.SupportsInt | typing.SupportsIndex = 0, input: typing.SupportsInt | typing.SupportsIndex = 0) -> None:
        """
        alpha, mu, delta: (neuron 1, neuron 2) amplitudes (> 0), leaks (>= 0), thresholds (> 0); output: row of C watched; input: column of B kicked.
        """
    def __setstate__(self, arg0: tuple) -> None:
        ...
    @property
    def alpha(self) -> tuple[float, float]:
        """
        Spike amplitudes (neuron 1, neuron 2).
        """
    @property
    def delta(self) -> tuple[float, float]:
        """
        Firing thresholds (neuron 1, neuron 2).
        """
    @property
    def input(self) -> int:
        """
        Column of B the pair kicks.
        """
    @property
    def mu(self) -> tuple[float, float]:
        """
        Leak rates (neuron 1, neuron 2).
        """
    @property
    def output(self) -> int:
        """
        Row of C the pair watches.
        """
class PiecewiseLinear:
    """
    A piecewise-linear signal: breakpoints `times` (strictly increasing) and `values`
    (len(times), channels), linear in between; the first value is held before the first
    breakpoint, the last one after the last breakpoint unless `zero_after`.
    """
    def __getstate__(self) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], bool]:
        ...
    def __init__(self, *, times: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], values: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], zero_after: bool = False) -> None:
        """
        times (m,) strictly increasing; values (m, channels); zero_after: zero after the last breakpoint instead of holding the last value.
        """
    def __setstate__(self, arg0: tuple) -> None:
        ...
    @property
    def times(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        Breakpoints (m,).
        """
    @property
    def values(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        Values at the breakpoints (m, channels).
        """
    @property
    def zero_after(self) -> bool:
        """
        Zero after the last breakpoint.
        """
class System:
    """
    The closed loop: x' = A x + E v(t), y = C x + w(t), with neuron pairs kicking x along B.
    Validated on construction; bad shapes or values raise ValueError naming the problem.
    """
    def __getstate__(self) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], list, typing.Any, typing.Any, typing.Any]:
        ...
    def __init__(self, *, A: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], B: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], C: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], pairs: collections.abc.Sequence[NeuronPair], E: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"] | None = None, disturbance: PiecewiseLinear | None = None, noise: PiecewiseLinear | None = None) -> None:
        """
        A (n, n), B (n, m), C (p, n); pairs: list of NeuronPair; E (n, channels of disturbance); disturbance v and noise w (p channels): PiecewiseLinear or None.
        """
    def __setstate__(self, arg0: tuple) -> None:
        ...
    @property
    def A(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        State matrix (n, n).
        """
    @property
    def B(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        Input matrix (n, m): column i is the kick direction of input i.
        """
    @property
    def C(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        Output matrix (p, n).
        """
    @property
    def E(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        Disturbance matrix (n, channels); empty without a disturbance.
        """
    @property
    def npairs(self) -> int:
        """
        Number of neuron pairs K.
        """
    @property
    def nstates(self) -> int:
        """
        Number of states n.
        """
    @property
    def pairs(self) -> list[NeuronPair]:
        """
        The neuron pairs.
        """
class Termination(enum.Enum):
    """
    Why a simulation stopped.
    """
    DIVERGED: typing.ClassVar[Termination]
    INTERRUPTED: typing.ClassVar[Termination]
    MAX_JUMPS: typing.ClassVar[Termination]
    NON_FINITE: typing.ClassVar[Termination]
    RUNNING: typing.ClassVar[Termination]
    STATE_BOUND: typing.ClassVar[Termination]
    T_FINAL: typing.ClassVar[Termination]
    @classmethod
    def __new__(cls, value):
        ...
class FlowMethod(enum.Enum):
    """
    How the flow between events is computed.
    """
    AUTO: typing.ClassVar[FlowMethod]
    BLOCK: typing.ClassVar[FlowMethod]
    MODAL: typing.ClassVar[FlowMethod]
    TAYLOR: typing.ClassVar[FlowMethod]
    @classmethod
    def __new__(cls, value):
        ...
class Metrics:
    """
    Running summaries of a run, kept whatever `record` says (read-only).
    
    Also reads as a mapping of its field names (`metrics["spikes"]`, `keys()`, `dict(metrics)`).
    max_abs_x_window is the sup of |x_i| of the arc over t >= window_start: jump sides, step ends
    and each state's turning points inside the steps; max_abs_x is the same sup over the whole run;
    max_abs_y_window is taken at jump sides and step ends only.
    """
    def __contains__(self, name: str) -> bool:
        """
        True for a field name.
        """
    def __getitem__(self, name: str) -> typing.Any:
        """
        The field `name`; KeyError for another name.
        """
    def __getstate__(self) -> tuple[int, float, float, float, float, float, float, float]:
        ...
    def __iter__(self) -> collections.abc.Iterator:
        """
        Iterate over the field names.
        """
    def __len__(self) -> int:
        """
        Number of fields.
        """
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: tuple) -> None:
        ...
    def as_dict(self) -> dict:
        """
        The fields as a dict.
        """
    def get(self, name: str, default: typing.Any = None) -> typing.Any:
        """
        The field `name`, or `default` for another name.
        """
    def keys(self) -> tuple:
        """
        The field names, in order.
        """
    @property
    def last_spike_time(self) -> float:
        """
        Time of the last spike (NaN before the first).
        """
    @property
    def max_abs_x(self) -> float:
        """
        sup |x_i| of the arc over the whole run (turning points included; NaN for a run saved before it was kept).
        """
    @property
    def max_abs_x_window(self) -> float:
        """
        sup |x_i| of the arc over t >= window_start (turning points included).
        """
    @property
    def max_abs_y_window(self) -> float:
        """
        max |y_i| over t >= window_start, at jump sides and step ends.
        """
    @property
    def min_isi(self) -> float:
        """
        Smallest inter-spike time over the whole run (inf below 2 spikes).
        """
    @property
    def min_isi_window(self) -> float:
        """
        Smallest inter-spike time whose later spike is at t >= window_start.
        """
    @property
    def spikes(self) -> int:
        """
        Spikes (jumps) so far.
        """
    @property
    def window_start(self) -> float:
        """
        Start of the steady-state window.
        """
class Simulator:
    """
    The hybrid arc of a System, advanced incrementally with exact event timing.
    
    The augmented state is z = [x; xi (pair-major, neuron 1 then 2); c] where c (present only
    with signals) is the time since the current signal piece began.
    """
    def __init__(self, system: System, initial_state: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], initial_potentials: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, n]"], *, t_final: typing.SupportsFloat | typing.SupportsIndex, max_jumps: typing.SupportsInt | typing.SupportsIndex, state_bound: typing.SupportsFloat | typing.SupportsIndex = ..., record: bool = True, window_start: typing.SupportsFloat | typing.SupportsIndex = 0.0, flow: FlowMethod = FlowMethod.AUTO, stop_diverged: bool = True) -> None:
        """
        initial_state (n,); initial_potentials (K, 2) >= 0; t_final > 0; max_jumps >= 0; state_bound > 0 stops the run when max |x_i| exceeds it; record keeps spikes and flow segments; window_start begins the window of the steady-state metrics; flow chooses how flows are computed (FlowMethod; ValueError if MODAL or BLOCK does not apply); stop_diverged stops the run with DIVERGED once its state provably outgrows what the kicks can pull back.
        """
    def advance_to(self, t: typing.SupportsFloat | typing.SupportsIndex) -> Termination:
        """
        Advance to min(t, t_final) or until the run terminates; returns the termination (RUNNING if t was reached before t_final). Releases the GIL; Ctrl-C stops promptly.
        """
    def take_segments(self) -> tuple:
        """
        Flow segment starts recorded since the last call, as a tuple (time, z (S, dim), sign (S, watched), flow) of read-only arrays and the FlowMethod the run takes (what sample_arc needs); clears them from the simulator.
        """
    def take_spikes(self) -> tuple:
        """
        Spikes recorded since the last call, as a tuple of read-only arrays (time, pair, neuron, jump, z_before (N, dim)); clears them from the simulator.
        """
    @property
    def augmented_state(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        z = [x; xi; c].
        """
    @property
    def dim(self) -> int:
        """
        Length of the augmented state z.
        """
    @property
    def flow(self) -> FlowMethod:
        """
        The flow method this run takes (TAYLOR, MODAL or BLOCK; AUTO resolved).
        """
    @property
    def flow_declined(self) -> str:
        """
        With flow=AUTO, why the other method was not taken (e.g. 'defective: ...'); '' when forced or when MODAL was taken (with BLOCK taken, why MODAL was not).
        """
    @property
    def jumps(self) -> int:
        """
        Jumps so far.
        """
    @property
    def metrics(self) -> Metrics:
        """
        Running summaries (kept even with record=False).
        """
    @property
    def potentials(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        Potentials (K, 2).
        """
    @property
    def state(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        Plant state x (n,).
        """
    @property
    def steps(self) -> int:
        """
        Flow steps so far.
        """
    @property
    def termination(self) -> Termination:
        """
        Why the run stopped, or RUNNING.
        """
    @property
    def time(self) -> float:
        """
        Time reached.
        """
    @property
    def watched(self) -> list[int]:
        """
        Outputs watched by some pair, in the order of the sign columns of the segments.
        """
class BatchOutcome:
    """
    The outcome of one run of run_batch (read-only).
    """
    @property
    def error(self) -> typing.Any:
        """
        None, or why the run could not be made.
        """
    @property
    def final_state(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        State x at t_end (n,).
        """
    @property
    def flow(self) -> FlowMethod:
        """
        The flow method the run took (TAYLOR, MODAL or BLOCK; AUTO for a run that could not be made).
        """
    @property
    def metrics(self) -> Metrics:
        """
        The run's Metrics.
        """
    @property
    def spike_neurons(self) -> numpy.typing.NDArray[numpy.int64]:
        """
        Neuron (1 or 2) of every spike of a kept run (int64).
        """
    @property
    def spike_pairs(self) -> numpy.typing.NDArray[numpy.int64]:
        """
        Pair index of every spike of a kept run (int64).
        """
    @property
    def spike_times(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Spike times of a kept run (empty otherwise).
        """
    @property
    def steps(self) -> int:
        """
        Flow steps taken.
        """
    @property
    def t_end(self) -> float:
        """
        Time reached.
        """
    @property
    def termination(self) -> Termination:
        """
        Why the run stopped (RUNNING for a run that could not be made).
        """
class BatchResult:
    """
    What run_batch returns (read-only): `len(result)` runs, `result[i]` the BatchOutcome of run i,
    and the same fields as columns (numpy arrays in run order), `kept` (runs whose spikes were
    kept) and `interrupted` (Ctrl-C stopped the batch; unfinished runs report INTERRUPTED).
    """
    def __getitem__(self, run: typing.SupportsInt | typing.SupportsIndex) -> BatchOutcome:
        """
        The BatchOutcome of run `run`.
        """
    def __len__(self) -> int:
        """
        Number of runs.
        """
    @property
    def error(self) -> list:
        """
        None, or why the run could not be made, for every run (the others still ran).
        """
    @property
    def failed(self) -> numpy.typing.NDArray[numpy.bool]:
        """
        True for every run that could not be made (its message is in `error`).
        """
    @property
    def final_state(self) -> list:
        """
        State at t_end of every run (arrays of each run's own length n).
        """
    @property
    def final_states(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        State at t_end of every run as a (runs, n_max) array, NaN-padded (NaN for a run not made).
        """
    @property
    def flow(self) -> numpy.typing.NDArray[numpy.int64]:
        """
        Int codes of the FlowMethod every run took (int64; AUTO for a run that could not be made).
        """
    @property
    def interrupted(self) -> bool:
        """
        True if Ctrl-C stopped the batch.
        """
    @property
    def kept(self) -> list[int]:
        """
        Runs whose spikes were kept (ascending).
        """
    @property
    def last_spike_time(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Metrics.last_spike_time of every run.
        """
    @property
    def max_abs_x_window(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Metrics.max_abs_x_window of every run.
        """
    @property
    def max_abs_y_window(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Metrics.max_abs_y_window of every run.
        """
    @property
    def min_isi(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Metrics.min_isi of every run.
        """
    @property
    def min_isi_window(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Metrics.min_isi_window of every run.
        """
    @property
    def spikes(self) -> numpy.typing.NDArray[numpy.int64]:
        """
        Spikes of every run (int64).
        """
    @property
    def steps(self) -> numpy.typing.NDArray[numpy.int64]:
        """
        Flow steps of every run (int64).
        """
    @property
    def t_end(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Time reached by every run.
        """
    @property
    def termination(self) -> numpy.typing.NDArray[numpy.int64]:
        """
        Int codes of Termination (int64).
        """
class RandomSignal:
    """
    A noise or disturbance that run_sweep draws for every row, exactly as
    neurospike.PiecewiseLinear.uniform_random(t_final, step, amplitude, channels=channels,
    t_start=t_start, seed=[seed[row], stream], after="zero" if zero_after else "hold") draws it.
    t_final None: the row's t_final. step_rows / amplitude_rows: per-row values, or None.
    """
    def __init__(self, *, step: typing.SupportsFloat | typing.SupportsIndex, amplitude: typing.SupportsFloat | typing.SupportsIndex, channels: typing.SupportsInt | typing.SupportsIndex, seed: typing.Any, stream: typing.SupportsInt | typing.SupportsIndex, t_start: typing.SupportsFloat | typing.SupportsIndex = 0.0, t_final: typing.SupportsFloat | typing.SupportsIndex | None = None, zero_after: bool = False, step_rows: typing.Any = None, amplitude_rows: typing.Any = None) -> None:
        ...
    @property
    def amplitude(self) -> float:
        """
        Half-width (when amplitude_rows is empty).
        """
    @property
    def rows(self) -> int:
        """
        Number of rows (seeds).
        """
    @property
    def step(self) -> float:
        """
        Spacing of the breakpoints (when step_rows is empty).
        """
    @property
    def stream(self) -> int:
        """
        Second seed word (0 disturbance, 1 noise).
        """
def apply_jumps(system: System, z_before: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], pair: typing.Annotated[numpy.typing.ArrayLike, numpy.int64], neuron: typing.Annotated[numpy.typing.ArrayLike, numpy.int64]) -> numpy.typing.NDArray[numpy.float64]:
    """
    The engine's jump map applied to each spike: z just after it, (N, dim), from z just before it (N, dim) and the neuron that fired (pair (N,), neuron 1 or 2 (N,)).
    """
def auto_flow(system: System) -> tuple[FlowMethod, str]:
    """
    The FlowMethod flow=AUTO takes for `system`, and why it declined the other one ('' if none), as a tuple (method, reason). Builds the flow (the modal basis for a large plant).
    """
def block_decomposition(A: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]", "flags.f_contiguous"], *, max_coupling: typing.SupportsFloat | typing.SupportsIndex = 10.0, max_condition: typing.SupportsFloat | typing.SupportsIndex = 10000.0, refinements: typing.SupportsInt | typing.SupportsIndex = 2) -> dict:
    """
    Block-diagonal decomposition A = X diag(A_1 .. A_m) X^-1 (real Schur form, reordering and
    Sylvester splits with ||Z||_F <= max_coupling, blocks refined against exact residuals).
    
    Returns a dict: ``info`` ("success", "invalid input", "no convergence", "ill-conditioned",
    "not accurate") and ``message``; ``X``, ``Xinv``; ``condition`` (||X||_1 ||X^-1||_1,
    balanced); ``correction`` (relative last refinement step); ``residual``
    (||A X - X D||_1 / (||A||_1 ||X||_1)); ``blocks``, slow to fast, each a dict with ``offset``,
    ``size``, ``kind`` ("real", "complex pair", "cluster"), ``matrix``, ``eigenvalues``,
    ``min_real``, ``max_real``, ``max_imag``, ``rate`` (largest |lambda|), ``coupling`` (||Z||_F
    of its split) and ``projector_norm``.
    """
def run(system: System, initial_state: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], initial_potentials: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], t_final: typing.SupportsFloat | typing.SupportsIndex, max_jumps: typing.SupportsInt | typing.SupportsIndex, state_bound: typing.SupportsFloat | typing.SupportsIndex = ..., record: bool = True, window_start: typing.SupportsFloat | typing.SupportsIndex = 0.0, flow: FlowMethod = FlowMethod.AUTO, stop_diverged: bool = True) -> tuple:
    """
    A whole run in one call, for short runs where crossing into Python costs as much as the run: Simulator(...).advance_to(t_final) and everything it kept, as a tuple (termination as an int code of Termination, time, state, potentials, Metrics, spikes as in Simulator.take_spikes, segments as in Simulator.take_segments or None without record, the FlowMethod the run took). Positional arguments are accepted (keyword matching costs a microsecond here). Releases the GIL; Ctrl-C stops with INTERRUPTED.
    """
def run_batch(systems: collections.abc.Sequence[System], initial_states: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]", "flags.f_contiguous"], *, initial_potentials: typing.Any = None, t_final: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], max_jumps: typing.SupportsInt | typing.SupportsIndex, state_bound: typing.SupportsFloat | typing.SupportsIndex, window_start: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], workers: typing.SupportsInt | typing.SupportsIndex = 0, keep_events: collections.abc.Sequence[typing.SupportsInt | typing.SupportsIndex] = [], progress: typing.Any = None, flow: FlowMethod = FlowMethod.AUTO) -> BatchResult:
    """
    Run many independent simulations on `workers` C++ threads (0: all cores) with the GIL
    released, keeping only per-run metrics.
    
    systems: list of System (one per run, may repeat); initial_states: (runs, n_max) with each
    run taking its first n entries; initial_potentials: (runs, K_max, 2) or None (zeros);
    t_final, window_start: (runs,); max_jumps, state_bound: for every run; keep_events: indices
    of runs whose spikes are kept; progress: callable(done, total) called about every 0.05 s and
    at the end (if it raises, a RuntimeWarning says so and it is not called again; the runs are
    kept); flow: the FlowMethod of every run (AUTO: each run's own choice, reported in
    `BatchResult.flow`; a forced method that refuses a run's plant fails that run with the reason
    in `error`).
    
    Returns a BatchResult. A run that could not be made (bad input) has its message in `error`
    and never stops the others.
    """
def run_sweep(base: System, initial_states: typing.Any, *, t_final: typing.Any, window_start: typing.Any, max_jumps: typing.SupportsInt | typing.SupportsIndex, state_bound: typing.SupportsFloat | typing.SupportsIndex, alpha: typing.Any = None, mu: typing.Any = None, delta: typing.Any = None, initial_potentials: typing.Any = None, matrix_entries: collections.abc.Sequence[tuple[str, typing.SupportsInt | typing.SupportsIndex, typing.SupportsInt | typing.SupportsIndex]] = [], matrix_values: typing.Any = None, noise: RandomSignal | None = None, disturbance: RandomSignal | None = None, workers: typing.SupportsInt | typing.SupportsIndex = 0, keep_events: collections.abc.Sequence[typing.SupportsInt | typing.SupportsIndex] = [], progress: typing.Any = None, flow: FlowMethod = FlowMethod.AUTO) -> BatchResult:
    """
    Run the rows of a sweep given as columns on `workers` C++ threads (0: all cores) with the GIL
    released: each row's System is `base` with its own values, made on the worker thread.
    
    initial_states: (rows, n); t_final, window_start: (rows,); alpha, mu, delta,
    initial_potentials: (rows, K, 2) or None (the base's values; zero potentials);
    matrix_entries: [("A"|"B"|"C", i, j)] with matrix_values (rows, len(matrix_entries));
    noise, disturbance: RandomSignal drawn per row (replacing the base's), or None; max_jumps,
    state_bound: for every row; keep_events, progress, flow: as in run_batch.
    
    Returns a BatchResult. A row whose values are invalid (delta <= 0, say) has its message in
    `error` and never stops the others; a columns' shape that does not fit the base raises
    ValueError before any row runs.
    """
def sample_arc(system: System, segment_time: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], segment_z: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], segment_sign: typing.Annotated[numpy.typing.ArrayLike, numpy.int8], t_end: typing.SupportsFloat | typing.SupportsIndex, times: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], *, flow: FlowMethod) -> dict:
    """
    Exact values at `times` of an arc recorded by Simulator (its segments: time (S,), z (S, dim), sign (S, watched)) up to t_end, by `flow`, the FlowMethod the run took (as take_segments gives it; AUTO raises ValueError): a dict of (T, n) states, (T, 2K) potentials, (T, p) measured and true outputs. Post-jump values at jump instants.
    """
__version__: str = '0.1.0'
