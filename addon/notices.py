"""Warnings a run collects (values clamped, an empty frame) and notes on what it did (what
resampling cost an export), printed only once it has succeeded: ``warning: <path>: …``
and ``note: <path>: …`` lines on stderr (the CLI's promise, addon/cli.py)."""
from __future__ import annotations

_pending: list = []


def warn(message: str, path: str | None) -> None:
    _pending.append(f"warning: {path}: {message}" if path else f"warning: {message}")


def note(message: str, path: str | None) -> None:
    _pending.append(f"note: {path}: {message}" if path else f"note: {message}")


def clear() -> None:
    _pending.clear()


def pending() -> list:
    """The warning lines collected since ``clear``, in order."""
    return list(_pending)
