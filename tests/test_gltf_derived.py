"""glTF features VTK cannot check, against closed forms and properties.

* CUBICSPLINE: the Hermite basis written out by hand at times between keys of a derived
  file; with zero tangents the spline passes through the keys and has a closed-form
  midpoint.
* Sparse accessors over zeros (VTK 9.7 decodes them to uninitialised memory): equal, by
  construction, to the dense arrays they were built from; random arrays too (hypothesis).
* KHR_mesh_quantization: a quantized skinned rig (VTK 9.7 reads it as an empty mesh) poses
  as the float original within the quantization error; integer encodings of random data
  decode within half a quantum.
* Two JOINTS/WEIGHTS sets holding the same influences as one set pose identically.
* node.weights: the closed form ``p + sum_m a_m d_m``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gltf_files import (Derived, quantized_rig, with_interpolation, with_sparse_positions,
                        with_two_weight_sets)
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from vrmath.gltf import GltfChannel, read_gltf
from vrmath.gltf._binary import Document, read_accessor
from vrmath.gltf.scene import sample


@pytest.fixture(scope="module")
def gltf_dir(shared_data):
    return shared_data / "gltf"


def decode(d: Derived, index: int) -> np.ndarray:
    return read_accessor(Document(d.doc, None, Path("memory.gltf")), index, "test")


# ---- CUBICSPLINE ----------------------------------------------------------------------
def test_cubicspline_is_the_hermite_spline_of_the_file(gltf_dir, tmp_path):
    """SimpleMorph's weights channel with random tangents: between keys t_k, t_k+1 the
    weights are h00 v_k + h10 dt b_k + h01 v_k+1 + h11 dt a_k+1 (the spec's formula)."""
    d = with_interpolation(gltf_dir / "SimpleMorph.gltf", "CUBICSPLINE", seed=3)
    smp = d.doc["animations"][0]["samplers"][0]
    times = d.raw(smp["input"]).ravel().astype(float)
    keys = d.raw(smp["output"]).astype(float).reshape(len(times), 3, 2)  # a, v, b per key
    scene = read_gltf(d.write(tmp_path / "cubic.gltf"))
    for k in range(len(times) - 1):
        for s in (0.1, 0.5, 0.83):
            dt = times[k + 1] - times[k]
            h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
            h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
            want = (h00 * keys[k, 1] + h10 * dt * keys[k, 2] + h01 * keys[k + 1, 1]
                    + h11 * dt * keys[k + 1, 0])
            got = scene.morph_weights(0, times[k] + s * dt)
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    # outside the keys the end values hold (not the tangents' extrapolation)
    np.testing.assert_allclose(scene.morph_weights(0, -1.0), keys[0, 1])
    np.testing.assert_allclose(scene.morph_weights(0, 99.0), keys[-1, 1])


@st.composite
def keyframes(draw, width):
    n = draw(st.integers(2, 6))
    gaps = draw(hnp.arrays(float, n - 1, elements=st.floats(1e-3, 10)))
    t0 = draw(st.floats(0, 5))
    times = t0 + np.concatenate([[0.0], np.cumsum(gaps)])
    values = draw(hnp.arrays(float, (n, width), elements=st.floats(-1e3, 1e3)))
    return times, values


@settings(max_examples=60, deadline=None)
@given(keyframes(3))
def test_cubicspline_with_zero_tangents_passes_through_the_keys(kf):
    times, values = kf
    zero = np.zeros_like(values)
    ch = GltfChannel(0, "translation", "CUBICSPLINE", times, values, zero, zero)
    for k, t in enumerate(times):
        np.testing.assert_allclose(sample(ch, t), values[k], rtol=1e-12, atol=1e-9)
    # with zero tangents the midpoint is the mean of the keys (h00 = h01 = 1/2 there)
    for k in range(len(times) - 1):
        mid = 0.5 * (times[k] + times[k + 1])
        if times[k] < mid < times[k + 1]:
            np.testing.assert_allclose(sample(ch, mid), 0.5 * (values[k] + values[k + 1]),
                                       rtol=1e-9, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(keyframes(4), st.floats(0, 1))
def test_cubicspline_rotations_come_out_unit(kf, s):
    times, values = kf
    values = values + np.array([1e-3, 0, 0, 0])    # no all-zero key
    tangents = np.roll(values, 1, axis=1)
    ch = GltfChannel(0, "rotation", "CUBICSPLINE", times, values, tangents, -tangents)
    t = times[0] + s * (times[1] - times[0])
    q = sample(ch, t)
    if times[0] < t < times[1]:       # between keys: the interpolated value, normalised
        assert abs(np.linalg.norm(q) - 1) < 1e-12


# ---- sparse accessors -----------------------------------------------------------------
@pytest.mark.parametrize("name", ["SimpleMorph.gltf", "RiggedSimple.gltf",
                                  "AnimatedMorphCube.gltf"])
def test_sparse_over_zeros_decodes_to_the_dense_arrays(gltf_dir, tmp_path, name):
    dense = read_gltf(gltf_dir / name)
    f = with_sparse_positions(gltf_dir / name, zero_base=True).write(tmp_path / name)
    sparse = read_gltf(f)
    for a, b in zip(dense.meshes[0].primitives, sparse.meshes[0].primitives):
        np.testing.assert_array_equal(a.positions, b.positions)
        if a.target_positions is not None:
            np.testing.assert_array_equal(a.target_positions, b.target_positions)
    node = dense.mesh_nodes()[0]
    np.testing.assert_array_equal(dense.pose_mesh(node, 0.7), sparse.pose_mesh(node, 0.7))


@settings(max_examples=80, deadline=None)
@given(hnp.arrays(np.float32, st.tuples(st.integers(1, 40), st.sampled_from([1, 3, 4])),
                  elements=st.floats(-1e6, 1e6, width=32)),
       st.booleans(), st.data())
def test_sparse_encoding_of_random_arrays_decodes_to_the_same_array(dense, over_base, data):
    base = None
    if over_base:
        base = dense.copy()
        rows = data.draw(st.lists(st.integers(0, len(dense) - 1), unique=True))
        base[rows] = -7.5
    d = Derived.empty()
    # a sparse accessor substitutes at least one element (sparse.count >= 1)
    assume((dense != (0 if base is None else base)).any())
    i = d.sparse_accessor(dense, base)
    np.testing.assert_array_equal(decode(d, i), dense)


# ---- quantization ---------------------------------------------------------------------
@settings(max_examples=80, deadline=None)
@given(st.sampled_from([np.int8, np.uint8, np.int16, np.uint16]),
       st.integers(1, 50), st.integers(0, 2**31 - 1))
def test_normalized_integers_decode_within_half_a_quantum(dtype, n, seed):
    info = np.iinfo(dtype)
    lo = -1.0 if info.min < 0 else 0.0
    x = np.random.default_rng(seed).uniform(lo, 1.0, size=(n, 3))
    x[0] = [lo, 1.0, 0.0]                           # the ends of the range
    d = Derived.empty()
    i = d.accessor(np.round(x * info.max).astype(dtype), normalized=True)
    got = decode(d, i)
    assert got.dtype == np.float64
    assert np.abs(got - x).max() <= 0.5 / info.max + 1e-12
    if info.min < 0:   # the most negative code is -1 too (spec: max(c / max, -1))
        j = d.accessor(np.full((1, 3), info.min, dtype=dtype), normalized=True)
        np.testing.assert_array_equal(decode(d, j), -1.0)


def test_quantized_rig_poses_as_the_float_original(gltf_dir, tmp_path):
    d, q = quantized_rig(gltf_dir / "RiggedSimple.gltf")
    scene = read_gltf(d.write(tmp_path / "quantized_rig.gltf"))
    orig = read_gltf(gltf_dir / "RiggedSimple.gltf")
    prim = scene.meshes[0].primitives[0]
    assert prim.weights.dtype == np.float64 and np.allclose(prim.weights.sum(axis=1), 1)
    w0 = orig.meshes[0].primitives[0].weights
    for t in (0.0, 0.5, 1.3, 2.2):
        J = orig.joint_matrices(1, t)
        ours, want = scene.pose_mesh(1, t), orig.pose_mesh(1, t)
        # error bound: position quantum through the blended matrix, plus weight rounding
        # times the spread of the joints' images of the vertex
        p = np.c_[orig.meshes[0].primitives[0].positions, np.ones(len(w0))]
        images = np.einsum("vkij,vj->vki", J[orig.meshes[0].primitives[0].joints], p)[..., :3]
        spread = np.linalg.norm(images - want[:, None], axis=2).max(axis=1)
        norm = np.linalg.norm(J[:, :3, :3], ord=2, axis=(1, 2)).max()
        bound = norm * q * np.sqrt(3) / 2 + np.abs(prim.weights - w0).sum(axis=1) * spread
        assert np.all(np.linalg.norm(ours - want, axis=1) <= bound + 1e-9)
        assert np.abs(ours - want).max() > 0      # really re-encoded


# ---- two weight sets, node weights ----------------------------------------------------
@pytest.mark.parametrize("name", ["CesiumMan.glb", "RiggedSimple.gltf"])
def test_two_weight_sets_pose_as_one(gltf_dir, tmp_path, name):
    one = read_gltf(gltf_dir / name)
    two = read_gltf(with_two_weight_sets(gltf_dir / name).write(tmp_path / "two.gltf"))
    node = one.mesh_nodes()[0]
    prim = two.meshes[one.nodes[node].mesh].primitives[0]
    assert prim.joints.shape[1] == 8
    w1 = one.meshes[one.nodes[node].mesh].primitives[0].weights
    for t in (0.3, 1.1):
        np.testing.assert_allclose(two.pose_mesh(node, t), one.pose_mesh(node, t),
                                   atol=1e-12 * np.ptp(one.pose_mesh(node, t)).max() + 1e-12)
    if name == "CesiumMan.glb":   # the second set matters: some vertices have 3+ joints
        assert (w1[:, 2:] > 0).any()


def test_node_weights_closed_form(gltf_dir, tmp_path):
    d = Derived(gltf_dir / "SimpleMorph.gltf")
    d.doc["nodes"][0]["weights"] = [0.25, 0.9]
    scene = read_gltf(d.write(tmp_path / "nw.gltf"))
    prim = scene.meshes[0].primitives[0]
    want = prim.positions + 0.25 * prim.target_positions[0] + 0.9 * prim.target_positions[1]
    np.testing.assert_allclose(scene.pose_mesh(0), want, rtol=0, atol=1e-15)
    # an animation of the weights overrides the node's weights (spec: animated value wins)
    keys = scene.animations[0].channels[0]
    np.testing.assert_allclose(scene.morph_weights(0, keys.times[1]), keys.values[1])


def test_in_the_wild_variants_read(gltf_dir, tmp_path):
    """Percent-encoded buffer URIs, required extensions that do not change geometry, and
    channels without a node (extensions' targets) read and pose as the original."""
    import json
    import shutil
    doc = json.loads((gltf_dir / "RiggedSimple.gltf").read_text())
    shutil.copy(gltf_dir / doc["buffers"][0]["uri"], tmp_path / "Rigged Simple.bin")
    doc["buffers"][0]["uri"] = "Rigged%20Simple.bin"
    doc["extensionsUsed"] = doc["extensionsRequired"] = ["KHR_texture_transform",
                                                         "KHR_materials_emissive_strength"]
    doc["animations"][0]["channels"].append({"sampler": 0, "target": {"path": "pointer"}})
    f = tmp_path / "wild.gltf"
    f.write_text(json.dumps(doc))
    a, b = read_gltf(gltf_dir / "RiggedSimple.gltf"), read_gltf(f)
    assert len(b.animations[0].channels) == len(a.animations[0].channels)
    np.testing.assert_array_equal(a.pose_mesh(1, 0.8), b.pose_mesh(1, 0.8))
