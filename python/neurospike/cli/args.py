"""What every command shares: the one-line error parser, argument types, the exit status."""

from __future__ import annotations

import argparse
import math
from typing import Any, NoReturn

__all__ = ["EXIT_USAGE", "EXIT_INTERNAL", "Parser", "one_line", "nonneg_int", "pos_int", "pos_float", "unit_float", "real", "port"]

EXIT_USAGE = 2  # bad input: argparse, a TOML file, an InvalidInputError
EXIT_INTERNAL = 70  # any other exception: a bug (sysexits.h's EX_SOFTWARE)


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr (exit 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (try '{self.prog} --help')\n")


def one_line(msg: Any) -> str:
    """``msg`` as one line (what every error prints)."""
    return " ".join(str(msg).split())


def nonneg_int(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {s!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {s!r}")
    return v


def pos_float(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {s!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {s!r}")
    return v


def bounds(s: str) -> list[float]:
    """Comma-separated finite numbers >= 0 (one per channel, or one for all)."""
    try:
        vals = [float(v) for v in s.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers >= 0 separated by commas, got {s!r}") from None
    if not all(math.isfinite(v) and v >= 0 for v in vals):
        raise argparse.ArgumentTypeError(f"expected finite numbers >= 0, got {s!r}")
    return vals


def real(s: str) -> float:
    try:
        return float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {s!r}") from None


def port(s: str) -> int:
    v = nonneg_int(s)
    if not 0 < v < 65536:
        raise argparse.ArgumentTypeError(f"expected a port number 1..65535, got {s!r}")
    return v


def pos_int(s: str) -> int:
    v = nonneg_int(s)
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {s!r}")
    return v


def unit_float(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {s!r}") from None
    if not 0 < v < 1:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {s!r}")
    return v


def json_safe(v: Any) -> Any:
    """NaN / inf -> None (strict JSON), recursively."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    return v
