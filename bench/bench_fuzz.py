"""Bounded fuzz run of the real `efabric` command line (issue 20): every reader and command, each case a
subprocess (`python -m efabric ...`) in its own folder with a timeout, classified as

  ok         exit 0 and its outputs valid (files there, non-empty; .trj/.wvt/JSON read back)
  clean      a refusal: exit 2 (1 for `seam check`, 130), exactly one stderr line, no traceback
  unclean    a refusal with another exit status or more than one stderr line (warnings, usage boxes)
  traceback  'Traceback' on stderr, or exit 1 with 'internal error'
  hang       still running at the timeout (killed with its process group)
  partial    a failing run left something behind: a '.part' file, a new file or folder
  destroyed  a failing run changed or removed a file that was there before (outputs are pre-created)
  invalid    exit 0 but an output missing, empty or unreadable

Seeded and reproducible: `python bench/bench_fuzz.py --seed 20 --workers 2` (add `--json` for the
figures and every failing case, `--scale 0.2` for a short run, `--kinds dxf,scene` for some kinds).
The inputs: the bundled skirt (DXF, .seam), a tiny scene (0.05 s) and its .trj/.wvt, a library
material, GarmentCode specifications from ../shared/data/real/garmentcode (a minimal one otherwise).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter, defaultdict
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "src" / "efabric" / "data"
SHARED_GC = ROOT.parent / "shared" / "data" / "real" / "garmentcode"
PYTHON = sys.executable
PRE = b"PRE-EXISTING OUTPUT, must survive a failing run\n"

# cases per input kind at --scale 1 (about 1,550 in all)
COUNTS = {"dxf": 330, "seam": 110, "scene": 170, "material": 90, "trj": 110, "wvt": 110,
          "garmentcode": 130, "usage": 440, "output-path": 60}

BAD_NUMBERS = ["nan", "-nan", "inf", "-inf", "1e300", "-1e300", "-1", "0", "1e-300", "1e30", "-0",
               "99999999999999999999", "1e309"]


@dataclass
class Case:
    kind: str
    args: list[str]                      # after `python -m efabric`
    files: dict[str, bytes] = field(default_factory=dict)   # written into the case folder first
    dirs: list[str] = field(default_factory=list)           # folders made first
    outputs: list[str] = field(default_factory=list)        # what a successful run must leave
    read_only: list[str] = field(default_factory=list)      # folders made read-only for the run
    full_disk: list[str] = field(default_factory=list)      # folders on a 32 KiB file system
    ok_codes: tuple[int, ...] = (2,)
    note: str = ""


@dataclass
class Result:
    kind: str
    verdict: str
    code: int | None
    seconds: float
    command: str
    first_line: str
    note: str


# ---------------------------------------------------------------- mutations


def mutate_bytes(rng: random.Random, data: bytes, n: int | None = None) -> bytes:
    raw = bytearray(data)
    for _ in range(n or rng.randint(1, 6)):
        if not raw:
            raw += bytes([rng.randrange(256)])
            continue
        op = rng.choice(["flip", "insert", "delete", "truncate", "dup"])
        k = rng.randrange(len(raw))
        if op == "flip":
            raw[k] ^= 1 << rng.randrange(8)
        elif op == "insert":
            raw[k:k] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
        elif op == "delete":
            del raw[k:k + rng.randint(1, 16)]
        elif op == "truncate":
            del raw[k:]
        else:
            j = min(len(raw), k + rng.randint(1, 64))
            raw[k:k] = raw[k:j]
    return bytes(raw)


NUM = re.compile(r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$")


def mutate_lines(rng: random.Random, text: str, numbers=BAD_NUMBERS) -> str:
    lines = text.split("\n")
    for _ in range(rng.randint(1, 5)):
        op = rng.choice(["number", "number", "number", "dup", "delete", "swap", "bytes", "dupblock"])
        k = rng.randrange(len(lines))
        if op == "number":
            nums = [i for i, line in enumerate(lines) if NUM.match(line)]
            if nums:
                i = rng.choice(nums)
                lines[i] = rng.choice(numbers + [str(rng.uniform(-1e6, 1e6)), str(rng.randint(-10, 10**9))])
        elif op == "dup":
            lines.insert(k, lines[k])
        elif op == "delete":
            del lines[k]
        elif op == "swap":
            j = rng.randrange(len(lines))
            lines[k], lines[j] = lines[j], lines[k]
        elif op == "dupblock":
            j = min(len(lines), k + rng.randint(2, 200))
            lines[k:k] = lines[k:j]
        else:
            lines[k] = mutate_bytes(rng, lines[k].encode(), 1).decode("latin-1")
        if not lines:
            lines = [""]
    return "\n".join(lines)


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    return json.dumps(str(v))


def toml_text(doc: dict) -> str:
    top = [f"{k} = {toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    out = top[:]
    for k, v in doc.items():
        if isinstance(v, dict):
            out.append(f"\n[{k}]")
            out += [f"{kk} = {toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(out) + "\n"


WRONG = [float("nan"), float("inf"), float("-inf"), 1e300, -1e300, -1.0, -1, 0, 0.0, 10**30, 1e-300,
         "text", "", True, False, [], [1.0, 2.0], [float("nan")] * 3, {"a": 1}, "../../etc/passwd",
         "-1", 1e9, 1e-9, 86400.0, 2**63]


def mutate_doc(rng: random.Random, doc: dict, extra_keys: dict[str, list[str]]) -> dict:
    doc = json.loads(json.dumps(doc))
    for _ in range(rng.randint(1, 3)):
        op = rng.choice(["value", "value", "value", "value", "missing-section", "missing-key", "unknown-key",
                         "section-type"])
        sections = [k for k, v in doc.items() if isinstance(v, dict)]
        if op == "value":
            sec = rng.choice(list(extra_keys))
            key = rng.choice(extra_keys[sec])
            target = doc.setdefault(sec, {}) if sec else doc
            if not isinstance(target, dict):
                continue
            target[key] = rng.choice(WRONG)
        elif op == "missing-section" and sections:
            del doc[rng.choice(sections)]
        elif op == "missing-key":
            sec = rng.choice(sections) if sections and rng.random() < 0.7 else None
            target = doc[sec] if sec else doc
            keys = [k for k in target if not isinstance(target[k], dict)]
            if keys:
                del target[rng.choice(keys)]
        elif op == "unknown-key":
            sec = rng.choice(sections) if sections else None
            (doc[sec] if sec else doc)[f"bogus_{rng.randrange(100)}"] = 1
        elif op == "section-type" and sections:
            doc[rng.choice(sections)] = rng.choice([1, "x", [1, 2], float("nan")])
    return doc


def json_text(obj) -> bytes:
    """JSON (NaN and Infinity as Python writes them) with the deep-nesting placeholders spelt out."""
    text = json.dumps(obj)
    return re.sub(r'"__DEEP_(\d+)__"', lambda m: "[" * int(m.group(1)) + "0" + "]" * int(m.group(1)),
                  text).encode()


def mutate_json(rng: random.Random, obj, depth_limit: int = 2000):
    """A copy of a JSON tree with a few leaves replaced, keys dropped, lists emptied or nested deep."""
    obj = json.loads(json.dumps(obj))
    paths = []

    def walk(node, path):
        paths.append(path)
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, path + [k])
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, path + [i])
    walk(obj, [])
    for _ in range(rng.randint(1, 4)):
        path = rng.choice(paths[1:] or paths)
        parent = obj
        for p in path[:-1]:
            parent = parent[p]
        last = path[-1] if path else None
        op = rng.choice(["leaf", "leaf", "leaf", "drop", "deep", "dup", "empty-name"])
        try:
            if op == "leaf":
                parent[last] = rng.choice(WRONG + [None, float("nan"), 1e300, -1e300, 1e-300, "", [0, 0, 0],
                                                   "left_ftorso", {"edge": 0}])
            elif op == "drop":
                if isinstance(parent, dict):
                    del parent[last]
                elif isinstance(parent, list):
                    parent.pop(last)
            elif op == "deep":  # nested lists, spelt out when the tree is written (json_text)
                parent[last] = f"__DEEP_{rng.choice([50, 500, depth_limit])}__"
            elif op == "dup" and isinstance(parent, list):
                parent.append(parent[last])
            elif op == "empty-name" and isinstance(parent, dict) and isinstance(last, str):
                parent[""] = parent.pop(last)
        except (KeyError, IndexError, TypeError):
            pass
    return obj


# ---------------------------------------------------------------- the base inputs


BASE_SCENE = {
    "simulation": {"duration": 0.05, "time_step": 0.025, "frame_rate": 40.0, "newton_iterations": 1},
    "garment": {"bundled": "skirt", "spacing": 0.12},
    "avatar": {"source": "default"},
    "materials": {"default": "cotton-shirting"},
    "collision": {"self_collision": False},
}
SCENE_KEYS = {
    "simulation": ["duration", "time_step", "precision", "newton_iterations", "linear_solver",
                   "drape_time_step", "solver", "frame_rate"],
    "garment": ["bundled", "project", "spacing"],
    "avatar": ["source", "units"],
    "materials": ["default", "pieces"],
    "loads": ["gravity", "wind", "wind_drag", "damping"],
    "seams": ["stiffness", "damping", "reach", "merge_distance", "closing_time", "sew_distance"],
    "collision": ["thickness", "friction", "self_collision"],
    "": ["fixed"],
    "server": ["address"],
}
MATERIAL_KEYS = {
    "": ["name", "areal_density", "thickness", "stretch_warp", "stretch_weft", "shear", "poisson_warp_weft",
         "bending_warp", "bending_weft", "bending_bias", "damping_mass", "damping_strain", "friction",
         "shear_friction", "shear_friction_growth", "category"],
    "curve_warp": ["strain", "stress"],
    "curve_weft": ["strain", "stress"],
}
MINIMAL_GC = {"pattern": {"panels": {
    "front": {"translation": [0, 0, 0.2], "rotation": [0, 0, 0],
              "vertices": [[0, 0], [40, 0], [40, 60], [0, 60]],
              "edges": [{"endpoints": [k, (k + 1) % 4]} for k in range(4)]},
    "back": {"translation": [0, 0, -0.2], "rotation": [0, 180, 0],
             "vertices": [[0, 0], [40, 0], [40, 60], [0, 60]],
             "edges": [{"endpoints": [k, (k + 1) % 4]} for k in range(4)]}},
    "stitches": [[{"panel": "front", "edge": 1}, {"panel": "back", "edge": 3}]]},
    "properties": {"units_in_meter": 100, "curvature_coords": "relative"}}


def run_cli(args: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([PYTHON, "-m", "efabric", *args], cwd=cwd, capture_output=True, timeout=timeout,
                          env=child_env())


def child_env() -> dict[str, str]:
    env = dict(os.environ)
    for k in ("EFABRIC_DEBUG", "EFABRIC_FUZZ_SCALE"):
        env.pop(k, None)
    env.update(NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1",
               MPLBACKEND="Agg", COLUMNS="200", PYTHONWARNINGS="default", TERM="dumb")
    return env


def make_inputs(work: Path) -> dict[str, bytes]:
    """The valid inputs the mutations start from: a tiny run's .trj and its .wvt, and the help texts."""
    base = work / "base"
    base.mkdir()
    (base / "s.toml").write_text(toml_text(BASE_SCENE))
    making = (["simulate", "s.toml", "-o", "o", "--allow-crossings"], ["compress", "o/s.trj", "-o", "s.wvt"])
    for args in making:
        done = run_cli(args, base)
        if done.returncode:
            sys.exit(f"bench_fuzz: making the inputs failed: efabric {' '.join(args)}: "
                     f"{done.stderr.decode()}")
    return {"trj": (base / "o" / "s.trj").read_bytes(), "wvt": (base / "s.wvt").read_bytes()}


