"""Exports re-read independently: glTF by the Khronos validator and by decoding its accessors,
VRML97 and Open Inventor by a small parser, OBJ line by line, 3DS by walking its chunk tree."""

from __future__ import annotations

import json
import re
import shutil
import struct
import subprocess
from pathlib import Path

import meshopt
import numpy as np
import pytest

from efabric.io.gltf import glb_document, write_glb
from efabric.io.inventor import write_iv
from efabric.io.obj import write_obj, write_obj_frames
from efabric.io.tds import MAX_COUNT, tds_bytes, write_3ds
from efabric.io.vrml import write_wrl

REPO = Path(__file__).resolve().parents[2]
VALIDATOR = REPO / "node_modules" / "gltf-validator"


# ---------------------------------------------------------------- glTF


def _glb_parts(raw: bytes) -> tuple[dict, bytes]:
    magic, version, total = struct.unpack_from("<4sII", raw)
    assert (magic, version, total) == (b"glTF", 2, len(raw))
    jlen, jtype = struct.unpack_from("<I4s", raw, 12)
    assert jtype == b"JSON" and jlen % 4 == 0
    doc = json.loads(raw[20 : 20 + jlen])
    blen, btype = struct.unpack_from("<I4s", raw, 20 + jlen)
    assert btype == b"BIN\0"
    return doc, raw[28 + jlen : 28 + jlen + blen]


def _view_bytes(view: dict, binary: bytes) -> np.ndarray:
    """A buffer view's bytes; a meshopt-compressed view decoded by meshoptimizer's own decoder."""
    ext = view.get("extensions", {}).get("EXT_meshopt_compression")
    if ext is None:
        return np.frombuffer(binary, "u1", count=view["byteLength"], offset=view["byteOffset"])
    packed = binary[ext["byteOffset"] : ext["byteOffset"] + ext["byteLength"]]
    rows = meshopt.decode_gltf_buffer(packed, ext["count"], ext["byteStride"], ext["mode"])
    return np.ascontiguousarray(rows).view("u1").reshape(-1)[: view["byteLength"]]


