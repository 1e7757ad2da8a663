"""Every exception neurospike raises on purpose, each a subclass of a builtin.

Bad input -- an argument, a file or a combination neurospike refuses -- raises an
:class:`InvalidInputError` (a :class:`ValueError`; :class:`InvalidTypeError` for an argument of
the wrong type is a :class:`TypeError` too) with a message naming the problem, before any work.
Every class here is one. Anything else that escapes neurospike (a plain ``ValueError`` from
deep inside, an error of a dependency) is not the caller's fault: the command line tells the
two apart (exit status 2 for bad input, 70 for an internal error). python-control's
``exception.py`` is the pattern.
"""

from __future__ import annotations

from typing import Any

__all__ = ["InvalidInputError", "InvalidTypeError", "InputFileError", "ScenarioError", "SweepFileError", "NotApplicableError", "InfeasibleDesignError",
           "CliError", "keyboard_interrupt"]


class InvalidInputError(ValueError):
    """Bad input: a value, a shape or a combination of arguments that neurospike refuses, named in
    the message. The base of every error neurospike raises on purpose."""


class InvalidTypeError(InvalidInputError, TypeError):
    """An argument of a type neurospike does not take (``except TypeError`` catches it too)."""


class InputFileError(InvalidInputError):
    """A TOML input file (scenario or sweep) could not be read; the message is one line."""


class ScenarioError(InputFileError):
    """A scenario file or built-in name could not be turned into a :class:`~neurospike.Scenario`."""


class SweepFileError(InputFileError):
    """A sweep TOML file could not be read."""


class NotApplicableError(InvalidInputError):
    """Theorem 1 does not apply, so no guarantee is computed.

    Raised for plants outside the theorem: ``a <= 0``, more than one state, ``c*b <= 0``,
    nonzero feedthrough, a discrete-time model, asymmetric neuron pairs, or more than one
    pair. :func:`~neurospike.guarantee_for` also raises it when no ``rho`` in ``(0, 1)``
    satisfies the threshold condition.
    """


class InfeasibleDesignError(InvalidInputError):
    """No parameter choice meets the requested design specification."""


class CliError(InvalidInputError):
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