def command_tree(work: Path) -> dict[str, list[str]]:
    """Every leaf command of `efabric --help` and its groups, with the options its help lists."""
    box = re.compile(r"^│ (\S+) ")

    def commands(prefix: list[str]) -> list[str]:
        text = run_cli([*prefix, "--help"], work).stdout.decode()
        part = text.split("Commands", 1)
        if len(part) < 2:
            return []
        return [m.group(1) for line in part[1].splitlines() if (m := box.match(line))]

    tree = {}
    for name in commands([]):
        subs = commands([name])
        for leaf in ([[name, s] for s in subs] if subs else [[name]]):
            text = run_cli([*leaf, "--help"], work).stdout.decode()
            opts = sorted(set(re.findall(r"(--[a-z][a-z0-9-]+)", text)) - {"--help"})
            tree[" ".join(leaf)] = opts
    return tree


# ---------------------------------------------------------------- case generators


def dxf_cases(rng, n, inputs):
    skirt = (DATA / "garments" / "skirt.dxf").read_bytes()
    text = skirt.decode("latin-1")
    for _ in range(n):
        if rng.random() < 0.3:
            data = mutate_bytes(rng, skirt)
        else:
            data = mutate_lines(rng, text).encode("latin-1")
        opts = rng.choice([[], [], [], ["--units", rng.choice(["mm", "cm", "m", "inch", "ft"])],
                           ["--spacing", rng.choice(["0.02", "0.05", "1e-7", "nan", "-1"])],
                           ["--corner-angle", rng.choice(["30", "nan", "-5", "400"])],
                           ["--points-per-side", rng.choice(["3", "0", "-1", "100000000"])]])
        yield Case("dxf", ["pattern", "import", "in.dxf", "-o", "proj", *opts], {"in.dxf": data},
                   outputs=["proj/garment.toml"])


