"""glTF skinning and morphing against VTK's own glTF code, at several animation times.

Two VTK oracles, both evaluating the file themselves (node hierarchy, animation sampling,
skins, inverse bind matrices, morph weights; see ``gltf_files.py``):

* ``vtkGLTFReader`` with ``ApplyDeformationsToGeometry`` deforms the vertices on the CPU:
  its output positions are compared with ``GltfScene.pose_mesh`` directly.
* ``vtkGLTFImporter`` (the scene importer) does the deformation in its vertex shader; the
  test applies the shader's formula to the uniforms and arrays VTK sets up.

They run on the five shared Khronos samples and on files derived from them here
(CUBICSPLINE and STEP sampling, sparse accessors, quantized attributes, node weights,
weights that sum to 1 only within float rounding), wherever VTK reads the feature.  VTK
evaluates in float32 (its slerp too), so positions agree to about 1e-6 of the model size;
the tolerance is ``TOL = 2e-4`` times the model's extent.
"""
from __future__ import annotations

import numpy as np
import pytest
from gltf_files import (Derived, VtkImporter, glb_bytes, quantized_morph_cube, split_glb,
                        vtk_reader_positions, with_interpolation, with_scaled_weights,
                        with_sparse_positions)

from vrmath.io import read_gltf

TOL = 2e-4
SAMPLES = ["SimpleSkin.gltf", "RiggedSimple.gltf", "SimpleMorph.gltf", "CesiumMan.glb",
           "AnimatedMorphCube.gltf"]
TIMES = [0.0, 0.3, 0.77, 1.0, 1.9, 3.3, 10.0]   # inside, on keys, and past the end


@pytest.fixture(scope="module")
def gltf_dir(shared_data):
    return shared_data / "gltf"


def assert_matches_vtk(path, importer: bool = True, times=TIMES, min_motion=0.05):
    """``pose_mesh`` of the first mesh node equals both VTK evaluators at ``times``; the
    mesh really moves (by ``min_motion`` of its size) so that the check means something.
    Returns the largest deviation from VTK, as a fraction of the model's size."""
    scene = read_gltf(path)
    node = scene.mesh_nodes()[0]
    rest = scene.pose_mesh(node, 0.0)
    extent = np.ptp(rest, axis=0).max()
    oracle = VtkImporter(path) if importer else None
    moved = worst = 0.0
    for t in times:
        ours = scene.pose_mesh(node, t)
        (by_reader,) = vtk_reader_positions(path, t)
        np.testing.assert_allclose(ours, by_reader, atol=TOL * extent, err_msg=f"{path.name} t={t}")
        worst = max(worst, np.abs(ours - by_reader).max() / extent)
        if oracle is not None:
            by_importer = oracle.positions(t)
            np.testing.assert_allclose(ours, by_importer, atol=TOL * extent,
                                       err_msg=f"{path.name} t={t} (importer)")
            worst = max(worst, np.abs(ours - by_importer).max() / extent)
        moved = max(moved, np.abs(ours - rest).max())
    assert moved > min_motion * extent   # the animation really deforms the mesh
    return worst


@pytest.mark.parametrize("name", SAMPLES)
def test_samples_match_vtk_reader_and_importer(gltf_dir, name):
    assert_matches_vtk(gltf_dir / name)


@pytest.mark.parametrize("name", ["SimpleSkin.gltf", "RiggedSimple.gltf", "SimpleMorph.gltf",
                                  "CesiumMan.glb"])
@pytest.mark.parametrize("interpolation", ["CUBICSPLINE", "STEP"])
def test_cubicspline_and_step_match_vtk(gltf_dir, tmp_path, name, interpolation):
    """Every sampler switched to CUBICSPLINE (random tangents) or STEP."""
    f = with_interpolation(gltf_dir / name, interpolation).write(
        tmp_path / f"{interpolation}_{name.split('.')[0]}.gltf")
    assert read_gltf(f).animations[0].channels[0].interpolation == interpolation
    assert_matches_vtk(f)