def _accessor(doc: dict, binary: bytes, k: int) -> np.ndarray:
    acc = doc["accessors"][k]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {5126: "<f4", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4"}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[acc["type"]]
    item = np.dtype(dtype).itemsize
    stride = view.get("byteStride", width * item)
    data = _view_bytes(view, binary)
    rows = np.lib.stride_tricks.as_strided(data, (acc["count"], width * item), (stride, 1))
    return np.ascontiguousarray(rows).view(dtype).reshape(acc["count"], width)


def test_meshopt_compression_is_used_where_it_helps_and_changes_no_value(cloth):
    doc, binary = glb_document(cloth, list(range(cloth.n_frames)))
    plain, raw = glb_document(cloth, list(range(cloth.n_frames)), compress=False)
    assert "EXT_meshopt_compression" in doc["extensionsRequired"] and len(binary) < 0.8 * len(raw)
    assert any("extensions" in view for view in doc["bufferViews"])
    indices = {p["indices"] for p in doc["meshes"][0]["primitives"]}
    for k in range(len(doc["accessors"])):
        got, want = _accessor(doc, binary, k), _accessor(plain, raw, k)
        if k in indices:  # meshopt's index codec may rotate a triangle's corners, keeping its winding
            got, want = _rotated_first_lowest(got), _rotated_first_lowest(want)
        assert np.array_equal(got, want)


def _rotated_first_lowest(indices: np.ndarray) -> np.ndarray:
    tris = indices.reshape(-1, 3)
    shift = np.argmin(tris, axis=1)
    return tris[np.arange(len(tris))[:, None], (shift[:, None] + np.arange(3)) % 3]


@pytest.mark.parametrize("compress", [True, False])
def test_glb_morph_targets_reproduce_every_frame(tmp_path, cloth, compress):
    doc, binary = glb_document(cloth, list(range(cloth.n_frames)), compress=compress)
    node = doc["nodes"][0]
    scale, shift = np.array(node["scale"]), np.array(node["translation"])
    prim = doc["meshes"][0]["primitives"][0]
    base = _accessor(doc, binary, prim["attributes"]["POSITION"]).astype(np.float64)
    tolerance = scale[0] * np.sqrt(3) / 2 * 1.0001
    for k in (0, 5, cloth.n_frames - 1):
        q = base if k == 0 else base + _accessor(doc, binary, prim["targets"][k - 1]["POSITION"])
        err = np.linalg.norm(q * scale + shift - cloth.positions[k], axis=1).max()
        assert err <= tolerance
    assert np.array_equal(_accessor(doc, binary, prim["attributes"]["TEXCOORD_0"]), cloth.topology.uv)
    sampler = doc["animations"][0]["samplers"][0]
    times = _accessor(doc, binary, sampler["input"])[:, 0]
    assert np.allclose(times, cloth.times - cloth.times[0], atol=1e-6)
    weights = _accessor(doc, binary, sampler["output"]).reshape(cloth.n_frames, -1)
    assert np.array_equal(np.argmax(weights[1:], axis=1), np.arange(cloth.n_frames - 1))
    assert weights[0].sum() == 0 and np.all(weights.sum(axis=1)[1:] == 255)
    indices = np.concatenate([_rotated_first_lowest(_accessor(doc, binary, p["indices"]))
                              for p in doc["meshes"][0]["primitives"]])
    assert sorted(map(tuple, indices)) == sorted(map(tuple, _rotated_first_lowest(cloth.triangles)))


def _validate(path: Path) -> dict:
    script = ("const v=require('gltf-validator');const fs=require('fs');"
              "v.validateBytes(new Uint8Array(fs.readFileSync(process.argv[1])))"
              ".then(r=>console.log(JSON.stringify(r.issues))).catch(e=>{console.error(e);process.exit(1)});")
    run = subprocess.run(["node", "-e", script, str(path)], cwd=REPO, capture_output=True, text=True,
                         timeout=120, check=True)
    return json.loads(run.stdout)


@pytest.mark.skipif(shutil.which("node") is None or not VALIDATOR.is_dir(),
                    reason="node or node_modules/gltf-validator absent (make install runs npm ci)")
@pytest.mark.parametrize("frames", [None, [4]])
def test_khronos_validator_reports_no_errors_or_warnings(tmp_path, cloth, frames):
    write_glb(tmp_path / "v.glb", cloth, frames)
    issues = _validate(tmp_path / "v.glb")
    assert issues["numErrors"] == 0, issues["messages"]
    assert issues["numWarnings"] == 0, issues["messages"]


def test_glb_static_frame_has_no_animation(cloth):
    doc, _ = glb_document(cloth, [3])
    assert "animations" not in doc and "targets" not in doc["meshes"][0]["primitives"][0]


# ---------------------------------------------------------------- VRML97 and Open Inventor


def _tokens(text: str) -> list[str]:
    text = re.sub(r"#[^\n]*", " ", text)
    return re.findall(r"[{}\[\]]|[^\s{}\[\],]+", text)


class _Parser:
    """A small VRML97 / Inventor 2.1 scene parser: nodes, DEF/USE, fields, lists, ROUTEs."""

    def __init__(self, text: str):
        self.t = _tokens(text)
        self.i = 0
        self.defs: dict[str, dict] = {}
        self.routes: list[tuple[str, str]] = []

    def peek(self, k: int = 0) -> str | None:
        return self.t[self.i + k] if self.i + k < len(self.t) else None

    def next(self) -> str:
        tok = self.t[self.i]
        self.i += 1
        return tok

    def scene(self) -> list[dict]:
        nodes = []
        while self.peek() is not None:
            if self.peek() == "ROUTE":
                self.next()
                src = self.next()
                assert self.next() == "TO"
                self.routes.append((src, self.next()))
            else:
                nodes.append(self.node())
        return nodes

    def node(self) -> dict:
        name = None
        if self.peek() == "DEF":
            self.next()
            name = self.next()
        if self.peek() == "USE":
            self.next()
            return self.defs[self.next()]
        node = {"type": self.next(), "fields": {}, "children": []}
        assert self.next() == "{"
        while self.peek() != "}":
            if self.peek() == "DEF" or self.peek(1) == "{":
                node["children"].append(self.node())
            else:
                field = self.next()
                node["fields"][field] = self.value()
        self.next()
        if name:
            self.defs[name] = node
        return node

    def value(self):
        if self.peek() == "[":
            self.next()
            items = []
            while self.peek() != "]":
                items.append(self.node() if self.peek(1) == "{" or self.peek() in ("DEF", "USE")
                             else float(self.next()))
            self.next()
            return items
        if self.peek() in ("DEF", "USE") or self.peek(1) == "{":
            return self.node()
        values = []
        while re.fullmatch(r"[-+0-9.eE]+", self.peek() or ""):
            values.append(float(self.next()))
        return values if values else self.next()


def test_vrml_reparses_to_the_animation(tmp_path, cloth):
    write_wrl(tmp_path / "a.wrl", cloth)
    text = (tmp_path / "a.wrl").read_text()
    assert text.startswith("#VRML V2.0 utf8\n")
    p = _Parser(text)
    nodes = p.scene()
    coords = np.array(p.defs["Coords"]["fields"]["point"]).reshape(-1, 3)
    assert np.abs(coords - cloth.positions[0]).max() <= 5e-7
    faces = [np.array(s["fields"]["geometry"]["fields"]["coordIndex"]).reshape(-1, 4)
             for s in nodes[0]["fields"]["children"]]
    faces = np.concatenate(faces)
    assert np.all(faces[:, 3] == -1)
    assert sorted(map(tuple, faces[:, :3].astype(int))) == sorted(map(tuple, cloth.triangles))
    motion = p.defs["Motion"]["fields"]
    keys = np.array(motion["key"])
    assert len(keys) == cloth.n_frames and keys[0] == 0 and keys[-1] == 1
    values = np.array(motion["keyValue"]).reshape(cloth.n_frames, -1, 3)
    assert np.abs(values - cloth.positions).max() <= 5e-7
    assert p.defs["Clock"]["fields"]["cycleInterval"][0] == pytest.approx(cloth.times[-1] - cloth.times[0])
    assert p.defs["Clock"]["fields"]["loop"] == "TRUE"
    assert ("Clock.fraction_changed", "Motion.set_fraction") in p.routes
    assert ("Motion.value_changed", "Coords.set_point") in p.routes


def test_inventor_reparses_with_one_coordinate_set_per_frame(tmp_path, cloth):
    write_iv(tmp_path / "a.iv", cloth, [0, 10, 20])
    text = (tmp_path / "a.iv").read_text()
    assert text.startswith("#Inventor V2.1 ascii\n")
    (root,) = _Parser(text).scene()
    kinds = [c["type"] for c in root["children"]]
    assert kinds[:3] == ["ShapeHints", "Blinker", "TextureCoordinate2"]
    blinker = root["children"][1]
    for child, k in zip(blinker["children"], [0, 10, 20], strict=True):
        pts = np.array(child["fields"]["point"]).reshape(-1, 3)
        assert np.abs(pts - cloth.positions[k]).max() <= 5e-7
    pieces = root["children"][3:]
    assert [c["type"] for c in pieces] == ["Separator", "Separator"]
    faces = np.concatenate([np.array(s["children"][1]["fields"]["coordIndex"]).reshape(-1, 4)
                            for s in pieces])
    assert sorted(map(tuple, faces[:, :3].astype(int))) == sorted(map(tuple, cloth.triangles))


# ---------------------------------------------------------------- OBJ


def _read_obj(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    v, vt, f, groups = [], [], [], []
    for line in path.read_text().splitlines():
        parts = line.split()
        if not parts or parts[0] == "#":
            continue
        if parts[0] == "v":
            v.append([float(x) for x in parts[1:]])
        elif parts[0] == "vt":
            vt.append([float(x) for x in parts[1:]])
        elif parts[0] == "g":
            groups.append(parts[1])
        elif parts[0] == "f":
            f.append([[int(i) for i in c.split("/")] for c in parts[1:]])
    return np.array(v), np.array(vt), np.array(f), groups


def test_obj_frame_with_texture_coordinates(tmp_path, cloth):
    write_obj(tmp_path / "a.obj", cloth, -1)
    v, vt, f, groups = _read_obj(tmp_path / "a.obj")
    assert np.abs(v - cloth.positions[-1]).max() <= 5e-7
    assert np.abs(vt - cloth.topology.uv).max() <= 5e-7
    assert np.array_equal(f[:, :, 0], f[:, :, 1])
    assert sorted(map(tuple, f[:, :, 0] - 1)) == sorted(map(tuple, cloth.triangles))
    assert groups == ["front", "back"]


def test_obj_per_frame_folder(tmp_path, cloth):
    paths = write_obj_frames(tmp_path / "frames", cloth, [0, 7])
    assert [p.name for p in paths] == ["frame_00000.obj", "frame_00007.obj"]
    v, *_ = _read_obj(paths[1])
    assert np.abs(v - cloth.positions[7]).max() <= 5e-7
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames"]


# ---------------------------------------------------------------- 3DS


def _chunks(raw: bytes, start: int, end: int) -> list[tuple[int, int, int]]:
    out, pos = [], start
    while pos < end:
        cid, length = struct.unpack_from("<HI", raw, pos)
        assert length >= 6 and pos + length <= end, "chunk overruns its parent"
        out.append((cid, pos + 6, pos + length))
        pos += length
    assert pos == end
    return out


def _cstr(raw: bytes, pos: int) -> tuple[str, int]:
    stop = raw.index(b"\0", pos)
    return raw[pos:stop].decode("ascii"), stop + 1


def _read_3ds(raw: bytes) -> list[dict]:
    (main,) = _chunks(raw, 0, len(raw))
    assert main[0] == 0x4D4D
    objects = []
    for cid, s, e in _chunks(raw, main[1], main[2]):
        if cid != 0x3D3D:
            continue
        for oid, os_, oe in _chunks(raw, s, e):
            if oid != 0x4000:
                continue
            name, pos = _cstr(raw, os_)
            ((mid, ms, me),) = _chunks(raw, pos, oe)
            assert mid == 0x4100
            obj = {"name": name}
            for sid, ss, se in _chunks(raw, ms, me):
                (count,) = struct.unpack_from("<H", raw, ss)
                if sid == 0x4110:
                    obj["xyz"] = np.frombuffer(raw, "<f4", count * 3, ss + 2).reshape(-1, 3)
                elif sid == 0x4140:
                    obj["uv"] = np.frombuffer(raw, "<f4", count * 2, ss + 2).reshape(-1, 2)
                elif sid == 0x4120:
                    obj["faces"] = np.frombuffer(raw, "<u2", count * 4, ss + 2).reshape(-1, 4)[:, :3]
                    _chunks(raw, ss + 2 + 8 * count, se)  # the face-material sub-chunk is well formed
            objects.append(obj)
    return objects


def test_3ds_chunk_tree_holds_the_frame(tmp_path, cloth):
    write_3ds(tmp_path / "a.3ds", cloth, 4)
    objects = _read_3ds((tmp_path / "a.3ds").read_bytes())
    assert [o["name"] for o in objects] == ["P0_0", "P1_0"]
    tris = []
    for o in objects:
        world = o["xyz"][o["faces"]]
        tris.append(world)
        assert o["xyz"].shape[0] <= MAX_COUNT
    got = np.concatenate(tris).reshape(-1, 9)
    want = cloth.positions[4][cloth.triangles].reshape(-1, 9)
    assert np.array_equal(np.unique(got, axis=0), np.unique(want, axis=0))


@pytest.mark.parametrize("nx, objects_expected", [(150, 1), (260, 7)])
def test_3ds_splits_pieces_beyond_the_65535_limit(nx, objects_expected):
    from efabric.io.animation import Animation, Topology
    from efabric.physics.grid import rectangle_mesh

    v2, tris = rectangle_mesh(1.0, 1.0, nx, nx)  # 150: 45,000 triangles; 260: 68,121 vertices
    pos = np.zeros((1, len(v2), 3), np.float32)
    pos[0, :, :2] = v2
    anim = Animation(Topology.plain(tris, v2), np.zeros(1), pos)
    objects = _read_3ds(tds_bytes(anim, 0))
    assert len(objects) == objects_expected
    assert sum(len(o["faces"]) for o in objects) == len(tris)
    assert all(len(o["xyz"]) <= MAX_COUNT and len(o["faces"]) <= MAX_COUNT for o in objects)
