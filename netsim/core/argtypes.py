"""argparse value types shared by the netsim verbs (one-line errors that name the value)."""

from __future__ import annotations

import argparse


def _whole(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None


def positive_int(text: str) -> int:
    v = _whole(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return v


def nonnegative_int(text: str) -> int:
    v = _whole(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must not be negative")
    return v


def decibels(text: str) -> float:
    """A level in dB: a finite number in [-300, 300] (NaN, ±inf and overflowing powers refused)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not -300 <= v <= 300:
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number of dB in [-300, 300]")
    return v


def open_unit_interval(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0 < v < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be in (0, 1)")
    return v


def protocol_list(text: str) -> str:
    """``--protocols a,b``: at least one name; returned as "a,b" without blanks (split it with
    ``.split(",")``; the schema checks that the names are known)."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"{text!r} names no protocol (e.g. cadic,sisa)")
    return ",".join(names)


def subnet_list(text: str) -> list[int]:
    """``--subnet n[,m...]``: subnetwork indices (>= 0), at least one."""
    try:
        out = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a list of subnetwork indices (e.g. 0,3)") from None
    if not out or min(out) < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a list of subnetwork indices (e.g. 0,3)")
    return out


def executor(text: str) -> str:
    """``--executor``: 'local' or dask://HOST:PORT (checked before a run directory is made)."""
    if text == "local" or (text.split("://", 1)[0] in ("dask", "tcp") and text.split("://", 1)[-1] and "://" in text):
        return text
    raise argparse.ArgumentTypeError(f"{text!r}: use 'local' or dask://HOST:PORT")
