"""The bytes of a glTF 2.0 file: the GLB container, buffers, and accessors as numpy arrays.

Everything here follows the glTF 2.0 specification, sections 3.6 (buffers, buffer views,
accessors, sparse accessors) and 4.4 (GLB).  Each index the file holds is checked before
it is followed, so that a broken file is reported as a sentence naming the reference
(``ValueError``), never as a bare ``IndexError`` or ``KeyError``.
"""
from __future__ import annotations

import base64
import json
import struct
import urllib.parse
from pathlib import Path
from typing import Any

import numpy as np

COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
             5125: np.uint32, 5126: np.float32}
NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_GLB_MAGIC, _JSON_CHUNK, _BIN_CHUNK = b"glTF", 0x4E4F534A, 0x004E4942


class Document:
    """The JSON of a glTF file with checked look-ups, and its binary chunk (GLB).

    Parameters
    ----------
    json : dict
        The parsed JSON.
    blob : bytes or None
        The GLB binary chunk, if any.
    path : Path
        The file, for error messages and relative buffer URIs.
    """

    def __init__(self, doc: dict, blob: bytes | None, path: Path):
        self.json, self.blob, self.path = doc, blob, path
        self.name = path.name
        self._buffers: dict[int, bytes] = {}

    def items(self, kind: str) -> list:
        """The top-level array ``kind`` (``"nodes"``, ``"accessors"``, ...), ``[]`` if absent."""
        a = self.json.get(kind, [])
        if not isinstance(a, list):
            self.fail(f"'{kind}' must be a JSON array, got {type(a).__name__}")
        return a

    def ref(self, kind: str, index: Any, where: str) -> int:
        """Check that ``index`` (found at ``where``) names an element of ``kind``."""
        n = len(self.items(kind))
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < n:
            one = "mesh" if kind == "meshes" else kind[:-1]
            self.fail(f"{where} refers to {one} {index!r}, but the file has {n} {kind}"
                      + (f" (valid indices 0..{n - 1})" if n else ""))
        return index

    def get(self, kind: str, index: Any, where: str) -> dict:
        """The element ``kind[index]`` after :meth:`ref`; it must be a JSON object."""
        item = self.items(kind)[self.ref(kind, index, where)]
        if not isinstance(item, dict):
            self.fail(f"{kind} {index} must be a JSON object, got {type(item).__name__}")
        return item

    def fail(self, message: str) -> None:
        raise ValueError(f"{self.name}: {message}")

    # ---- buffers ----------------------------------------------------------------------
    def buffer(self, index: int, where: str) -> bytes:
        """The bytes of buffer ``index`` (external file, data URI, or the GLB chunk)."""
        b = self.get("buffers", index, where)
        if index not in self._buffers:
            data = self._load_buffer(index, b)
            length = b.get("byteLength")
            if not isinstance(length, int) or length > len(data):
                self.fail(f"buffer {index} declares byteLength {length!r} but holds "
                          f"{len(data)} bytes")
            self._buffers[index] = data
        return self._buffers[index]

    def _load_buffer(self, index: int, b: dict) -> bytes:
        uri = b.get("uri")
        if uri is None:
            if index != 0 or self.blob is None:
                self.fail(f"buffer {index} has no uri, and only buffer 0 of a .glb file may "
                          "refer to the binary chunk")
            return self.blob
        if uri.startswith("data:"):
            # any media type (application/octet-stream, application/gltf-buffer)
            head, _, payload = uri.partition(",")
            if not head.endswith(";base64"):
                self.fail(f"buffer {index} is a data URI without base64")
            return base64.b64decode(payload)
        f = self.path.parent / urllib.parse.unquote(uri)     # URIs are percent-encoded
        if not f.is_file():
            raise FileNotFoundError(f"{self.name}: buffer file {uri!r} not found at {f}")
        return f.read_bytes()

    def view_bytes(self, index: int, where: str) -> tuple[bytes, int, int, int | None]:
        """Buffer bytes, start, length and byteStride of buffer view ``index``."""
        v = self.get("bufferViews", index, where)
        raw = self.buffer(v.get("buffer"), f"bufferView {index}")
        start, length = v.get("byteOffset", 0), v.get("byteLength")
        if not isinstance(length, int) or start + length > len(raw):
            self.fail(f"bufferView {index} (bytes {start}..{start}+{length!r}) reaches past "
                      f"the end of buffer {v.get('buffer')} ({len(raw)} bytes)")
        return raw, start, length, v.get("byteStride")