def seam_cases(rng, n, inputs):
    seam = (DATA / "garments" / "skirt.seam").read_text()
    skirt = (DATA / "garments" / "skirt.dxf").read_bytes()
    tokens = ["skirt_front", "skirt_back", "waistband", "nosuch", "-1", "+1", "0", "999999", "nan", "1e300",
              "seam", "belt", "", "#", "x" * 300]
    for _ in range(n):
        op = rng.random()
        if op < 0.25:
            data = mutate_bytes(rng, seam.encode())
        elif op < 0.5:
            data = mutate_lines(rng, seam).encode("latin-1")
        else:
            lines = seam.split("\n")
            for _ in range(rng.randint(1, 4)):
                k = rng.randrange(len(lines))
                words = lines[k].split(" ")
                if words:
                    words[rng.randrange(len(words))] = rng.choice(tokens + [str(rng.randint(-5, 200))])
                lines[k] = " ".join(words)
            data = "\n".join(lines).encode()
        yield Case("seam", ["pattern", "import", "in.dxf", "--seams", "in.seam", "-o", "proj"],
                   {"in.dxf": skirt, "in.seam": data}, outputs=["proj/garment.toml"])


def scene_cases(rng, n, inputs):
    material = (DATA / "fabrics" / "cotton-shirting.toml").read_bytes()
    for k in range(n):
        if k % 10 == 0:
            text = mutate_bytes(rng, toml_text(BASE_SCENE).encode())
        else:
            doc = mutate_doc(rng, BASE_SCENE, SCENE_KEYS)
            if rng.random() < 0.1 and isinstance(doc.get("materials", {}), dict):
                doc.setdefault("materials", {})["default"] = "m.toml"
            text = toml_text(doc).encode()
        pre = {"out/s.trj": PRE, "out/s.png": PRE, "out/summary.json": PRE}
        yield Case("scene", ["simulate", "s.toml", "-o", "out"], {"s.toml": text, "m.toml": material, **pre},
                   outputs=["out/s.trj", "out/summary.json"])


