"""Avatar loading names the real problem (issue 20): NaN/inf vertices, non-UTF-8 or random bytes,
broken glTF/GLB containers give one AvatarError line; seeded fuzzing of OBJ, STL, PLY, GLB and OFF
bodies never ends in another exception and each case finishes within a few seconds."""

from __future__ import annotations

import json
import os
import random
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from efabric.avatar.body import AvatarError
from efabric.avatar.loading import load_avatar
from efabric.errors import EfabricError

# EFABRIC_FUZZ_SCALE=10 runs ten times the cases (the campaign in docs/reliability.md)
SCALE = int(os.environ.get("EFABRIC_FUZZ_SCALE", "1"))
CASE_SECONDS = 5.0
OBJ_CASES = 150 * SCALE
BINARY_CASES = 30 * SCALE  # per format: STL, PLY, GLB, OFF


def body() -> trimesh.Trimesh:
    """A closed 1.7 m capsule standing on z: a small stand-in for a body."""
    mesh = trimesh.creation.capsule(height=1.4, radius=0.15, count=[12, 12])
    mesh.apply_translation([0, 0, 0.85])
    return mesh


@pytest.fixture
def files(tmp_path) -> dict[str, Path]:
    mesh = body()
    out = {}
    for ext in ("obj", "stl", "ply", "glb", "off", "gltf"):
        path = tmp_path / f"body.{ext}"
        mesh.export(path)
        out[ext] = path
    return out


def one_line(exc: BaseException, path: Path) -> str:
    text = str(exc)
    assert "\n" not in text and str(path) in text
    return text


def test_the_body_loads(files):
    for ext, path in files.items():
        avatar = load_avatar(path, units="m", up="z")
        assert len(avatar.faces) == len(body().faces), ext


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_a_non_finite_vertex_is_named(files, tmp_path, value):
    lines = files["obj"].read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("v "))
    lines[k] = f"v {value} 0 0.5"
    path = tmp_path / "nan.obj"
    path.write_text("\n".join(lines) + "\n")
    match = r"non-finite coordinates \(NaN or inf\), the first is vertex 0"
    with pytest.raises(AvatarError, match=match) as info:
        load_avatar(path, units="m")
    assert "not closed" not in one_line(info.value, path)


def test_an_absurd_vertex_is_named(files, tmp_path):
    lines = files["obj"].read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("v "))
    lines[k] = "v 1e300 0 0.5"
    path = tmp_path / "far.obj"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(AvatarError, match="1e\\+300 file units from the origin"):
        load_avatar(path, units="m")


def test_non_utf8_text_is_read(files, tmp_path):
    path = tmp_path / "latin.obj"
    path.write_bytes(b"# caf\xe9 \xff\xfe made in a foreign tool\n" + files["obj"].read_bytes())
    assert len(load_avatar(path, units="m").faces) == len(body().faces)


@pytest.mark.parametrize("ext", ["obj", "stl", "ply", "off", "glb", "gltf"])
def test_random_bytes_are_one_clear_line(tmp_path, ext):
    path = tmp_path / f"noise.{ext}"
    path.write_bytes(np.random.default_rng(7).bytes(4000))
    with pytest.raises(AvatarError) as info:
        load_avatar(path)
    text = one_line(info.value, path)
    assert "charset_normalizer" not in text and "local variable" not in text


def test_broken_gltf_references(files, tmp_path):
    doc = json.loads(files["gltf"].read_text())
    cases = {
        "missing accessor": ({"meshes": [{"primitives": [{"attributes": {"POSITION": 5}}]}],
                              "asset": {"version": "2.0"}}, "names accessor 5, the file has 0"),
        "huge count": ({**doc, "accessors": [{**a, "count": 10**9} for a in doc["accessors"]]}, "bad count"),
        "no meshes": ({**doc, "meshes": []}, "no meshes"),
        "view outside": ({**doc, "bufferViews": [{**v, "byteOffset": 10**6} for v in doc["bufferViews"]]},
                         "lies outside its buffer"),
        "not an object": ([1, 2], "not an object"),
    }
    for name, (content, match) in cases.items():
        path = tmp_path / f"{name.replace(' ', '_')}.gltf"
        path.write_text(json.dumps(content))
        with pytest.raises(AvatarError, match=match) as info:
            load_avatar(path)
        assert "local variable" not in one_line(info.value, path), name


