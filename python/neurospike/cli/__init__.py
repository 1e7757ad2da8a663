"""The ``neurospike`` command line.

    neurospike run SCENARIO [--out FILE.rrd] [--spawn | --connect [URL] | --serve] [--plot FIG.png]
                            [--samples-per-flow N] [--t-final T] [--max-jumps N] [--no-stop-diverged] [--json]
                            [--no-progress]
    neurospike plot SCENARIO [SCENARIO ...] [-o FIG.png] [--zoom T0 T1] [--t-final T]
    neurospike list
    neurospike guarantee SCENARIO [--json]
    neurospike sweep SWEEP.toml ...          (see neurospike.cli.sweep)
    neurospike design SCENARIO --ultimate-bound B | --bounds B1,B2,... [--plot FIG.png]  (neurospike.cli.design)

SCENARIO is a built-in name (``neurospike list``) or a TOML file (see :mod:`neurospike.scenarios`).
Bad input (a bad argument, file or option: an :class:`~neurospike.errors.InvalidInputError`, or a
file that cannot be opened) prints one line on stderr and exits with status 2. ``run`` exits 4 when
the run diverged (``DIVERGED``, ``STATE_BOUND``, ``NON_FINITE``) and 130 when Ctrl-C stopped it, every
file it was writing valid up to the stop. Any other exception is an internal error: one line asking to
report it, status 70 (``EX_SOFTWARE``), the traceback with ``NEUROSPIKE_DEBUG=1`` (docs/reference/cli.md
has the table).
"""

from __future__ import annotations

import os
import sys
from typing import Any, Sequence


from ..errors import CliError, InvalidInputError
from .args import EXIT_INTERNAL, EXIT_USAGE, Parser, one_line

__all__ = ["main", "build_parser", "summarize", "CliError"]


def __getattr__(name: str) -> Any:
    if name == "summarize":  # loads the simulator: only when asked for
        from .run import summarize

        return summarize
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _version() -> str:
    # the package's own version, not importlib.metadata's (which costs more than the rest of the command)
    from ..version import __version__

    return __version__


def build_parser() -> Parser:
    """The ``neurospike`` parser with every subcommand."""
    p = Parser(
        prog="neurospike",
        description="Simulate neuromorphic (spiking) control of LTI plants; log to Rerun, plot paper-style figures.",
        epilog="SCENARIO is a built-in name (see 'neurospike list') or a TOML file.",
    )
    # the subcommands load the simulator, its plots and Rerun: imported here, not with the package
    from .design import add_design_parser
    from .run import add_run_parsers
    from .sweep import add_sweep_parser

    p.add_argument("--version", action="version", version=f"neurospike {_version()}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    add_run_parsers(sub)
    add_sweep_parser(sub)
    add_design_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point (``neurospike = "neurospike.cli:main"``). Returns the exit status."""
    if list(sys.argv[1:] if argv is None else argv) == ["--version"]:  # at once, without the subcommands' imports
        print(f"neurospike {_version()}")
        return 0
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse: --help / usage errors
        return int(e.code or 0) if not isinstance(e.code, str) else EXIT_USAGE
    prog = f"neurospike {args.command}"
    try:
        return int(args.func(args) or 0)
    except InvalidInputError as e:  # CliError, ScenarioError, SweepFileError, every argument check
        print(f"{prog}: error: {one_line(e)}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # e.g. piped into `head`
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:  # pragma: no cover
            pass
        return 0
    except OSError as e:
        print(f"{prog}: error: {one_line(e.strerror or e)}{': ' + str(e.filename) if e.filename else ''}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - not bad input: a bug of neurospike or of what it runs on
        if os.environ.get("NEUROSPIKE_DEBUG"):
            raise
        print(f"{prog}: internal error: {type(e).__name__}: {one_line(e)} (not a problem of the input: please "
              f"report it with the command; NEUROSPIKE_DEBUG=1 shows the traceback)", file=sys.stderr)
        return EXIT_INTERNAL
