"""vrmath._validate, the one place of the argument rules: shapes (exact ranks, named
sizes, alternatives), finiteness, real scalars, index ranges and weights.

Property tests with the nasty cases (NaN, inf, wrong rank, empty arrays, zero and
negative weights, sums off by 1e-3); the oracle of each is written here independently
(``np.argwhere`` for the first bad entry, the spec's meaning spelt out by hand).
"""
from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from vrmath import _validate as V

shapes = hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=5)


def _message(exc, call) -> str:
    with pytest.raises(exc) as info:
        call()
    return str(info.value)


# ---- shapes --------------------------------------------------------------------------
@given(shapes, st.integers(0, 4))
def test_a_spec_with_the_exact_sizes_or_names_accepts_the_shape(shape, n_named):
    a = np.zeros(shape)
    named = tuple("ABCD"[i] if i < n_named else d for i, d in enumerate(shape))
    bound = V.check_shape(a, "x", named)
    assert bound == {"ABCD"[i]: shape[i] for i in range(min(n_named, len(shape)))}
    assert V.check_shape(a, "x", (...,) + shape[len(shape) // 2:]) == {}


@given(shapes, st.integers(1, 3))
def test_a_wrong_rank_is_refused_naming_argument_spec_and_shape(shape, extra):
    a = np.zeros(shape + (1,) * extra)
    spec = tuple("N" if i == 0 else d for i, d in enumerate(shape))
    msg = _message(ValueError, lambda: V.check_shape(a, "arg", spec))
    want = "(" + ", ".join(map(str, spec)) + ("," if len(spec) == 1 else "") + ")"
    want = "be a scalar" if spec == () else f"have shape {want}"
    assert msg == f"arg must {want}, got shape {a.shape}"


@given(hnp.array_shapes(min_dims=1, max_dims=3, min_side=1, max_side=5), st.data())
def test_a_wrong_size_is_refused(shape, data):
    i = data.draw(st.integers(0, len(shape) - 1))
    spec = list(shape)
    spec[i] = shape[i] + data.draw(st.integers(1, 3))
    with pytest.raises(ValueError, match=re.escape(f"got shape {shape}")):
        V.check_shape(np.zeros(shape), "x", tuple(spec))


def test_named_sizes_fixed_repeated_and_bounded():
    w = np.zeros((3, 2))
    msg = _message(ValueError, lambda: V.check_shape(w, "weights", ("V", "B"), sizes={"B": 4},
                                                     why=" with one column per bone"))
    assert msg == "weights must have shape (V, B) = (3, 4) with one column per bone, got shape (3, 2)"
    assert V.check_shape(np.zeros((2, 2)), "m", ("N", "N")) == {"N": 2}
    with pytest.raises(ValueError, match=r"m must have shape \(N, N\), got shape \(2, 3\)"):
        V.check_shape(np.zeros((2, 3)), "m", ("N", "N"))
    # empty arrays: fine for a shape rule, refused when a size has a minimum
    assert V.check_shape(np.zeros((0, 3)), "gyro", ("N", 3)) == {"N": 0}
    msg = _message(ValueError, lambda: V.check_shape(np.zeros((0, 3)), "gyro", ("N", 3),
                                                     at_least={"N": 1}, why=" samples"))
    assert msg == "gyro must have shape (N, 3) with N >= 1 samples, got shape (0, 3)"


def test_alternatives_and_scalars():
    assert V.check_shape(np.float64(1.0), "s", [(), (..., 3)]) == {}
    assert V.check_shape(np.zeros((5, 3)), "s", [(), (..., 3)]) == {}
    msg = _message(ValueError, lambda: V.check_shape(np.zeros(2), "s", [(), (..., 3)]))
    assert msg == "s must be a scalar or have shape (..., 3), got shape (2,)"
    msg = _message(ValueError, lambda: V.check_shape(np.zeros((1, 1, 2)), "w", [("K",), ("F", "K")]))
    assert msg == "w must have shape (K,) or (F, K), got shape (1, 1, 2)"


@pytest.mark.parametrize("bad,exc,word", [
    ("abc", TypeError, "real numbers"), (None, TypeError, "real numbers"),
    ([1, "x"], TypeError, "real numbers"), ([1j, 0], TypeError, "real"),
    ([[1, 2], [3]], TypeError, "real numbers"),
])
def test_as_float_array_refuses_what_is_not_real_numbers(bad, exc, word):
    assert word in _message(exc, lambda: V.as_float_array(bad, "q", (..., 4)))


# ---- finiteness ----------------------------------------------------------------------
@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=1, max_dims=3, min_side=1, max_side=6),
                  elements=st.one_of(st.floats(-1e3, 1e3),
                                     st.sampled_from([np.nan, np.inf, -np.inf]))))
