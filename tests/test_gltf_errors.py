"""Broken and unsupported glTF files: each gives one clear error naming the problem.

Each case is a shared sample with one thing broken (written to a temporary folder); the
expected message names the element at fault, so a bare IndexError or KeyError from deep
inside the reader fails the test.
"""
from __future__ import annotations

import base64
import json
import struct

import numpy as np
import pytest
from gltf_files import Derived, glb_bytes

from vrmath.io import read_gltf


@pytest.fixture(scope="module")
def gltf_dir(shared_data):
    return shared_data / "gltf"


def _set(path, value):
    """A mutation that sets ``doc[path[0]][path[1]]... = value``."""
    def apply(doc):
        target = doc
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return apply


def _delete(path):
    def apply(doc):
        target = doc
        for key in path[:-1]:
            target = target[key]
        del target[path[-1]]
    return apply


def _both(*fs):
    def apply(doc):
        for f in fs:
            f(doc)
    return apply


PRIM = ("meshes", 0, "primitives", 0)
SKIN = [  # (case, sample, mutation, message regex)
    ("POSITION accessor", "SimpleSkin.gltf", _set(PRIM + ("attributes", "POSITION"), 99),
     r"mesh 0 primitive 0 POSITION refers to accessor 99, but the file has 7 accessors"),
    ("bufferView", "SimpleSkin.gltf", _set(("accessors", 1, "bufferView"), 12),
     r"refers to bufferView 12, but the file has \d bufferViews"),
    ("buffer", "SimpleSkin.gltf", _set(("bufferViews", 0, "buffer"), 5),
     r"bufferView 0 refers to buffer 5, but the file has \d buffers"),
    ("mesh", "SimpleSkin.gltf", _set(("nodes", 0, "mesh"), 4),
     r"node 0 mesh refers to mesh 4, but the file has 1 meshes"),
    ("skin", "SimpleSkin.gltf", _set(("nodes", 0, "skin"), 3),
     r"node 0 skin refers to skin 3, but the file has 1 skins"),
    ("skin joint", "SimpleSkin.gltf", _set(("skins", 0, "joints"), [1, 9]),
     r"skin 0 joints refers to node 9, but the file has 3 nodes"),
    ("channel node", "SimpleSkin.gltf", _set(("animations", 0, "channels", 0, "target", "node"), 7),
     r"animation 0 channel 0 target refers to node 7, but the file has 3 nodes"),
    ("channel sampler", "SimpleSkin.gltf", _set(("animations", 0, "channels", 0, "sampler"), 2),
     r"animation 0 channel 0 refers to sampler 2, but the animation has 1"),
    ("short output", "SimpleSkin.gltf", _set(("accessors", 6, "count"), 11),
     r"sampler output holds 44 numbers, but 12 key times of LINEAR rotation need 48"),
    ("cubic without tangents", "SimpleSkin.gltf",
     _set(("animations", 0, "samplers", 0, "interpolation"), "CUBICSPLINE"),
     r"12 key times of CUBICSPLINE rotation need 144 \(3 x 4 per key\)"),
    ("unknown interpolation", "SimpleSkin.gltf",
     _set(("animations", 0, "samplers", 0, "interpolation"), "BEZIER"),
     r"interpolation 'BEZIER'; glTF defines \['LINEAR', 'STEP', 'CUBICSPLINE'\]"),
    ("child", "SimpleSkin.gltf", _set(("nodes", 1, "children"), [2, 5]),
     r"node 1 children refers to node 5"),
    ("shared child", "SimpleSkin.gltf", _set(("nodes", 0, "children"), [2]),
     r"node 2 is a child of both node 0 and node 1"),
    ("cycle", "SimpleSkin.gltf", _set(("nodes", 2, "children"), [1]),
     r"the node hierarchy has a cycle: .*cycle through bone [12]"),
    ("mesh without skin", "SimpleSkin.gltf", _both(_delete(("skins",)), _delete(("nodes", 0, "skin"))),
     r"JOINTS_0/WEIGHTS_0 but no skin"),
    ("inverse bind matrices", "SimpleSkin.gltf", _set(("accessors", 4, "count"), 1),
     r"skin 0 has 2 joints but 1 inverse bind matrices"),
    ("joints as floats", "SimpleSkin.gltf", _set(("accessors", 2, "componentType"), 5126),
     r"JOINTS_0 \(accessor 2\) must hold unsigned integers"),
    ("past the view", "SimpleSkin.gltf", _set(("accessors", 1, "count"), 1000),
     r"accessor 1 \(mesh 0 primitive 0 POSITION\) reads 12000 bytes from bufferView 1"),
    ("lines", "SimpleSkin.gltf", _set(PRIM + ("mode",), 1), r"mode 1 \(LINES\)"),
    ("draco", "SimpleSkin.gltf", _set(("extensionsRequired",), ["KHR_draco_mesh_compression"]),
     r"requires the extensions \['KHR_draco_mesh_compression'\]"),
    ("glTF 1", "SimpleSkin.gltf", _set(("asset", "version"), "1.0"),
     r"asset.version is '1.0'; vrmath reads glTF 2.0"),
    ("minVersion", "SimpleSkin.gltf", _set(("asset", "minVersion"), "2.1"),
     r"asset.minVersion is '2.1'"),
    ("no asset", "SimpleSkin.gltf", _delete(("asset",)), r"no 'asset' object"),
    ("node weights", "SimpleMorph.gltf", _set(("nodes", 0, "weights"), [0.5]),
     r"node 0 weights must be 2 finite numbers \(one per morph target\)"),
    ("mesh weights", "SimpleMorph.gltf", _set(("meshes", 0, "weights"), [0.5, "x"]),
     r"mesh 0 weights must be"),
    ("weights of a mesh without targets", "SimpleSkin.gltf",
     _set(("animations", 0, "channels", 0, "target"), {"node": 0, "path": "weights"}),
     r"animates the morph weights of node 0, which has no morph targets"),
    ("animated matrix node", "RiggedSimple.gltf",
     _set(("animations", 0, "channels", 0, "target", "node"), 0),
     r"animates the translation of node 0, which has a matrix"),
    ("sparse indices", "SimpleMorph.gltf", None, r"sparse indices must increase strictly"),
    ("bad translation", "SimpleSkin.gltf", _set(("nodes", 2, "translation"), [0, 1]),
     r"node 2 translation must be 3 finite numbers, got \[0, 1\]"),
]


