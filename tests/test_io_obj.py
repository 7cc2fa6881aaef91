"""OBJ reading against VTK's vtkOBJReader on the ICT head, and the format's corner cases."""
from __future__ import annotations

import numpy as np
import pytest
import vtk
from vtk.util.numpy_support import vtk_to_numpy

from vrmath.course import load_face, procedural_face
from vrmath.io import read_ict_face, read_obj
from vrmath.meshes import vertex_normals


def test_obj_matches_vtk_reader(shared_data):
    path = shared_data / "face" / "generic_neutral_mesh.obj"
    ours = read_obj(path)
    r = vtk.vtkOBJReader()
    r.SetFileName(str(path))
    r.Update()
    out = r.GetOutput()
    pts = vtk_to_numpy(out.GetPoints().GetData()).astype(float)
    conn = vtk_to_numpy(out.GetPolys().GetConnectivityArray()).astype(int)
    offs = vtk_to_numpy(out.GetPolys().GetOffsetsArray()).astype(int)
    sizes = np.diff(offs)
    # VTK gives every polygon corner its own point; our cells index shared vertices
    assert out.GetNumberOfPolys() == len(sizes)
    ours_sizes, ours_idx, pos = [], [], 0
    while pos < len(ours.cells):
        n = ours.cells[pos]
        ours_sizes.append(n)
        ours_idx.extend(ours.cells[pos + 1: pos + 1 + n])
        pos += n + 1
    np.testing.assert_array_equal(ours_sizes, sizes)
    np.testing.assert_allclose(ours.vertices[ours_idx], pts[conn], atol=1e-5)   # VTK: float32
    assert len(ours.faces) == int(np.sum(sizes - 2))
    assert ours.vertices.shape == (26719, 3)
    assert ours.normals is None                       # the ICT files carry no vn records


def test_obj_corner_cases(tmp_path):
    f = tmp_path / "m.obj"
    f.write_text(
        "# a unit square and a triangle, with texture coordinates and normals\n"
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0 1.0\nv 0 0 1\n"
        "vt 0 0\nvt 1 0\nvt 1 1\n"
        "vn 0 0 1\nvn 0 0 1\nvn 0 1 0\n"
        "f 1/1/1 2/2/1 3/3/1 4//2\n"
        "f -5//3 -4//3 -1//3\n"
    )
    m = read_obj(f)
    assert m.vertices.shape == (5, 3)
    np.testing.assert_array_equal(m.faces, [[0, 1, 2], [0, 2, 3], [0, 1, 4]])
    np.testing.assert_array_equal(m.cells, [4, 0, 1, 2, 3, 3, 0, 1, 4])
    s = np.sqrt(0.5)
    np.testing.assert_allclose(m.normals[:4], [[0, s, s], [0, s, s], [0, 0, 1], [0, 0, 1]])
    np.testing.assert_allclose(m.normals[4], [0, 1, 0])
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    with pytest.raises(ValueError, match="face refers to vertex 9, but there are 3"):
        read_obj(bad)
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    with pytest.raises(ValueError, match="no vertices"):
        read_obj(empty)
    with pytest.raises(FileNotFoundError, match="OBJ file not found"):
        read_obj(tmp_path / "missing.obj")
    with pytest.raises(FileNotFoundError, match="ICT face folder not found"):
        read_ict_face(tmp_path / "nowhere")


def test_ict_topology_mismatch_is_an_error(tmp_path):
    face = procedural_face(6, 8)

    def write(name, V, F):
        lines = [f"v {x} {y} {z}" for x, y, z in V] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F]
        (tmp_path / name).write_text("\n".join(lines) + "\n")

    write("generic_neutral_mesh.obj", face.neutral, face.faces)
    write("jawOpen.obj", face.targets[0], face.faces)
    write("short.obj", face.targets[1][:-1], face.faces[:-8])
    got = read_ict_face(tmp_path, ["jawOpen"])
    np.testing.assert_allclose(got.targets[0], face.targets[0], atol=1e-12)
    np.testing.assert_array_equal(got.faces, face.faces)
    with pytest.raises(ValueError, match="'short' does not have the neutral's topology"):
        read_ict_face(tmp_path, ["jawOpen", "short"])


def test_procedural_face_is_closed_and_outward():
    face = procedural_face()
    n = vertex_normals(face.neutral, face.faces)
    # on an ellipsoid centred at the origin the outward normal points away from the centre
    assert np.all(np.einsum("vi,vi->v", n, face.neutral) > 0)
    supports = [np.flatnonzero(np.linalg.norm(d, axis=1) > 0) for d in face.deltas]
    assert all(0 < len(s) < 0.4 * len(face.neutral) for s in supports)   # local targets


def test_load_face_prefers_the_ict_data(shared_data):
    face, source = load_face(shared_data / "face")
    assert source == "ICT FaceKit" and face.neutral.shape == (26719, 3) and len(face.names) == 10
