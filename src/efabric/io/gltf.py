"""glTF 2.0 binary (.glb) export: one primitive per pattern piece, the animation as morph targets.

Positions and morph deltas are int16 on a grid of step q (KHR_mesh_quantization); the node's scale q
and translation (the bounding-box centre) turn them back into metres. Frame k is morph target k - 1,
driven by one-hot weights (unsigned normalised bytes) sampled at the frame times with LINEAR
interpolation. UVs are the material-frame coordinates in metres, so a texture tile spans 1 m.
Where it makes a buffer view smaller, the view is meshopt-compressed (EXT_meshopt_compression, with
meshoptimizer's codecs through the `meshopt` package) and the uncompressed buffer becomes a fallback
buffer with no data.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import meshopt
import numpy as np

from efabric.io.animation import Animation
from efabric.io.outputs import atomic_file
from efabric.io.text_mesh import piece_colour

_FLOAT, _UBYTE, _SHORT, _USHORT, _UINT = 5126, 5121, 5122, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_MESHOPT = "EXT_meshopt_compression"


class _Bin:
    """Accumulates the binary chunk, buffer views and accessors."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, array: np.ndarray, component: int, kind: str, *, target: int | None = None,
            stride: int | None = None, normalized: bool = False, bounds: bool = False,
            count: int | None = None) -> int:
        self.data += bytes(-len(self.data) % 4)
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": array.nbytes}
        if target is not None:
            view["target"] = target
        if stride is not None:
            view["byteStride"] = stride
        self.data += np.ascontiguousarray(array).tobytes()
        self.views.append(view)
        acc = {"bufferView": len(self.views) - 1, "componentType": component, "type": kind,
               "count": int(count if count is not None else len(array))}
        if normalized:
            acc["normalized"] = True
        if bounds:
            width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[kind]
            flat = array.reshape(acc["count"], -1)[:, :width]
            acc["min"] = [_json_number(v, component) for v in flat.min(axis=0)]
            acc["max"] = [_json_number(v, component) for v in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _json_number(v, component: int) -> float | int:
    return float(v) if component == _FLOAT else int(v)


def _padded_short3(q: np.ndarray) -> np.ndarray:
    """int16 xyz padded to 8-byte vertex strides (glTF aligns vertex attributes to 4 bytes)."""
    out = np.zeros((len(q), 4), "<i2")
    out[:, :3] = q
    return out


def glb_document(anim: Animation, frames: list[int], *, compress: bool = True) -> tuple[dict, bytes]:
    """The glTF JSON and binary chunk for the given frames (one frame: a static mesh); with compress,
    meshopt-compressed where that is smaller."""
    pos = anim.positions[frames].astype(np.float64)
    lo, hi = pos.reshape(-1, 3).min(axis=0), pos.reshape(-1, 3).max(axis=0)
    centre = 0.5 * (lo + hi)
    step = max(float((hi - lo).max()), 1e-6) / 32000.0  # deltas between frames stay within int16
    q = np.rint((pos - centre) / step).astype(np.int64)
    b = _Bin()
    base = b.add(_padded_short3(q[0]), _SHORT, "VEC3", target=_ARRAY_BUFFER, stride=8, bounds=True)
    uv = b.add(np.asarray(anim.topology.uv, "<f4"), _FLOAT, "VEC2", target=_ARRAY_BUFFER)
    targets = [{"POSITION": b.add(_padded_short3(q[k] - q[0]), _SHORT, "VEC3", target=_ARRAY_BUFFER,
                                  stride=8, bounds=True)} for k in range(1, len(frames))]
    n = anim.n_vertices
    index_type, index_dtype = (_USHORT, "<u2") if n < 65535 else (_UINT, "<u4")
    primitives, materials = [], []
    for p, name, tris in anim.piece_triangles():
        idx = b.add(tris.reshape(-1).astype(index_dtype), index_type, "SCALAR", target=_ELEMENT_ARRAY_BUFFER)
        prim = {"attributes": {"POSITION": base, "TEXCOORD_0": uv}, "indices": idx,
                "material": len(materials), "mode": 4}
        if targets:
            prim["targets"] = targets
        primitives.append(prim)
        colour = piece_colour(p)
        materials.append({"name": name, "doubleSided": True,
                          "pbrMetallicRoughness": {"baseColorFactor": [*colour, 1.0], "metallicFactor": 0.0,
                                                   "roughnessFactor": 0.9}})
    mesh = {"name": "garment", "primitives": primitives}
    doc: dict = {
        "asset": {"version": "2.0", "generator": "efabric"},
        "extensionsUsed": ["KHR_mesh_quantization"], "extensionsRequired": ["KHR_mesh_quantization"],
        "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "garment", "mesh": 0, "translation": [float(c) for c in centre],
                   "scale": [step, step, step]}],
        "meshes": [mesh], "materials": materials,
    }
    if targets:
        mesh["weights"] = [0.0] * len(targets)
        mesh["extras"] = {"targetNames": [f"frame {k}" for k in frames[1:]]}
        times = np.asarray(anim.times[frames], "<f4")
        times = times - times[0]
        weights = np.zeros((len(frames), len(targets)), np.uint8)
        weights[np.arange(1, len(frames)), np.arange(len(targets))] = 255
        t_acc = b.add(times, _FLOAT, "SCALAR", bounds=True)
        w_acc = b.add(weights.reshape(-1), _UBYTE, "SCALAR", normalized=True)
        doc["animations"] = [{"name": "simulation",
                              "samplers": [{"input": t_acc, "output": w_acc, "interpolation": "LINEAR"}],
                              "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}]
    b.data += bytes(-len(b.data) % 4)
    doc["buffers"] = [{"byteLength": len(b.data)}]
    doc["bufferViews"] = b.views
    doc["accessors"] = b.accessors
    return _meshopt_compressed(doc, bytes(b.data)) if compress else (doc, bytes(b.data))


def _meshopt_compressed(doc: dict, data: bytes) -> tuple[dict, bytes]:
    """Each buffer view whose meshopt encoding is smaller moves into the binary chunk compressed; the
    views then point into a fallback buffer (no data) of the uncompressed layout. Unchanged if nothing
    gets smaller."""
    element = {}
    for acc in doc["accessors"]:
        width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[acc["type"]]
        size = {_FLOAT: 4, _UINT: 4, _SHORT: 2, _USHORT: 2, _UBYTE: 1}[acc["componentType"]]
        element[acc["bufferView"]] = width * size
    out = bytearray()
    views = []
    for k, view in enumerate(doc["bufferViews"]):
        raw = data[view["byteOffset"]: view["byteOffset"] + view["byteLength"]]
        out += bytes(-len(out) % 4)
        mode, stride = _meshopt_mode(view, element[k])
        packed = b""
        if mode is not None and view["byteLength"] % stride == 0:
            rows = np.frombuffer(raw, np.uint8).reshape(-1, stride)
            items = rows if mode == "ATTRIBUTES" else rows.view(f"<u{stride}")[:, 0]  # indices
            packed = meshopt.encode_gltf_buffer(items, mode)
        if packed and len(packed) < len(raw):
            ext = {"buffer": 0, "byteOffset": len(out), "byteLength": len(packed), "byteStride": stride,
                   "count": len(raw) // stride, "mode": mode}
            views.append({**view, "buffer": 1, "extensions": {_MESHOPT: ext}})
            out += packed
        else:
            views.append({**view, "byteOffset": len(out)})
            out += raw
    out += bytes(-len(out) % 4)
    if len(out) >= len(data):
        return doc, data
    used = [*doc["extensionsUsed"], _MESHOPT]
    doc = {**doc, "extensionsUsed": used, "extensionsRequired": [*doc["extensionsRequired"], _MESHOPT],
           "bufferViews": views,
           "buffers": [{"byteLength": len(out)},
                       {"byteLength": len(data), "extensions": {_MESHOPT: {"fallback": True}}}]}
    return doc, bytes(out)


def _meshopt_mode(view: dict, element: int) -> tuple[str | None, int]:
    """meshopt mode and element stride of a view: triangle indices, or vertex and animation data in rows
    of a multiple of 4 bytes (one-byte weights go four to a row)."""
    if view.get("target") == _ELEMENT_ARRAY_BUFFER:
        return "TRIANGLES", element
    stride = view.get("byteStride", element)
    return ("ATTRIBUTES", stride) if stride % 4 == 0 else ("ATTRIBUTES", 4) if stride == 1 else (None, stride)


def glb_bytes(doc: dict, binary: bytes) -> bytes:
    """GLB container: 12-byte header, JSON chunk (space padded), BIN chunk (zero padded)."""
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    total = 12 + 8 + len(text) + 8 + len(binary)
    return (struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<I4s", len(text), b"JSON") + text
            + struct.pack("<I4s", len(binary), b"BIN\0") + binary)


def write_glb(path: str | Path, anim: Animation, frames: list[int] | None = None, *,
              compress: bool = True) -> None:
    """Write a .glb of the chosen frames (default: all, animated), meshopt-compressed where it helps."""
    chosen = anim.frame_list(frames)
    with atomic_file(path) as fh:
        fh.write(glb_bytes(*glb_document(anim, chosen, compress=compress)))