def material_cases(rng, n, inputs):
    import tomllib

    base = tomllib.loads((DATA / "fabrics" / "cotton-shirting.toml").read_text())
    for k in range(n):
        if k % 8 == 0:
            text = mutate_bytes(rng, (DATA / "fabrics" / "cotton-shirting.toml").read_bytes())
        else:
            doc = mutate_doc(rng, base, MATERIAL_KEYS)
            if rng.random() < 0.3:
                curve = doc.setdefault("curve_warp", {}) if isinstance(doc.get("curve_warp"), dict) else {}
                curve["strain"] = rng.choice([[0.0, 0.02], [0.0, 0.05, 0.01], [0.0, float("nan"), 0.1],
                                              [], [0.0] * 3, [0.0, 1e300, 1e301]])
            text = toml_text(doc).encode()
        yield Case("material", ["lab", "tensile", "-m", "m.toml", "--steps", "3", "--json", "-o", "t.png"],
                   {"m.toml": text, "t.png": PRE}, outputs=["t.png"])


def result_commands(rng, src: str, kind: str):
    fmt = rng.choice(["glb", "wrl", "iv", "obj", "3ds"])
    options = [
        (["info", src], []),
        (["export", src, "--format", fmt, "--frame", "-1", "-o", f"x.{fmt}"], [f"x.{fmt}"]),
        (["export", src, "--format", "glb", "-o", "x.glb"], ["x.glb"]),
    ]
    if kind == "trj":
        options.append((["compress", src, "-o", "c.wvt"], ["c.wvt"]))
        options.append((["compress", src, "-o", "c.wvt"], ["c.wvt"]))
    else:
        options.append((["decompress", src, "-o", "d.trj"], ["d.trj"]))
        options.append((["decompress", src, "-o", "d.trj", "--partial"], ["d.trj"]))
    return rng.choice(options)