def load(path: Path) -> Document:
    """Parse a ``.gltf`` (JSON) or ``.glb`` (binary container) file into a :class:`Document`.

    Checks what every glTF 2.0 file must have: a JSON object with an ``asset`` whose
    ``version`` is ``"2.x"`` (and a ``minVersion``, if given, of at most 2.0), and for GLB
    the magic ``glTF``, container version 2 and consistent chunk lengths.
    """
    raw = path.read_bytes()
    blob = None
    if raw[:4] == _GLB_MAGIC:
        text, blob = _glb_chunks(raw, path.name)
        text = text.rstrip(b"\0")   # the spec pads with spaces; some exporters use zeros
    else:
        text = raw
    try:
        doc = json.loads(text.decode("utf-8-sig"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path.name} is not a glTF file: its JSON does not parse ({exc})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path.name} is not a glTF file: the JSON is a {type(doc).__name__}, "
                         "not an object")
    _check_asset(doc.get("asset"), path.name)
    return Document(doc, blob, path)


def _glb_chunks(raw: bytes, name: str) -> tuple[bytes, bytes | None]:
    if len(raw) < 20:
        raise ValueError(f"{name}: GLB file of {len(raw)} bytes is too short for its header")
    _, version, length = struct.unpack_from("<4sII", raw)
    if version != 2:
        raise ValueError(f"{name}: GLB container version {version}; only version 2 (glTF 2.0) "
                         "is defined")
    if length != len(raw):
        raise ValueError(f"{name}: GLB header says {length} bytes, the file has {len(raw)}")
    chunks, pos = [], 12
    while pos < len(raw):
        if pos + 8 > len(raw):
            raise ValueError(f"{name}: GLB chunk header at byte {pos} is cut off")
        n, kind = struct.unpack_from("<II", raw, pos)
        if pos + 8 + n > len(raw):
            raise ValueError(f"{name}: GLB chunk at byte {pos} claims {n} bytes, past the end")
        chunks.append((kind, raw[pos + 8: pos + 8 + n]))
        pos += 8 + n
    if not chunks or chunks[0][0] != _JSON_CHUNK:
        raise ValueError(f"{name}: the first GLB chunk must be the JSON chunk")
    blob = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == _BIN_CHUNK else None
    return chunks[0][1], blob


def _check_asset(asset: Any, name: str) -> None:
    if not isinstance(asset, dict) or "version" not in asset:
        raise ValueError(f"{name} is not a glTF 2.0 file: it has no 'asset' object with a "
                         "'version' (both are required)")
    for key in ("version", "minVersion"):
        v = asset.get(key)
        if v is None:
            continue
        major, _, minor = str(v).partition(".")
        if key == "version" and major != "2" or key == "minVersion" and (major, minor) != ("2", "0"):
            raise ValueError(f"{name}: asset.{key} is {v!r}; vrmath reads glTF 2.0 files")