def test_check_finite_names_the_first_bad_entry(a):
    bad = np.argwhere(~np.isfinite(a))
    if not len(bad):
        V.check_finite(a, "x")
        return
    idx = tuple(int(i) for i in bad[0])
    msg = _message(ValueError, lambda: V.check_finite(a, "x"))
    assert msg == f"x must be finite, but x[{', '.join(map(str, idx))}] = {a[idx]}"


def test_check_finite_of_empty_and_scalar():
    V.check_finite(np.zeros((0, 4)), "q")
    assert _message(ValueError, lambda: V.check_finite(np.float64(np.nan), "t")) == \
        "t must be finite, but t[] = nan"


@given(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 10)))
def test_as_real(x):
    if np.isfinite(x):
        assert V.as_real(x, "t") == float(x)
    else:
        assert _message(ValueError, lambda: V.as_real(x, "t")) == f"t must be finite, got {x!r}"
    if not (np.isfinite(x) and x > 0):
        with pytest.raises(ValueError, match=r"tau must be a finite number > 0 \(seconds\)"):
            V.as_real(x, "tau", positive=True, what=" (seconds)")


@pytest.mark.parametrize("bad", [True, "1.0", None, [1.0], np.zeros(2)])
def test_as_real_refuses_what_is_not_one_number(bad):
    assert "t must be a real number of seconds" in _message(
        TypeError, lambda: V.as_real(bad, "t", what=" of seconds"))


def test_as_real_allows_infinity_when_asked():
    assert V.as_real(np.inf, "tau_motion", positive=True, allow_inf=True) == np.inf
    with pytest.raises(ValueError, match="must be a number > 0"):
        V.as_real(-np.inf, "tau_motion", positive=True, allow_inf=True)


# ---- indices -------------------------------------------------------------------------
@given(hnp.arrays(np.int64, hnp.array_shapes(min_dims=2, max_dims=2, min_side=0, max_side=6),
                  elements=st.integers(-2, 6)), st.integers(1, 5), st.data())
def test_check_index_range_names_the_first_bad_used_index(idx, n, data):
    used = data.draw(hnp.arrays(np.bool_, idx.shape))
    bad = np.argwhere(((idx < 0) | (idx >= n)) & used)
    if not len(bad):
        V.check_index_range(idx, "weights", n, used=used, row="vertex", item=("bone", "bones"))
        return
    v, k = bad[0]
    msg = _message(ValueError, lambda: V.check_index_range(
        idx, "weights", n, used=used, row="vertex", item=("bone", "bones")))
    assert msg == (f"weights: bone index out of range: vertex {v} refers to bone {idx[v, k]}, "
                   f"but there are {n} bones (valid indices 0..{n - 1})")


def test_as_index_array():
    assert V.as_index_array([[0, 1, 2]], "faces", ("F", 3)).dtype == np.int64
    assert V.as_index_array(np.zeros((0, 3)), "faces", ("F", 3)).shape == (0, 3)   # empty
    assert V.as_index_array([[0.0, 2.0]], "idx", ("V", "K"), integral_floats=True).tolist() == [[0, 2]]
    for bad in ([[0.5, 1.0]], [[np.nan, 1.0]]):
        with pytest.raises(TypeError, match="idx must be integers, got dtype float64"):
            V.as_index_array(bad, "idx", ("V", "K"), integral_floats=True)
    with pytest.raises(ValueError, match=r"faces must have shape \(F, 3\), got shape \(3,\)"):
        V.as_index_array([0, 1, 2], "faces", ("F", 3))


# ---- weights -------------------------------------------------------------------------
unit_rows = hnp.arrays(np.float64, st.tuples(st.integers(1, 6), st.integers(1, 4)),
                       elements=st.floats(0.0, 1.0)).filter(lambda w: np.all(w.sum(axis=1) > 0.1))


@given(unit_rows)
def test_weights_summing_to_one_pass_and_renormalise_exactly(w):
    u = w / w.sum(axis=1, keepdims=True)
    assert V.check_weights(u, tol=1e-12) is u
    np.testing.assert_allclose(V.check_weights(w, tol=None, renormalize=True).sum(axis=1), 1.0,
                               rtol=0, atol=1e-15)