def binary_cases(kind):
    def gen(rng, n, inputs):
        valid = inputs[kind]
        for k in range(n):
            op = k % 5
            if op == 0:
                data = valid[: rng.randrange(len(valid) + 1)]
            elif op == 1 and kind == "wvt":
                from efabric.io.wvt import chunk_boundaries
                ends = [0, *chunk_boundaries(valid)]
                data = valid[: rng.choice(ends) + rng.choice([0, 0, -1, 1, 7])]
            elif op == 2:
                data = valid[:16] + bytes(rng.randrange(256) for _ in range(rng.randint(0, 400)))
            else:
                data = mutate_bytes(rng, valid, rng.randint(1, 4))
            src = f"in.{kind}"
            args, outs = result_commands(rng, src, kind)
            files = {src: data, **{o: PRE for o in outs}}
            yield Case(kind, args, files, outputs=outs)
    return gen


def garmentcode_cases(rng, n, inputs):
    specs = sorted(SHARED_GC.glob("*_specification.json")) if SHARED_GC.is_dir() else []
    bases = [json.loads(p.read_text()) for p in specs] or [MINIMAL_GC]
    for k in range(n):
        base = bases[k % len(bases)]
        if k % 10 == 0:
            data = mutate_bytes(rng, json.dumps(base).encode())
        else:
            data = json_text(mutate_json(rng, base))
        yield Case("garmentcode", ["pattern", "import", "spec.json", "-o", "proj"], {"spec.json": data},
                   outputs=["proj/garment.toml"])