@pytest.mark.parametrize("name", ["RiggedSimple.gltf", "SimpleMorph.gltf",
                                  "AnimatedMorphCube.gltf"])
def test_sparse_accessors_over_a_buffer_view_match_vtk(gltf_dir, tmp_path, name):
    """Positions and morph targets as sparse accessors whose base is a buffer view with
    every third row wrong; the substitutions repair it.  (VTK 9.7 decodes sparse
    accessors without a buffer view to uninitialised memory, so those are checked
    against the dense arrays in test_gltf_derived.py instead.)"""
    f = with_sparse_positions(gltf_dir / name, zero_base=False).write(tmp_path / f"sparse_{name}")
    assert read_gltf(f).meshes[0].primitives[0].positions.shape[0] > 0
    assert_matches_vtk(f)


def test_quantized_morph_cube_matches_vtk(gltf_dir, tmp_path):
    """KHR_mesh_quantization (normalized int16 positions and deltas, int8 normals).  VTK
    9.7 refuses the extension when it is required but decodes the same accessors when it
    is only used, so VTK reads that copy; vrmath reads the required one identically."""
    used, _ = quantized_morph_cube(gltf_dir / "AnimatedMorphCube.gltf", required=False)
    required, _ = quantized_morph_cube(gltf_dir / "AnimatedMorphCube.gltf", required=True)
    f = used.write(tmp_path / "quantized_used.gltf")
    assert_matches_vtk(f)
    a, b = read_gltf(f), read_gltf(required.write(tmp_path / "quantized_required.gltf"))
    for t in (0.0, 0.6, 1.4):
        np.testing.assert_array_equal(a.pose_mesh(1, t), b.pose_mesh(1, t))


@pytest.mark.parametrize("name", ["SimpleMorph.gltf", "AnimatedMorphCube.gltf"])
def test_node_weights_match_vtk_reader(gltf_dir, tmp_path, name):
    """``node.weights`` override the mesh's default weights.  The importer ignores them
    (it shades with the mesh's), so the reader is the oracle; the pose must also differ
    from the one with the mesh's weights, or the test would prove nothing."""
    d = Derived(gltf_dir / name)
    del d.doc["animations"]
    mesh_node = next(i for i, n in enumerate(d.doc["nodes"]) if "mesh" in n)
    d.doc["nodes"][mesh_node]["weights"] = [0.25, 0.9]
    f = d.write(tmp_path / f"node_weights_{name}")
    scene = read_gltf(f)
    ours = scene.pose_mesh(mesh_node)
    (by_reader,) = vtk_reader_positions(f, 0.0)
    extent = np.ptp(ours, axis=0).max()
    np.testing.assert_allclose(ours, by_reader, atol=TOL * extent)
    del d.doc["nodes"][mesh_node]["weights"]
    without = read_gltf(d.write(tmp_path / "mesh_weights.gltf")).pose_mesh(mesh_node)
    assert np.abs(without - ours).max() > 0.05 * extent


def test_weights_summing_to_one_within_rounding_match_vtk(gltf_dir, tmp_path):
    """Weights summing to 1.0008: the specification's skin matrix of the stored weights,
    applied to (p, 1), gives the point of the renormalised blend, and so does VTK."""
    f = with_scaled_weights(gltf_dir / "RiggedSimple.gltf", 1.0008).write(tmp_path / "w.gltf")
    worst = assert_matches_vtk(f, times=[0.5, 1.2, 2.0])
    assert worst < 1e-6     # dropping the homogeneous w instead would be off by 4e-4


