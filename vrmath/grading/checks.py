"""Helpers for the test cells of the exercises.

They turn whatever a student's function returned into a plain ``float64`` array with a
message that says what was wrong (``None``, wrong shape, NaN), compare rotations up to
the sign of a quaternion, and turn a test cell's checks into partial credit: nbgrader
gives a test cell the number its last expression evaluates to.

A test cell is one :class:`Tally`: visible *examples* (the student reads their code and
their messages) and hidden *checks* (only their labels are shown), each of a *kind*
(``"maths"``, ``"robustness"`` or ``"validation"``).  The mathematics earns
:data:`MATHS_SHARE` of the cell's points, the other kinds share the rest, and within a
kind every example or check counts the same, so a function that is right except for one
case loses that case's share, not the cell. A cell none of whose mathematics passes earns
nothing (a function returning zeros of the right shape is not "robust").

>>> t = Tally(points=2)
>>> with t.example("one is one"):
...     assert 1 == 1, "one is not one"
>>> t.check("this one fails", lambda: 1 / 0)
>>> t.score()
examples passed: 1 of 1
hidden checks passed: 0 of 1 (not passed: this one fails)
1.0
"""
from __future__ import annotations

import contextlib
import os
import sys
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Iterator

import numpy as np

__all__ = ["as_array", "same_rotation", "max_error", "Tally", "rng", "grading", "stderr_to_stdout",
           "explain", "MATHS_SHARE", "KINDS"]

#: The kinds of checks, and what they are called in the feedback.
KINDS = {"maths": "mathematics", "robustness": "robustness", "validation": "input validation"}
#: Share of a cell's points earned by the mathematics when it has checks of other kinds.
MATHS_SHARE = 0.8


def grading() -> bool:
    """True while nbgrader validates or autogrades the notebook (skip the scenes then).

    >>> isinstance(grading(), bool)
    True
    """
    return bool(os.environ.get("NBGRADER_EXECUTION"))


def _autograding() -> bool:
    """True while nbgrader autogrades (never raise then: the score is the cell's number)."""
    return os.environ.get("NBGRADER_EXECUTION") == "autograde"


def stderr_to_stdout() -> None:
    """Send what Python code writes to ``sys.stderr`` to the cell's ordinary output.

    nbgrader counts any text on stderr in a test cell as a failure (so does its Validate
    button), but correct code may well write there: ``warnings``, ``logging``, a tqdm
    progress bar, a ``print(..., file=sys.stderr)``.  The set-up cell calls this once; all
    of these look ``sys.stderr`` up when they write or when they are created, so they then
    write to stdout.  (The course's ``nbgrader_config.py`` also drops whatever still
    reaches stderr, such as a C library writing to file descriptor 2, before grading.)
    """
    sys.stderr = sys.stdout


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


def explain(exc: BaseException) -> str:
    """What an exception raised while checking a student's work means, for the student.

    An ``AssertionError`` is a test's own message; ``NotImplementedError`` (the release's
    answer cells raise it) means the function is not written yet.

    >>> def quat_multiply(q, p):
    ...     raise NotImplementedError()
    >>> try:
    ...     quat_multiply(1, 2)
    ... except NotImplementedError as e:
    ...     print(explain(e))
    quat_multiply is not implemented yet (it still raises NotImplementedError)
    >>> explain(NameError("name 'q_head' is not defined"))
    "q_head is not defined yet: write its answer cell and run it (name 'q_head' is not defined)"
    """
    if type(exc) is not NotImplementedError and isinstance(exc, NotImplementedError) and str(exc):
        return str(exc)          # a subclass with its own message (a withheld library function)
    if isinstance(exc, NotImplementedError):
        frames = traceback.extract_tb(exc.__traceback__) if exc.__traceback__ else []
        where = frames[-1].name if frames else ""
        if where and where != "<module>" and not where.startswith("<"):
            return f"{where} is not implemented yet (it still raises NotImplementedError)"
        return "not implemented yet (an answer cell still raises NotImplementedError)"
    if isinstance(exc, NameError):
        name = getattr(exc, "name", None) or str(exc).split("'")[1 if "'" in str(exc) else 0]
        return f"{name} is not defined yet: write its answer cell and run it ({exc})"
    if isinstance(exc, AssertionError):
        return str(exc) or "an assertion failed"
    return f"your code raised {type(exc).__name__}: {exc}"


@dataclass
class _Result:
    label: str
    kind: str
    visible: bool
    ok: bool
    message: str = ""