def usage_cases(tree):
    def gen(rng, n, inputs):
        names = sorted(tree)
        values = ["nan", "inf", "-1", "0", "abc", "", "1e300", "99999999999999999999", "-", "--", "x.toml",
                  "/nonexistent/file", "skirt", "cotton-shirting", "%s", "\x7f", "é"]
        for k in range(n):
            cmd = names[k % len(names)].split()
            opts = tree[" ".join(cmd)]
            op = rng.choice(["unknown", "badvalue", "missing-value", "bare", "extra", "badvalue"])
            args = list(cmd)
            if op == "unknown":
                args += [f"--{rng.choice(['zz', 'frob', 'out-put', 'jsn'])}{rng.randrange(99)}",
                         rng.choice(values)]
            elif op == "badvalue" and opts:
                args += [rng.choice(opts), rng.choice(values)] + ["/nonexistent/in.x"] * rng.randint(0, 2)
            elif op == "missing-value" and opts:
                args += ["/nonexistent/in.x", rng.choice(opts)]
            elif op == "extra":
                args += ["/nonexistent/a", "/nonexistent/b", "/nonexistent/c", "/nonexistent/d"]
            if op == "bare" and cmd == ["lab", "library"]:
                args += ["--category", "nosuch"]  # `lab library` alone is valid
            if op == "bare" and cmd == ["demo"]:
                args += ["--duration", "inf"]      # the demo alone runs for minutes
            yield Case("usage", args, ok_codes=(2,), note=op)
    return gen


