"""Every exception neurospike raises on purpose, each a subclass of a builtin.

Bad arguments raise plain :class:`ValueError` with a message naming the problem; the classes
here add what a caller may want to catch on its own (python-control's ``exception.py`` is the
pattern).
"""

from __future__ import annotations

from typing import Any

__all__ = ["InputFileError", "ScenarioError", "SweepFileError", "NotApplicableError", "InfeasibleDesignError",
           "CliError", "keyboard_interrupt"]


class InputFileError(ValueError):
    """A TOML input file (scenario or sweep) could not be read; the message is one line."""


class ScenarioError(InputFileError):
    """A scenario file or built-in name could not be turned into a :class:`~neurospike.Scenario`."""


class SweepFileError(InputFileError):
    """A sweep TOML file could not be read."""


class NotApplicableError(ValueError):
    """Theorem 1 does not apply, so no guarantee is computed.

    Raised for plants outside the theorem: ``a <= 0``, more than one state, ``c*b <= 0``,
    nonzero feedthrough, a discrete-time model, asymmetric neuron pairs, or more than one
    pair. :func:`~neurospike.guarantee_for` also raises it when no ``rho`` in ``(0, 1)``
    satisfies the threshold condition.
    """


class InfeasibleDesignError(ValueError):
    """No parameter choice meets the requested design specification."""


class CliError(ValueError):
    """A user-facing error of the command line: printed as one line, exit status 2."""



def keyboard_interrupt(result: Any, message: str = "interrupted") -> KeyboardInterrupt:
    """The :class:`KeyboardInterrupt` that Ctrl-C raises from a run or a sweep, with what was
    computed before it on ``result``.

    A plain :class:`KeyboardInterrupt`, not a subclass: Python ends a script that does not catch
    it as killed by SIGINT (exit status 130 in a shell, so a shell loop stops too) only for
    that exact type. Catch it to keep the partial result::

        try:
            res = ns.simulate(plant, pair, t_final=1e6, initial_state=[1.0])
        except KeyboardInterrupt as stop:
            res = stop.result     # termination INTERRUPTED, every spike up to the stop

    ``result`` is the :class:`~neurospike.SimulationResult` of :func:`~neurospike.simulate`,
    or the table (or :class:`~neurospike.sweep.SweepOutput`) of the rows a sweep finished.
    """
    stop = KeyboardInterrupt(message)
    stop.result = result  # type: ignore[attr-defined]
    return stop