# ---- accessors ------------------------------------------------------------------------
def read_accessor(doc: Document, index: Any, where: str) -> np.ndarray:
    """Decode accessor ``index`` into an ``(count, n_components)`` array.

    Float components come back as float32; integer components as their integer type,
    unless the accessor is ``normalized``: then as float64 decoded per the specification
    (``c / max`` for unsigned, ``max(c / max, -1)`` for signed types).  A sparse accessor
    is its base (the buffer view's data, or zeros without one) with the listed elements
    replaced.  Matrices are returned flat, in the file's column-major order.
    """
    acc = doc.get("accessors", index, where)
    what = f"accessor {index} ({where})"
    ctype, atype, count = acc.get("componentType"), acc.get("type"), acc.get("count")
    if ctype not in COMPONENT or atype not in NCOMP:
        doc.fail(f"{what} has componentType {ctype!r} and type {atype!r}; glTF defines "
                 f"componentType {sorted(COMPONENT)} and type {list(NCOMP)}")
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        doc.fail(f"{what} has count {count!r}; it must be a positive integer")
    dtype = np.dtype(COMPONENT[ctype]).newbyteorder("<")
    nc = NCOMP[atype]
    if atype in ("MAT2", "MAT3") and dtype.itemsize < 4:
        doc.fail(f"{what}: {atype} of 1- or 2-byte components (column-padded) is not supported")
    if acc.get("bufferView") is None:
        out = np.zeros((count, nc), dtype=dtype)
    else:
        out = _strided(doc, acc.get("bufferView"), acc.get("byteOffset", 0), count, dtype, nc, what)
    if acc.get("sparse") is not None:
        out = _apply_sparse(doc, acc["sparse"], out, dtype, nc, what)
    return _normalized(out) if acc.get("normalized") else out


def _strided(doc: Document, view: Any, offset: int, count: int, dtype: np.dtype, nc: int,
             what: str, stride_allowed: bool = True) -> np.ndarray:
    """``count`` elements of ``nc`` components read from a buffer view, honouring byteStride."""
    raw, vstart, vlength, stride = doc.view_bytes(view, what)
    elem = dtype.itemsize * nc
    stride = (stride if stride_allowed else None) or elem
    need = offset + stride * (count - 1) + elem
    if need > vlength:
        doc.fail(f"{what} reads {need} bytes from bufferView {view}, which has {vlength}")
    start = vstart + offset
    rows = np.lib.stride_tricks.as_strided(
        np.frombuffer(raw, dtype=np.uint8, count=need - offset, offset=start),
        shape=(count, elem), strides=(stride, 1))
    return np.ascontiguousarray(rows).view(dtype).reshape(count, nc)


def _apply_sparse(doc: Document, sparse: dict, base: np.ndarray, dtype: np.dtype, nc: int,
                  what: str) -> np.ndarray:
    n = sparse.get("count")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= len(base):
        doc.fail(f"{what}: sparse.count is {n!r}; it must be in 1..{len(base)} (the count)")
    ind, val = sparse.get("indices") or {}, sparse.get("values") or {}
    itype = ind.get("componentType")
    if itype not in (5121, 5123, 5125):
        doc.fail(f"{what}: sparse.indices.componentType is {itype!r}; it must be 5121, 5123 "
                 "or 5125 (unsigned byte, short, int)")
    idx = _strided(doc, ind.get("bufferView"), ind.get("byteOffset", 0), n,
                   np.dtype(COMPONENT[itype]).newbyteorder("<"), 1, f"{what} sparse indices",
                   stride_allowed=False).ravel().astype(np.int64)
    if np.any(np.diff(idx) <= 0) or idx[-1] >= len(base):
        doc.fail(f"{what}: sparse indices must increase strictly and stay below the count "
                 f"{len(base)}; got {idx[:8].tolist()}{' ...' if n > 8 else ''}")
    values = _strided(doc, val.get("bufferView"), val.get("byteOffset", 0), n, dtype, nc,
                      f"{what} sparse values", stride_allowed=False)
    out = base.copy()
    out[idx] = values
    return out


def _normalized(a: np.ndarray) -> np.ndarray:
    if a.dtype.kind == "f":
        return a        # 'normalized' only applies to integer components; ignore it
    info = np.iinfo(a.dtype)
    # signed: max(c / (2^(b-1) - 1), -1), so that -128 and -127 both decode to -1
    return np.maximum(a.astype(np.float64) / info.max, -1.0)
