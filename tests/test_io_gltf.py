"""glTF skinning and morphing against VTK's own glTF code, at several animation times.

Two VTK oracles, both evaluating the file themselves (node hierarchy, animation sampling,
skins, inverse bind matrices, morph weights):

* ``vtkGLTFReader`` with ``ApplyDeformationsToGeometry`` deforms the vertices on the CPU:
  its output positions are compared with ``GltfScene.pose_mesh`` directly.
* ``vtkGLTFImporter`` (the scene importer) does the deformation in its vertex shader.
  ``UpdateAtTimeValue(t)`` applies the animations, rebuilds the global transforms and
  sets, on each actor, the user matrix (the mesh node's world matrix), the uniform
  ``jointMatrices`` (inverse(mesh node world) x joint world x inverse bind matrix, for each
  joint) and the uniform ``morphWeights``; the polydata keeps the bind-pose points and the
  ``JOINTS_0``/``WEIGHTS_0``/``targetN_position`` arrays as VTK decoded them.  The test
  applies the shader's formula ``M (sum_k w_k J[j_k]) (p + sum_m a_m d_m)`` to those.

VTK evaluates in float32 (its slerp too), so positions agree to about 1e-5 of the model
size; the tolerance is ``TOL = 2e-4`` times the model's extent.
"""
from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkOSOpenGLRenderWindow")

import vtk  # noqa: E402  (a dependency through pyvista)
from vtk.util.numpy_support import vtk_to_numpy  # noqa: E402

from vrmath.io import read_gltf  # noqa: E402

TOL = 2e-4
FILES = ["SimpleSkin.gltf", "RiggedSimple.gltf", "SimpleMorph.gltf"]
TIMES = [0.0, 0.3, 0.77, 1.0, 1.9, 3.3, 10.0]   # inside, on keys, and past the end


def reader_positions(path, t):
    r = vtk.vtkGLTFReader()
    r.SetFileName(str(path))
    r.SetApplyDeformationsToGeometry(True)
    r.UpdateInformation()
    for a in range(r.GetNumberOfAnimations()):
        r.EnableAnimation(a)
    r.UpdateTimeStep(t)
    it = r.GetOutput().NewIterator()
    it.InitTraversal()
    out = []
    while not it.IsDoneWithTraversal():
        out.append(vtk_to_numpy(it.GetCurrentDataObject().GetPoints().GetData()).astype(float))
        it.GoToNextItem()
    return out


class ImporterOracle:
    def __init__(self, path):
        self.imp = vtk.vtkGLTFImporter()
        self.imp.SetFileName(str(path))
        self.ren = vtk.vtkRenderer()
        self.win = vtk.vtkRenderWindow()
        self.win.SetOffScreenRendering(1)
        self.win.AddRenderer(self.ren)
        self.imp.SetRenderWindow(self.win)
        self.imp.Update()
        for a in range(self.imp.GetNumberOfAnimations()):
            self.imp.EnableAnimation(a)
        self.actor = self.ren.GetActors().GetLastActor()

    def positions(self, t):
        self.imp.UpdateAtTimeValue(t)
        pd = self.actor.GetMapper().GetInput()
        arr = lambda n: vtk_to_numpy(pd.GetPointData().GetArray(n)).astype(float)  # noqa: E731
        p = vtk_to_numpy(pd.GetPoints().GetData()).astype(float)
        u = self.actor.GetShaderProperty().GetVertexCustomUniforms()
        names = [u.GetNthUniformName(i) for i in range(u.GetNumberOfUniforms())]
        if "morphWeights" in names:
            mw = []
            u.GetUniform1fv("morphWeights", mw)
            for m, a in enumerate(mw):
                p = p + a * arr(f"target{m}_position")
        if "jointMatrices" in names:
            flat = []
            u.GetUniformMatrix4x4v("jointMatrices", flat)
            J = np.asarray(flat).reshape(-1, 4, 4).transpose(0, 2, 1)  # stored column-major
            j = arr("JOINTS_0").astype(int)
            w = arr("WEIGHTS_0")
            S = np.einsum("vk,vkij->vij", w, J[j])
            p = np.einsum("vij,vj->vi", S, np.c_[p, np.ones(len(p))])[:, :3]
        m = self.actor.GetUserMatrix()
        M = np.array([[m.GetElement(i, k) for k in range(4)] for i in range(4)])
        return p @ M[:3, :3].T + M[:3, 3]


@pytest.fixture(scope="module")
def gltf_dir(shared_data):
    return shared_data / "gltf"


@pytest.mark.parametrize("name", FILES)
def test_pose_matches_vtk_reader_and_importer(gltf_dir, name):
    path = gltf_dir / name
    scene = read_gltf(path)
    node = scene.mesh_nodes()[0]
    importer = ImporterOracle(path)
    extent = np.ptp(scene.meshes[scene.nodes[node].mesh].primitives[0].positions, axis=0).max()
    moved = 0.0
    rest = scene.pose_mesh(node, 0.0)
    for t in TIMES:
        ours = scene.pose_mesh(node, t)
        (by_reader,) = reader_positions(path, t)
        by_importer = importer.positions(t)
        np.testing.assert_allclose(ours, by_reader, atol=TOL * extent, err_msg=f"{name} t={t}")
        np.testing.assert_allclose(ours, by_importer, atol=TOL * extent, err_msg=f"{name} t={t}")
        moved = max(moved, np.abs(ours - rest).max())
    assert moved > 0.05 * extent   # the animation really deforms the mesh at these times


