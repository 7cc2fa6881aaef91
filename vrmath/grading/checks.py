"""Helpers for the test cells of the exercises.

They turn whatever a student's function returned into a plain ``float64`` array with a
message that says what was wrong (``None``, wrong shape, NaN), compare rotations up to
the sign of a quaternion, and count hidden checks for partial credit: nbgrader gives a
test cell the number its last expression evaluates to.

>>> t = Tally(points=2)
>>> t.check("one is one", lambda: 1 == 1)
>>> t.check("this one fails", lambda: 1 / 0)
>>> t.score()
hidden checks passed: 1 of 2 (not passed: this one fails)
1.0
"""
from __future__ import annotations

import os
from typing import Any, Callable

import numpy as np

__all__ = ["as_array", "same_rotation", "max_error", "Tally", "rng", "grading"]


def grading() -> bool:
    """True while nbgrader validates or autogrades the notebook (skip the scenes then).

    >>> isinstance(grading(), bool)
    True
    """
    return bool(os.environ.get("NBGRADER_EXECUTION"))


def rng(seed: int) -> np.random.Generator:
    """A seeded random generator, so hidden checks are the same for every student."""
    return np.random.default_rng(seed)


def as_array(x: Any, what: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``x`` as a new plain ``float64`` ndarray, or an AssertionError saying what is wrong.

    ``np.array`` copies into a base-class array and never dispatches to a foreign
    ``__array_function__``, so an object cannot pretend to be equal to anything.

    Parameters
    ----------
    x : object
        What the student's function returned.
    what : str
        How to name it in a message, e.g. ``"quat_multiply(i, j)"``.
    shape : tuple of int, optional
        The expected shape.

    >>> as_array([1, 2], "f()", (2,))
    array([1., 2.])
    >>> as_array(None, "f()")
    Traceback (most recent call last):
    ...
    AssertionError: f() returned None: is a `return` statement missing?
    """
    if x is None:
        raise AssertionError(f"{what} returned None: is a `return` statement missing?")
    try:
        a = np.array(x, dtype=np.float64, copy=True, subok=False)
    except (TypeError, ValueError) as exc:
        raise AssertionError(
            f"{what} returned a {type(x).__name__} that is not an array of numbers ({exc})"
        ) from None
    if shape is not None and a.shape != tuple(shape):
        raise AssertionError(f"{what} has shape {a.shape}, expected shape {tuple(shape)}")
    if not np.isfinite(a).all():
        raise AssertionError(f"{what} contains NaN or infinity: is something divided by zero?")
    return a


def max_error(got: np.ndarray, want: np.ndarray) -> float:
    """Largest absolute difference between two arrays of the same shape.

    >>> max_error(np.array([1.0, 2.0]), np.array([1.0, 2.5]))
    0.5
    """
    return float(np.max(np.abs(np.asarray(got, float) - np.asarray(want, float)), initial=0.0))


def same_rotation(q: np.ndarray, p: np.ndarray, atol: float = 1e-9) -> bool:
    """True if unit quaternions ``q`` and ``p`` (shape ``(..., 4)``) are the same rotations.

    ``q`` and ``-q`` are the same rotation, so each pair is compared up to sign.

    >>> same_rotation(np.array([0.0, 1, 0, 0]), np.array([0.0, -1, 0, 0]))
    True
    """
    q, p = np.asarray(q, float), np.asarray(p, float)
    d = np.minimum(np.abs(q - p).max(axis=-1), np.abs(q + p).max(axis=-1))
    return bool(np.all(d <= atol))


class Tally:
    """Counts hidden checks and turns them into partial credit.

    Parameters
    ----------
    points : float
        The points of the test cell.
    """

    def __init__(self, points: float) -> None:
        self.points = float(points)
        self.passed: list[str] = []
        self.failed: list[str] = []

    def check(self, label: str, fn: Callable[[], Any]) -> None:
        """Run ``fn``; it passes if it returns something true and raises no Exception.

        ``label`` describes the case for the student (never the expected answer).
        """
        try:
            ok = bool(fn())
        except Exception:  # a wrong answer may well crash; KeyboardInterrupt still stops
            ok = False
        (self.passed if ok else self.failed).append(label)

    def score(self) -> float:
        """Print a summary and return ``points * passed / total``, rounded to 1e-4."""
        total = len(self.passed) + len(self.failed)
        msg = f"hidden checks passed: {len(self.passed)} of {total}"
        if self.failed:
            msg += " (not passed: " + "; ".join(self.failed) + ")"
        print(msg)
        return round(self.points * len(self.passed) / max(total, 1), 4)