def output_path_cases(rng, n, inputs):
    skirt = (DATA / "garments" / "skirt.dxf").read_bytes()
    scene = toml_text(BASE_SCENE).encode()
    trj, wvt = inputs["trj"], inputs["wvt"]
    writers = [
        ("pattern import", lambda o: ["pattern", "import", "in.dxf", "-o", o], {"in.dxf": skirt}, "folder"),
        ("compress", lambda o: ["compress", "in.trj", "-o", o], {"in.trj": trj}, "file"),
        ("decompress", lambda o: ["decompress", "in.wvt", "-o", o], {"in.wvt": wvt}, "file"),
        ("export glb", lambda o: ["export", "in.trj", "--format", "glb", "-o", o], {"in.trj": trj}, "file"),
        ("export obj", lambda o: ["export", "in.trj", "--format", "obj", "-o", o], {"in.trj": trj}, "folder"),
        ("export 3ds", lambda o: ["export", "in.wvt", "--format", "3ds", "-o", o], {"in.wvt": wvt}, "file"),
        ("simulate", lambda o: ["simulate", "s.toml", "-o", o], {"s.toml": scene}, "folder"),
        ("lab tensile", lambda o: ["lab", "tensile", "-m", "cotton-shirting", "--steps", "3", "-o", o], {},
         "file"),
    ]
    situations = ["is-dir", "under-file", "no-parent", "read-only", "full-disk", "file-for-folder"]
    k = 0
    while k < n:
        name, make, files, shape = writers[k % len(writers)]
        sit = situations[(k // len(writers)) % len(situations)]
        k += 1
        files = dict(files)
        dirs, ro, full = [], [], []
        if sit == "is-dir":
            out = "target"
            files["target/keep.txt"] = PRE
            if shape == "folder":
                out = "target/keep.txt"  # a file where the folder goes
        elif sit == "file-for-folder":
            files["target"] = PRE
            out = "target" if shape == "folder" else "target/out.bin"
        elif sit == "under-file":
            files["afile"] = PRE
            out = "afile/sub/out"
        elif sit == "no-parent":
            out = "missing/deeper/out"
        elif sit == "read-only":
            files["ro/keep.txt"] = PRE
            ro.append("ro")
            out = "ro/out" if shape == "folder" else "ro/out.bin"
        else:
            dirs.append("full")
            full.append("full")
            out = "full/out" if shape == "folder" else "full/out.bin"
        yield Case("output-path", make(out), files, dirs=dirs, read_only=ro, full_disk=full,
                   note=f"{name}: {sit}")


GENERATORS = {"dxf": dxf_cases, "seam": seam_cases, "scene": scene_cases, "material": material_cases,
              "trj": binary_cases("trj"), "wvt": binary_cases("wvt"), "garmentcode": garmentcode_cases,
              "output-path": output_path_cases}


# ---------------------------------------------------------------- running and judging


def snapshot(folder: Path) -> dict[str, str]:
    state = {}
    for path in sorted(folder.rglob("*")):
        rel = str(path.relative_to(folder))
        if path.is_dir():
            state[rel + "/"] = "dir"
        elif path.is_file():
            state[rel] = hashlib.sha1(path.read_bytes()).hexdigest()
    return state


def namespace_prefix(case: Case, folder: Path) -> list[str]:
    """A mount namespace with the read-only and full-disk folders (root: chmod does not stop root)."""
    if not (case.read_only or case.full_disk):
        return []
    steps = []
    for d in case.read_only:
        p = folder / d
        steps.append(f"mount --bind {p} {p} && mount -o remount,ro,bind {p}")
    for d in case.full_disk:
        steps.append(f"mount -t tmpfs -o size=32k tmpfs {folder / d}")
    return ["unshare", "-m", "sh", "-c", " && ".join(steps) + ' && exec "$@"', "sh"]


def valid_output(path: Path) -> bool:
    if not path.exists() or (path.is_file() and path.stat().st_size == 0):
        return False
    if path.suffix in (".trj", ".wvt") and path.is_file():
        from efabric.io.read import read_animation

        try:
            anim = read_animation(path)
        except Exception:
            return False
        import numpy as np

        return bool(np.isfinite(anim.positions).all())
    return True


def run_case(case: Case, work: Path, index: int, timeout: float) -> Result:
    folder = work / f"case{index:05d}"
    folder.mkdir()
    for d in case.dirs:
        (folder / d).mkdir(parents=True, exist_ok=True)
    for rel, data in case.files.items():
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        (folder / rel).write_bytes(data)
    before = snapshot(folder)
    prefix = namespace_prefix(case, folder)
    if os.geteuid() != 0:
        for d in case.read_only:
            os.chmod(folder / d, 0o555)
    argv = [*prefix, PYTHON, "-m", "efabric", *case.args]
    command = "python -m efabric " + " ".join(_quote(a) for a in case.args)
    if case.read_only or case.full_disk:
        where = [*(d + " read-only" for d in case.read_only),
                 *(d + " on a full 32 KiB disk" for d in case.full_disk)]
        command += f"   [{', '.join(where)}]"
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=child_env(),
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
        code = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        code = None
    seconds = time.perf_counter() - t0
    for d in case.read_only:
        os.chmod(folder / d, 0o755)
    stderr = err.decode("utf-8", "replace")
    lines = [line for line in stderr.splitlines() if line.strip()]
    first = next((line for line in lines if "Error" in line or line.startswith("efabric:")), lines[0] if lines
                 else "")
    if "Traceback" in stderr:
        tail = [line for line in lines if not line.startswith(" ")]
        first = tail[-1] if tail else first
    after = snapshot(folder)
    verdict = judge(case, folder, code, stderr, lines, before, after)
    if verdict in ("ok", "clean"):
        shutil.rmtree(folder, ignore_errors=True)
    return Result(case.kind, verdict, code, seconds, command, first[:300], case.note)


def judge(case, folder, code, stderr, lines, before, after) -> str:
    if code is None:
        return "hang"
    if "Traceback" in stderr or (code == 1 and "internal error" in stderr):
        return "traceback"
    if code == 0 or (code == 3 and "fails its checks" in stderr and len(lines) == 1):
        # 3: a finished run whose final state fails a check still writes all its results
        return "ok" if all(valid_output(folder / o) for o in case.outputs) else "invalid"
    changed = [k for k, v in before.items() if after.get(k) != v]
    if changed:
        return "destroyed"
    new = [k for k in after if k not in before]
    if any(".part" in k and ".partial.trj" not in k for k in new) or new:
        allowed = [k for k in new if k.endswith(".partial.trj") and ".partial.trj" in stderr]
        if len(allowed) < len(new):
            return "partial"
    if code in (*case.ok_codes, 2, 130) and len(lines) == 1:
        return "clean"
    return "unclean"


def _quote(arg: str) -> str:
    return arg if re.fullmatch(r"[\w./:=+-]+", arg) else json.dumps(arg)


VERDICTS = ["ok", "clean", "unclean", "traceback", "hang", "partial", "destroyed", "invalid"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=20)
    ap.add_argument("--scale", type=float, default=1.0, help="case counts times this")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--kinds", default=",".join(COUNTS), help="comma-separated input kinds")
    ap.add_argument("--json", action="store_true", help="print the figures and failing cases as JSON")
    ap.add_argument("--keep", action="store_true", help="keep the case folders of failing cases")
    opts = ap.parse_args()
    sys.path.insert(0, str(ROOT / "src"))
    t_start = time.perf_counter()
    work = Path(tempfile.mkdtemp(prefix="efabric-fuzz-"))
    try:
        inputs = make_inputs(work)
        kinds = [k for k in opts.kinds.split(",") if k]
        tree = command_tree(work) if "usage" in kinds else {}
        GENERATORS["usage"] = usage_cases(tree)
        cases: list[Case] = []
        for kind in kinds:
            rng = random.Random(f"{opts.seed}-{kind}")
            cases += list(GENERATORS[kind](rng, max(1, round(COUNTS[kind] * opts.scale)), inputs))
        results: list[Result] = []
        with ThreadPoolExecutor(opts.workers) as pool:
            futures = [pool.submit(run_case, c, work, i, opts.timeout) for i, c in enumerate(cases)]
            for done, fut in enumerate(as_completed(futures), 1):
                results.append(fut.result())
                if not opts.json and done % 100 == 0:
                    print(f"  {done}/{len(cases)} cases, {time.perf_counter() - t_start:.0f} s",
                          file=sys.stderr)
    finally:
        if not opts.keep:
            shutil.rmtree(work, ignore_errors=True)
    wall = time.perf_counter() - t_start
    table = defaultdict(Counter)
    for r in results:
        table[r.kind][r.verdict] += 1
    failing = [r for r in results if r.verdict not in ("ok", "clean")]
    failing.sort(key=lambda r: (VERDICTS.index(r.verdict), r.kind, r.command))
    figures = {
        "seed": opts.seed, "scale": opts.scale, "workers": opts.workers, "timeout_s": opts.timeout,
        "cases": len(results), "wall_s": round(wall, 1), "commands": sorted(tree),
        "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} cores, "
                   f"Python {platform.python_version()}",
        "table": {k: dict(table[k]) for k in kinds},
        "totals": dict(sum(table.values(), Counter())),
        "failing": [r.__dict__ for r in failing],
    }
    if opts.json:
        print(json.dumps(figures, indent=2))
        return
    width = max(len(k) for k in kinds) + 2
    print(f"{'kind':{width}s}{'cases':>7s}" + "".join(f"{v:>11s}" for v in VERDICTS))
    for kind in [*kinds, "total"]:
        row = figures["totals"] if kind == "total" else table[kind]
        print(f"{kind:{width}s}{sum(row.values()):7d}" + "".join(f"{row.get(v, 0):11d}" for v in VERDICTS))
    print(f"{len(results)} cases in {wall:.0f} s ({opts.workers} workers, timeout {opts.timeout:.0f} s, "
          f"seed {opts.seed})")
    for r in failing:
        print(f"{r.verdict:10s} {r.kind:12s} exit {r.code}: {r.command}\n{'':23s}{r.first_line}")


if __name__ == "__main__":
    main()