@given(unit_rows, st.data())
def test_sums_off_by_1e3(w, data):
    """Off by 1e-3: refused at the skinning tolerance (1e-6), naming the worst vertex;
    accepted by glTF's 1e-3 (where the renormalised weights sum to one)."""
    u = w / w.sum(axis=1, keepdims=True)
    v = data.draw(st.integers(0, len(u) - 1))
    off = u.copy()
    off[v] *= 1.0 + data.draw(st.sampled_from([1e-3, -1e-3, 0.999e-3]))
    s = off.sum(axis=1)
    worst = int(np.argmax(np.abs(s - 1.0)))
    msg = _message(ValueError, lambda: V.check_weights(off, "w", hint="; fix it"))
    assert msg == (f"w: the weights of each vertex must sum to 1 (within 1e-06), but vertex "
                   f"{worst} sums to {s[worst]:.9g}; fix it")
    ok = np.abs(s - 1.0) <= 1e-3
    if ok.all():
        back = V.check_weights(off, tol=1e-3, renormalize=True)
        np.testing.assert_allclose(back.sum(axis=1), 1.0, rtol=0, atol=1e-15)
    else:
        with pytest.raises(ValueError, match="within 0.001"):
            V.check_weights(off, tol=1e-3, renormalize=True)


@given(unit_rows, st.data())
def test_negative_weights_name_the_first_one(w, data):
    u = w / w.sum(axis=1, keepdims=True)
    v, k = data.draw(st.integers(0, len(u) - 1)), data.draw(st.integers(0, u.shape[1] - 1))
    u[v, k] = -data.draw(st.floats(1e-12, 2.0))
    first = np.argwhere(u < 0)[0]
    msg = _message(ValueError, lambda: V.check_weights(u, "weights"))
    assert msg == (f"weights must be non-negative, but vertex {first[0]} has weight "
                   f"{u[tuple(first)]:.6g} for bone {first[1]}")
    # free weights (blend shapes) take any finite value
    assert V.check_weights(u, nonnegative=False, tol=None) is u


@given(unit_rows, st.data())
def test_zero_rows_cannot_be_renormalised(w, data):
    v = data.draw(st.integers(0, len(w) - 1))
    w[v] = 0.0
    msg = _message(ValueError, lambda: V.check_weights(w, "weights", tol=None, renormalize=True))
    assert msg.startswith(f"weights: vertex {int(np.argmax(~w.any(axis=1)))} has all weights zero")
    with pytest.raises(ValueError, match="must sum to 1"):
        V.check_weights(w)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_weights(bad):
    w = np.full((3, 2), 0.5)
    w[2, 1] = bad
    for kw in ({}, {"nonnegative": False, "tol": None}, {"tol": None, "renormalize": True}):
        assert _message(ValueError, lambda: V.check_weights(w, "weights", **kw)) == \
            f"weights must be finite, but weights[2, 1] = {bad}"


def test_empty_weights():
    w = np.zeros((0, 3))
    assert V.check_weights(w) is w
    assert V.check_weights(w, tol=None, renormalize=True).shape == (0, 3)
    idx, ww, dense = V.as_weights((np.zeros((0, 4), int), np.zeros((0, 4))))
    assert idx.shape == ww.shape == (0, 4) and not dense


def test_sparse_weights_check_their_bones_where_the_weight_is_not_zero():
    idx = np.array([[0, 9], [1, 0]])
    w = np.array([[1.0, 0.0], [0.5, 0.5]])
    V.check_weights(w, indices=idx, n_bones=2)          # bone 9 has weight 0: padding
    idx[1, 0] = 2
    with pytest.raises(ValueError, match="vertex 1 refers to bone 2, but there are 2 bones"):
        V.check_weights(w, indices=idx, n_bones=2)
    idx[1, 0] = -1
    with pytest.raises(ValueError, match=r"refers to bone -1 \(bone indices start at 0\)"):
        V.check_weights(w, indices=idx, n_bones=None)


@given(shapes)
def test_as_weights_shapes(shape):
    """Dense weights are (V, B), sparse ones two (V, K) arrays of one shape."""
    w = np.full(shape, 0.5)
    if len(shape) == 2:
        idx, ww, dense = V.as_weights(w)
        assert dense and idx.shape == ww.shape == shape
        assert (idx == np.arange(shape[1])).all()
    else:
        with pytest.raises(ValueError, match=r"weights must have shape \(V, B\)"):
            V.as_weights(w)
    assume(len(shape) != 2)
    with pytest.raises(ValueError, match=r"same shape \(V, K\)"):
        V.as_weights((np.zeros(shape, int), w))
