"""argparse value types shared by every ``acrov`` subcommand: one message per rule."""

from __future__ import annotations

import argparse
import math
from typing import Callable

__all__ = ["finite_float", "positive_float", "whole_number", "seed", "port", "PLANT_HELP"]

#: The help of every ``--plant`` option.
PLANT_HELP = ("plant: a name (the data folder's plants/, then the shipped appendix-e, pool, pool-estimates) or a "
              "plant file; replaces the scenario's (default: the scenario's, appendix-e when it names none)")


def finite_float(text: str) -> float:
    """A finite number (NaN and infinities are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return value


def whole_number(minimum: int, maximum: int | None = None, *, what: str = "a whole number") -> Callable[[str], int]:
    """A type accepting integers in [minimum, maximum]; the message says ``what`` is expected."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            bounds = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
            raise argparse.ArgumentTypeError(f"expected {what} {bounds}, got {value}")
        return value

    return parse


seed = whole_number(0, what="a seed")
port = whole_number(0, 65535, what="a port")
