"""Hypothesis strategies for rotations, including the nasty cases by construction."""
from __future__ import annotations

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

SEQS_TAIT_BRYAN = ["xyz", "xzy", "yxz", "yzx", "zxy", "zyx"]
SEQS_PROPER = ["xyx", "xzx", "yxy", "yzy", "zxz", "zyz"]
SEQS = [s for base in SEQS_TAIT_BRYAN + SEQS_PROPER for s in (base, base.upper())]

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False, width=64)
angle = st.floats(-2 * np.pi, 2 * np.pi, allow_nan=False, width=64)

#: Angles that matter: 0, +-pi, 2pi, tiny ones, and values a hair away from them.
special_angle = st.sampled_from(
    [0.0, np.pi, -np.pi, 2 * np.pi, np.pi / 2, -np.pi / 2, 1e-12, -1e-12,
     np.pi - 1e-9, np.pi + 1e-9, 1e-9, np.pi / 2 - 1e-9, np.pi / 2 + 1e-9]
)
any_angle = st.one_of(angle, special_angle)

_vec4 = hnp.arrays(np.float64, 4, elements=st.floats(-1, 1, width=64))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


@st.composite
def unit_quat(draw) -> np.ndarray:
    """A unit quaternion: random, axis-aligned, identity-like, tiny or half turns."""
    kind = draw(st.sampled_from(["random", "random", "random", "axis", "tiny", "half"]))
    if kind == "random":
        v = draw(_vec4.filter(lambda v: np.linalg.norm(v) > 1e-3))
        return _unit(v)
    axis = draw(hnp.arrays(np.float64, 3, elements=st.floats(-1, 1, width=64))
                .filter(lambda a: np.linalg.norm(a) > 1e-3))
    axis = _unit(axis)
    if kind == "axis":
        axis = np.eye(3)[draw(st.integers(0, 2))] * draw(st.sampled_from([1.0, -1.0]))
        a = draw(any_angle)
    elif kind == "tiny":
        a = draw(st.sampled_from([1e-12, -1e-12, 1e-9, 1e-6]))
    else:
        a = draw(st.sampled_from([np.pi, np.pi - 1e-9, -np.pi, np.pi + 1e-9]))
    q = np.concatenate([[np.cos(a / 2)], np.sin(a / 2) * axis])
    return q * draw(st.sampled_from([1.0, -1.0]))


def unit_quats(n: int):
    """A stack of ``n`` unit quaternions, shape ``(n, 4)``."""
    return st.lists(unit_quat(), min_size=n, max_size=n).map(np.array)


@st.composite
def euler_angles(draw, seq: str, near_lock: bool = False) -> np.ndarray:
    """Angles for ``seq``; with ``near_lock`` the middle angle sits at or within 1e-9 of lock."""
    a0, a2 = draw(any_angle), draw(any_angle)
    proper = seq[0].lower() == seq[2].lower()
    if near_lock:
        base = draw(st.sampled_from([0.0, np.pi]) if proper else st.sampled_from([np.pi / 2, -np.pi / 2]))
        mid = base + draw(st.sampled_from([0.0, 1e-9, -1e-9, 1e-12, -1e-12]))
    else:
        mid = draw(any_angle)
    return np.array([a0, mid, a2])