def test_scene_structure(gltf_dir):
    skin = read_gltf(gltf_dir / "SimpleSkin.gltf")
    assert [n.parent for n in skin.nodes] == [-1, -1, 1]
    np.testing.assert_allclose(skin.skins[0].inverse_bind_matrices[1][:3, 3], [0, -1, 0])
    assert skin.meshes[0].primitives[0].joints.shape == (10, 4)
    ch = skin.animations[0].channels[0]
    assert ch.path == "rotation" and ch.interpolation == "LINEAR"
    # rotations are converted to [w, x, y, z]: the first key is the identity
    np.testing.assert_allclose(ch.values[0], [1, 0, 0, 0])
    morph = read_gltf(gltf_dir / "SimpleMorph.gltf")
    prim = morph.meshes[0].primitives[0]
    assert prim.target_positions.shape == (2, 3, 3)
    np.testing.assert_allclose(morph.meshes[0].weights, [1.0, 0.5])
    rigged = read_gltf(gltf_dir / "RiggedSimple.gltf")
    assert rigged.nodes[0].matrix is not None and rigged.nodes[2].parent == 4
    assert rigged.meshes[0].primitives[0].normals.shape == (96, 3)
    man = read_gltf(gltf_dir / "CesiumMan.glb")
    assert len(man.skins[0].joints) == 19 and man.roots == [0]


def test_glb_reads_like_gltf(gltf_dir, tmp_path):
    """The same model as binary glTF (its one buffer as the GLB chunk), and CesiumMan.glb
    back as .gltf with an embedded buffer: identical poses."""
    d = Derived(gltf_dir / "RiggedSimple.gltf")
    import base64
    blob = base64.b64decode(d.doc["buffers"][0]["uri"].partition(",")[2])
    del d.doc["buffers"][0]["uri"]
    out = tmp_path / "RiggedSimple.glb"
    out.write_bytes(glb_bytes(d.doc, blob))
    assert "uri" not in split_glb(out.read_bytes())[0]["buffers"][0]     # really the chunk
    a, b = read_gltf(gltf_dir / "RiggedSimple.gltf"), read_gltf(out)
    node = a.mesh_nodes()[0]
    for t in (0.0, 0.9, 1.7):
        np.testing.assert_array_equal(b.pose_mesh(node, t), a.pose_mesh(node, t))
    man = Derived(gltf_dir / "CesiumMan.glb").write(tmp_path / "CesiumMan.gltf")
    a, b = read_gltf(gltf_dir / "CesiumMan.glb"), read_gltf(man)
    node = a.mesh_nodes()[0]
    np.testing.assert_array_equal(a.pose_mesh(node, 1.1), b.pose_mesh(node, 1.1))


def test_dqs_on_rigged_simple_stays_close_to_lbs(gltf_dir):
    """RiggedSimple's bones turn about one axis by small angles: DQS and LBS nearly agree,
    and the rigid-bone check accepts the file's float32 matrices (scale 0.9999999)."""
    scene = read_gltf(gltf_dir / "RiggedSimple.gltf")
    node = scene.mesh_nodes()[0]
    for t in (0.5, 1.2):
        lbs = scene.pose_mesh(node, t)
        dqs = scene.pose_mesh(node, t, method="dqs")
        assert np.abs(dqs - lbs).max() < 0.05 * np.ptp(lbs, axis=0).max()


def test_unit_rotation_keys_agree_to_float32_rounding(gltf_dir, tmp_path):
    """SimpleSkin's rotation keys are not unit (|q| = 1.0002 and 0.9997); vrmath normalises
    them before slerp, VTK does not, which is the 4e-5 (of the model size) between the two
    on that sample.  With the keys normalised in the file the two agree to 1e-6."""
    d = Derived(gltf_dir / "SimpleSkin.gltf")
    smp = d.doc["animations"][0]["samplers"][0]
    q = d.raw(smp["output"]).astype(float)
    assert np.abs(np.linalg.norm(q, axis=1) - 1).max() > 1e-4       # the sample's keys
    smp["output"] = d.accessor((q / np.linalg.norm(q, axis=1, keepdims=True)).astype(np.float32))
    assert assert_matches_vtk(d.write(tmp_path / "unit_keys.gltf")) < 1e-6