def test_dqs_on_rigged_simple_stays_close_to_lbs(gltf_dir):
    """RiggedSimple's bones turn about one axis by small angles: DQS and LBS nearly agree,
    and the rigid-bone check accepts the file's float32 matrices (scale 0.9999999)."""
    scene = read_gltf(gltf_dir / "RiggedSimple.gltf")
    node = scene.mesh_nodes()[0]
    for t in (0.5, 1.2):
        lbs = scene.pose_mesh(node, t)
        dqs = scene.pose_mesh(node, t, method="dqs")
        assert np.abs(dqs - lbs).max() < 0.05 * np.ptp(lbs, axis=0).max()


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


def test_step_interpolation_and_clamping(gltf_dir, tmp_path):
    """STEP holds the previous key; before the first and after the last key the end values
    hold.  Checked on a copy of SimpleMorph with STEP sampling, against its keys."""
    import json
    src = json.loads((gltf_dir / "SimpleMorph.gltf").read_text())
    src["animations"][0]["samplers"][0]["interpolation"] = "STEP"
    f = tmp_path / "step.gltf"
    f.write_text(json.dumps(src))
    scene = read_gltf(f)
    ch = scene.animations[0].channels[0]
    for t in (-1.0, 0.0, 0.4, 1.0, 1.99, 2.5, 100.0):
        k = max(0, int(np.searchsorted(ch.times, t, side="right")) - 1)
        np.testing.assert_array_equal(scene.morph_weights(0, t), ch.values[k])
    lin = read_gltf(gltf_dir / "SimpleMorph.gltf")
    c = lin.animations[0].channels[0]
    mid = 0.5 * (c.times[1] + c.times[2])
    np.testing.assert_allclose(lin.morph_weights(0, mid), 0.5 * (c.values[1] + c.values[2]))


def test_gltf_errors(gltf_dir, tmp_path):
    import json
    with pytest.raises(FileNotFoundError, match="glTF file not found"):
        read_gltf(tmp_path / "nope.gltf")
    base = json.loads((gltf_dir / "SimpleSkin.gltf").read_text())

    def write(doc, name):
        f = tmp_path / name
        f.write_text(json.dumps(doc))
        return f

    d = json.loads(json.dumps(base)); del d["skins"]; del d["nodes"][0]["skin"]
    with pytest.raises(ValueError, match="JOINTS_0/WEIGHTS_0 but no skin"):
        read_gltf(write(d, "noskin.gltf"))
    d = json.loads(json.dumps(base)); d["nodes"][0]["skin"] = 3
    with pytest.raises(ValueError, match="refers to skin 3"):
        read_gltf(write(d, "badskin.gltf"))
    d = json.loads(json.dumps(base)); d["animations"][0]["samplers"][0]["interpolation"] = "CUBICSPLINE"
    with pytest.raises(ValueError, match="CUBICSPLINE interpolation; vrmath supports LINEAR and STEP"):
        read_gltf(write(d, "cubic.gltf"))
    d = json.loads(json.dumps(base)); d["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    d["extensionsUsed"] = ["KHR_draco_mesh_compression"]
    with pytest.raises(ValueError, match="requires the extensions.*draco"):
        read_gltf(write(d, "draco.gltf"))
    d = json.loads(json.dumps(base)); d["meshes"][0]["primitives"][0]["mode"] = 1
    with pytest.raises(ValueError, match="mode 1 \\(LINES\\)"):
        read_gltf(write(d, "lines.gltf"))
    d = json.loads(json.dumps(base))
    d["accessors"][1]["sparse"] = {"count": 1, "indices": {"bufferView": 0, "componentType": 5123},
                                   "values": {"bufferView": 1}}
    with pytest.raises(ValueError, match="sparse accessor"):
        read_gltf(write(d, "sparse.gltf"))
    d = json.loads(json.dumps(base)); d["accessors"][4]["count"] = 1
    with pytest.raises(ValueError, match="2 joints but 1 inverse bind matrices"):
        read_gltf(write(d, "ibm.gltf"))
    skin = read_gltf(gltf_dir / "SimpleSkin.gltf")
    skin.meshes[0].primitives[0].weights[3] *= 0.5
    with pytest.raises(ValueError, match="SimpleSkin.gltf: JOINTS_0/WEIGHTS_0 of mesh 0: .*vertex 3 sums to 0.5"):
        skin.pose_mesh(0, 1.0)
    morph = read_gltf(gltf_dir / "SimpleMorph.gltf")
    with pytest.raises(ValueError, match="has no skin"):
        morph.joint_matrices(0, 0.0)
    with pytest.raises(ValueError, match="method must be 'lbs' or 'dqs'"):
        morph.pose_mesh(0, 0.0, method="cubic")
    with pytest.raises(ValueError, match="animation must be in 0..0"):
        morph.pose_mesh(0, 1.0, animation=2)
    with pytest.raises(ValueError, match="time must be finite"):
        morph.pose_mesh(0, float("nan"))


def test_glb_reads_like_gltf(gltf_dir, tmp_path):
    """The same model as binary glTF (its one buffer as the GLB blob), written by pygltflib."""
    import pygltflib
    g = pygltflib.GLTF2().load(str(gltf_dir / "RiggedSimple.gltf"))
    with pytest.warns(UserWarning, match="orphaned"):   # pygltflib notes the .bin is unused
        g.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)
    out = tmp_path / "RiggedSimple.glb"
    g.save_binary(str(out))
    assert pygltflib.GLTF2().load(str(out)).buffers[0].uri is None     # really the blob
    a, b = read_gltf(gltf_dir / "RiggedSimple.gltf"), read_gltf(out)
    node = a.mesh_nodes()[0]
    for t in (0.0, 0.9, 1.7):
        np.testing.assert_array_equal(b.pose_mesh(node, t), a.pose_mesh(node, t))