def _sparse_unsorted(d: Derived) -> None:
    i = d.sparse_accessor(np.array([[0, 0, 0], [1, 2, 3], [4, 5, 6]], np.float32))
    view = d.doc["accessors"][i]["sparse"]["indices"]["bufferView"]
    d.doc["buffers"][d.doc["bufferViews"][view]["buffer"]]["uri"] = (
        "data:application/octet-stream;base64,"
        + base64.b64encode(np.array([2, 1], "<u4").tobytes()).decode())
    d.doc["meshes"][0]["primitives"][0]["targets"][0]["POSITION"] = i


@pytest.mark.parametrize("case, sample, mutate, message", SKIN, ids=[c[0] for c in SKIN])
def test_broken_file_names_the_problem(gltf_dir, tmp_path, case, sample, mutate, message):
    d = Derived(gltf_dir / sample)
    if mutate is None:
        _sparse_unsorted(d)
    else:
        mutate(d.doc)
    f = d.write(tmp_path / f"broken_{sample}")
    with pytest.raises(ValueError, match=message):
        read_gltf(f)


def test_not_gltf_at_all(tmp_path):
    with pytest.raises(FileNotFoundError, match="glTF file not found"):
        read_gltf(tmp_path / "nope.gltf")
    f = tmp_path / "hello.gltf"
    f.write_text(json.dumps({"hello": "world"}))
    with pytest.raises(ValueError, match="hello.gltf is not a glTF 2.0 file: it has no 'asset'"):
        read_gltf(f)
    f.write_text("[1, 2]")
    with pytest.raises(ValueError, match="the JSON is a list, not an object"):
        read_gltf(f)
    f.write_text("{not json")
    with pytest.raises(ValueError, match="its JSON does not parse"):
        read_gltf(f)


def test_glb_container_is_checked(gltf_dir, tmp_path):
    doc = {"asset": {"version": "2.0"}}
    f = tmp_path / "v7.glb"
    f.write_bytes(glb_bytes(doc, None, version=7))
    with pytest.raises(ValueError, match="GLB container version 7; only version 2"):
        read_gltf(f)
    good = glb_bytes(doc, b"\1\2\3\4")
    f.write_bytes(good[:-4])
    with pytest.raises(ValueError, match="GLB header says \\d+ bytes, the file has \\d+"):
        read_gltf(f)
    f.write_bytes(good)
    assert read_gltf(f).nodes == []          # the intact container reads
    js = json.dumps(doc).encode() + b"\0" * 3      # zero padding, as some exporters write
    js += b"\0" * (-len(js) % 4)
    f.write_bytes(struct.pack("<4sIIII", b"glTF", 2, 20 + len(js), len(js), 0x4E4F534A) + js)
    assert read_gltf(f).meshes == []
    d = Derived(gltf_dir / "SimpleSkin.gltf")
    del d.doc["buffers"][0]["uri"]           # buffer 0 of a .gltf must have a uri
    with pytest.raises(ValueError, match="buffer 0 has no uri"):
        read_gltf(d.write(tmp_path / "nouri.gltf"))


def test_evaluation_arguments(gltf_dir):
    skin = read_gltf(gltf_dir / "SimpleSkin.gltf")
    skin.meshes[0].primitives[0].weights[3] *= 0.5
    with pytest.raises(ValueError, match=r"SimpleSkin.gltf: JOINTS_n/WEIGHTS_n of mesh 0: .*"
                                         r"vertex 3 sums to 0.5"):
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
    with pytest.raises(TypeError, match="time must be a real number of seconds or None, got str '1.0'"):
        morph.pose_mesh(0, "1.0")
    with pytest.raises(TypeError, match="time must be a real number"):
        morph.morph_weights(0, True)
    with pytest.raises(ValueError, match="node must be an index in 0..0, got 3"):
        morph.pose_mesh(3, 0.0)
    with pytest.raises(ValueError, match="primitive must be in 0..0, got 1"):
        morph.pose_mesh(0, 0.0, primitive=1)
    assert morph.pose_mesh(0, np.float32(0.5)).shape == (3, 3)    # numpy scalars are fine


def test_public_gltf_functions_are_documented_with_examples():
    import inspect

    from vrmath.gltf import reader, scene
    for module in (reader, scene):
        for name in module.__all__:
            obj = getattr(module, name)
            if inspect.isfunction(obj):
                doc = inspect.getdoc(obj) or ""
                assert "Examples" in doc and ">>>" in doc and "Returns" in doc, name