def test_truncated_glb(files, tmp_path):
    data = files["glb"].read_bytes()
    for cut, match in [(len(data) // 2, "truncated"), (10, "no glTF header")]:
        path = tmp_path / "cut.glb"
        path.write_bytes(data[:cut])
        with pytest.raises(AvatarError, match=match):
            load_avatar(path)


def test_face_with_a_missing_vertex(files, tmp_path):
    path = tmp_path / "face.obj"
    path.write_text(files["obj"].read_text() + "f 1 2 99999\n")
    with pytest.raises(AvatarError):
        load_avatar(path, units="m")


# --------------------------------------------------------------------------------------------------
# fuzzing

WEIRD = ["nan", "inf", "-inf", "1e300", "-1e300", "0", "-1", "x", "", "1e-300", "99999999", "-99999999",
         "1" * 30, "0.5", "#"]


def mutate_obj(lines: list[str], rng: random.Random) -> list[str]:
    lines = list(lines)
    for _ in range(rng.randint(1, 5)):
        if len(lines) < 2:
            break
        k = rng.randrange(len(lines))
        op = rng.random()
        words = lines[k].split()
        if op < 0.5 and len(words) > 1:
            words[rng.randrange(1, len(words))] = rng.choice(WEIRD)
            lines[k] = " ".join(words)
        elif op < 0.65:
            del lines[k]
        elif op < 0.75:
            lines.insert(k, lines[rng.randrange(len(lines))])
        elif op < 0.85:
            lines.insert(k, rng.choice(["f 1 1 1", "f 0 1 2", "f -1 -2 -3", "f 1 2", "v 1 2", "vn 0 0 0",
                                        "f 1/2/3 4/5/6 7/8/9", "mtllib missing.mtl", "usemtl x", "o other"]))
        elif op < 0.95:
            b = bytearray(lines[k].encode())
            if b:
                b[rng.randrange(len(b))] = rng.randrange(128, 256)
            lines[k] = b.decode("latin-1")
        else:
            lines = lines[: rng.randrange(len(lines))]
    return lines


def mutate_bytes(data: bytes, rng: random.Random) -> bytes:
    b = bytearray(data)
    for _ in range(rng.randint(1, 8)):
        if len(b) < 2:
            break
        k = rng.randrange(len(b))
        op = rng.random()
        if op < 0.55:
            b[k] ^= 1 << rng.randrange(8)
        elif op < 0.7:
            b.insert(k, rng.randrange(256))
        elif op < 0.85:
            del b[k]
        else:
            b[k:k + 4] = rng.choice([b"\xff\xff\xff\x7f", b"\x00\x00\xc0\x7f", b"\x00\x00\x80\x7f",
                                     b"\0\0\0\0"])
    if rng.random() < 0.1:
        b = b[: rng.randrange(1, len(b))] if len(b) > 1 else b
    return bytes(b)


def run_case(path: Path, units) -> str:
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            avatar = load_avatar(path, units=units)
            assert np.all(np.isfinite(avatar.vertices))
            assert avatar.faces.min() >= 0 and avatar.faces.max() < len(avatar.vertices)
            outcome = "ok"
        except EfabricError as exc:
            assert str(exc).strip() and "\n" not in str(exc)
            outcome = "refused"
        except AssertionError:
            raise
        except BaseException as exc:
            pytest.fail(f"{path.name}: {type(exc).__name__}: {exc}")
    elapsed = time.perf_counter() - t0
    assert elapsed < CASE_SECONDS, f"{path.name} took {elapsed:.1f} s"
    return outcome


def test_fuzz_obj(files, tmp_path):
    lines = files["obj"].read_text().splitlines()
    rng = random.Random(2026)
    outcomes = {"ok": 0, "refused": 0}
    for case in range(OBJ_CASES):
        path = tmp_path / "case.obj"
        path.write_text("\n".join(mutate_obj(lines, rng)) + "\n", encoding="latin-1")
        outcomes[run_case(path, None if case % 3 == 0 else "m")] += 1
    assert outcomes["ok"] > 0 and outcomes["refused"] > 0


@pytest.mark.parametrize("ext", ["stl", "ply", "glb", "off"])
def test_fuzz_binary(files, tmp_path, ext):
    data = files[ext].read_bytes()
    rng = random.Random(ext)
    outcomes = {"ok": 0, "refused": 0}
    for _ in range(BINARY_CASES):
        path = tmp_path / f"case.{ext}"
        path.write_bytes(mutate_bytes(data, rng))
        outcomes[run_case(path, "m")] += 1
    assert sum(outcomes.values()) == BINARY_CASES