class Tally:
    """The examples and checks of one test cell, turned into partial credit.

    Parameters
    ----------
    points : float
        The points of the test cell.
    """

    def __init__(self, points: float) -> None:
        self.points = float(points)
        self.results: list[_Result] = []

    @staticmethod
    def _kind(kind: str) -> str:
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {sorted(KINDS)}, got {kind!r}")
        return kind

    @contextlib.contextmanager
    def example(self, label: str, kind: str = "maths") -> Iterator[None]:
        """A visible example: the code in the ``with`` block passes if it raises nothing.

        Its failure message (the ``assert``'s) is shown to the student.  While grading the
        cell goes on, so the other examples and checks still earn their share; otherwise
        :meth:`score` raises, so a failed example shows as a failed cell.
        """
        self._kind(kind)
        try:
            yield
        except Exception as exc:     # a wrong answer may crash; KeyboardInterrupt (timeout) stops
            self.results.append(_Result(label, kind, True, False, explain(exc)))
        else:
            self.results.append(_Result(label, kind, True, True))

    def check(self, label: str, fn: Callable[[], Any], kind: str = "maths") -> None:
        """A hidden check: run ``fn``; it passes if it returns something true and raises
        no Exception.  ``label`` describes the case for the student (never the answer)."""
        self._kind(kind)
        try:
            ok = bool(fn())
        except NotImplementedError as exc:
            self.results.append(_Result(label, kind, False, False, explain(exc)))
            return
        except Exception:  # a wrong answer may well crash
            ok = False
        except BaseException as exc:    # the grader's interrupt (a timeout) must stop the cell,
            # but without the frames of the hidden check: a traceback would name its functions
            raise exc.with_traceback(None) from None
        self.results.append(_Result(label, kind, False, ok))

    def shares(self) -> dict[str, float]:
        """Fraction of the points each kind present in this cell earns.

        >>> t = Tally(4)
        >>> t.check("a", lambda: True); t.check("b", lambda: True, kind="validation")
        >>> t.shares()
        {'maths': 0.8, 'validation': 0.2}
        """
        kinds = [k for k in KINDS if any(r.kind == k for r in self.results)]
        others = [k for k in kinds if k != "maths"]
        if "maths" not in kinds or not others:
            return {k: 1.0 / len(kinds) for k in kinds}
        return {k: MATHS_SHARE if k == "maths" else round((1.0 - MATHS_SHARE) / len(others), 12) for k in kinds}

    def _points(self) -> float:
        if not any(r.ok for r in self.results if r.kind == "maths") and any(
                r.kind == "maths" for r in self.results):
            return 0.0           # robust or careful about bad input, but never right: nothing
        got = 0.0
        for kind, share in self.shares().items():
            mine = [r for r in self.results if r.kind == kind]
            got += share * sum(r.ok for r in mine) / len(mine)
        return round(self.points * got, 4)

    def score(self) -> float:
        """Print what passed and return the cell's points earned, rounded to 1e-4.

        Outside autograding a failed example raises an AssertionError with its message
        (so the student and nbgrader's Validate button see the cell fail).
        """
        shown = [r for r in self.results if r.visible]
        hidden = [r for r in self.results if not r.visible]
        lines = []
        missing = sorted({r.message for r in self.results if "not implemented yet" in r.message})
        lines += missing
        if shown:
            lines.append(f"examples passed: {sum(r.ok for r in shown)} of {len(shown)}")
            lines += [f"  not passed: {r.label}: {r.message}" for r in shown if not r.ok]
        if hidden:
            msg = f"hidden checks passed: {sum(r.ok for r in hidden)} of {len(hidden)}"
            failed = [r.label for r in hidden if not r.ok]
            if failed:
                msg += " (not passed: " + "; ".join(failed) + ")"
            lines.append(msg)
        elif shown:
            lines.append("hidden checks with more cases run when your notebook is graded")
        points = self._points()
        if len(self.shares()) > 1:
            lines.append(f"{points:g} of {self.points:g} points (" + ", ".join(
                f"{KINDS[k]} {round(100 * s)}%" for k, s in self.shares().items()) + ")")
        print("\n".join(lines))
        failed_examples = [r for r in shown if not r.ok]
        if failed_examples and not _autograding():
            raise AssertionError("\n".join(
                [f"{len(failed_examples)} of {len(shown)} examples not passed:"]
                + [f"- {r.label}: {r.message}" for r in failed_examples]))
        return points
