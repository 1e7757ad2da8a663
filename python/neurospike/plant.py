"""The plant: a continuous-time LTI system x' = A x + B u, y = C x, built from matrices or
from a python-control model."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike

from .errors import InvalidInputError
from .validation import real_matrix

__all__ = ["Plant", "as_plant"]


@dataclass(frozen=True, eq=False, init=False)
class Plant:
    """A continuous-time LTI plant ``x' = A x + B u``, ``y = C x`` (no feedthrough).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
        Column ``i`` is the direction along which a spike on input ``i`` kicks the state.
    C : array_like, shape (p, n)
    states, inputs, outputs : sequence of str, optional
        Names of the states, inputs and outputs, as python-control's ``ct.ss(..., states=,
        inputs=, outputs=)`` takes them. They label the plots and the Rerun series and go back
        to python-control in :meth:`to_control`. Default ``x0, x1, ...``, ``u0, ...``, ``y0, ...``.

    Attributes
    ----------
    state_labels, input_labels, output_labels : tuple of str
        The names (python-control's attribute names), the defaults where none was given.

    Raises
    ------
    ValueError
        If a matrix is empty, not finite, or the shapes do not agree, or a list of names has the
        wrong length, repeats a name or holds something else than strings.

    Examples
    --------
    >>> import neurospike as ns
    >>> plant = ns.Plant([[1.0]], [[1.0]], [[1.0]])
    >>> plant.nstates, plant.ninputs, plant.noutputs
    (1, 1, 1)
    >>> ns.Plant([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]],
    ...          states=["position", "velocity"]).state_labels
    ('position', 'velocity')
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    # the names given (None: the defaults), kept apart so that to_control() hands python-control
    # only names the user chose
    _names: tuple[tuple[str, ...] | None, tuple[str, ...] | None, tuple[str, ...] | None]

    def __init__(self, A: ArrayLike, B: ArrayLike, C: ArrayLike, *, states: Sequence[str] | None = None,
                 inputs: Sequence[str] | None = None, outputs: Sequence[str] | None = None) -> None:
        A = real_matrix(A, "A")
        B = real_matrix(B, "B")
        C = real_matrix(C, "C")
        n = A.shape[0]
        if A.shape != (n, n):
            raise InvalidInputError(f"A must be square, got shape {A.shape}")
        if B.shape[0] != n:
            if B.ndim == 2 and B.shape == (1, n) and n > 1:
                raise InvalidInputError(f"B must have {n} rows, got shape {B.shape} (a row vector? use a column)")
            raise InvalidInputError(f"B must have {n} rows, got shape {B.shape}")
        if C.shape[1] != n:
            raise InvalidInputError(f"C must have {n} columns, got shape {C.shape}")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "_names", (_labels(states, n, "states"), _labels(inputs, B.shape[1], "inputs"),
                                            _labels(outputs, C.shape[0], "outputs")))

    @property
    def state_labels(self) -> tuple[str, ...]:
        """Names of the states (default ``x0, x1, ...``)."""
        return self._names[0] or tuple(f"x{i}" for i in range(self.nstates))

    @property
    def input_labels(self) -> tuple[str, ...]:
        """Names of the inputs, the columns of B (default ``u0, u1, ...``)."""
        return self._names[1] or tuple(f"u{i}" for i in range(self.ninputs))

    @property
    def output_labels(self) -> tuple[str, ...]:
        """Names of the outputs, the rows of C (default ``y0, y1, ...``)."""
        return self._names[2] or tuple(f"y{i}" for i in range(self.noutputs))

    def named(self) -> dict[str, tuple[str, ...]]:
        """The names that were given, as keyword arguments of :class:`Plant` (``states=``, ...)."""
        return {k: v for k, v in zip(("states", "inputs", "outputs"), self._names) if v is not None}

    @property
    def nstates(self) -> int:
        """Number of states n."""
        return self.A.shape[0]

    @property
    def ninputs(self) -> int:
        """Number of inputs m (columns of B)."""
        return self.B.shape[1]

    @property
    def noutputs(self) -> int:
        """Number of outputs p (rows of C)."""
        return self.C.shape[0]

    @classmethod
    def from_control(cls, sys: Any) -> "Plant":
        """Build a plant from a continuous-time python-control model.

        Transfer functions are realised with :func:`control.ss` (MIMO realisations may need
        slycot, as python-control says). The model's state, input and output names are kept,
        except python-control's generated defaults (``x[0]``, ``u[0]``, ``y[0]``, ...).

        Raises
        ------
        ValueError
            If the model is discrete-time, or its feedthrough D is not zero: a spike is a
            Dirac impulse, which D would pass straight to the output the neurons integrate.
        """
        import control as ct

        if isinstance(sys, Plant):
            return sys
        if not isinstance(sys, (ct.StateSpace, ct.TransferFunction)):
            raise InvalidInputError(
                f"expected a python-control StateSpace or TransferFunction, got {type(sys).__name__}"
            )
        if not ct.isctime(sys, strict=False) or (sys.dt not in (None, 0)):
            raise InvalidInputError(f"the plant must be continuous-time, got dt = {sys.dt}")
        ss = ct.ss(sys) if isinstance(sys, ct.TransferFunction) else sys
        D = np.asarray(ss.D, dtype=float)
        if D.size and np.any(D != 0):
            raise InvalidInputError(
                "the plant's feedthrough D must be zero (a spike is an impulse; D would put a "
                f"Dirac in y), got D = {D.tolist()}"
            )
        if ss.nstates == 0:
            raise InvalidInputError("the plant has no states (a static gain cannot be spike-controlled)")
        names = {key: list(labels) for key, labels, sig in (("states", ss.state_labels, "x"),
                                                            ("inputs", ss.input_labels, "u"),
                                                            ("outputs", ss.output_labels, "y"))
                 if [str(s) for s in labels] != [f"{sig}[{i}]" for i in range(len(labels))]}
        return cls(np.asarray(ss.A), np.asarray(ss.B), np.asarray(ss.C), **names)

    def to_control(self) -> Any:
        """The plant as a :class:`control.StateSpace` with D = 0, with the names that were given."""
        import control as ct

        return ct.ss(self.A, self.B, self.C, np.zeros((self.noutputs, self.ninputs)),
                     **{k: list(v) for k, v in self.named().items()})

    def __repr__(self) -> str:
        return f"Plant(nstates={self.nstates}, ninputs={self.ninputs}, noutputs={self.noutputs})"


def _labels(names: Sequence[str] | None, count: int, what: str) -> tuple[str, ...] | None:
    """``names`` checked: ``count`` distinct non-empty strings (or None)."""
    if names is None:
        return None
    if isinstance(names, str):
        raise InvalidInputError(f"{what} must be a list of {count} names, got the string {names!r}")
    out = tuple(names)
    if len(out) != count:
        raise InvalidInputError(f"{what} must hold {count} names, got {len(out)}")
    bad = [s for s in out if not isinstance(s, str) or not s]
    if bad:
        raise InvalidInputError(f"{what} must be non-empty strings, got {bad[0]!r}")
    if len(set(out)) != len(out):
        raise InvalidInputError(f"{what} must be distinct, got {list(out)}")
    return out


def as_plant(plant: Any) -> Plant:
    """Return ``plant`` as a :class:`Plant` (python-control models are converted)."""
    if isinstance(plant, Plant):
        return plant
    return Plant.from_control(plant)
