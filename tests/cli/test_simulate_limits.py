"""`efabric simulate` validates everything before it creates OUT (issue 20): bad settings,
materials, fixed vertices, garment project, avatar file and cost limits are one stderr line with
exit 2, naming the field, with OUT absent afterwards or, when it held an earlier run, unchanged."""

from __future__ import annotations

from pathlib import Path

import pytest

DENSE = Path(__file__).resolve().parents[2] / "src/efabric/data/fabrics/cotton-shirting.toml"
TINY = '[simulation]\nduration = 0.05\ntime_step = 0.02\nframe_rate = 30\n[garment]\nspacing = 0.08\n'


def heavy_fabric(folder: Path) -> None:
    """materials/heavy.toml beside the scene: cotton shirting at 1e30 kg/m^2."""
    text = "\n".join("areal_density = 1e30" if line.startswith("areal_density =") else line
                     for line in DENSE.read_text().splitlines())
    (folder / "materials").mkdir()
    (folder / "materials" / "heavy.toml").write_text(text + "\n")


BAD_SCENES = {  # name: (scene TOML, text the one stderr line must hold)
    "duration_inf": ("[simulation]\nduration = inf\n", "simulation.duration"),
    "tiny_step": ("[simulation]\ntime_step = 1e-9\n", "simulation.time_step"),
    "long_step": ("[simulation]\ntime_step = 10\n", "simulation.time_step"),
    "huge_damping": ("[loads]\ndamping = 1e30\n", "loads.damping"),
    "nan_gravity": ("[loads]\ngravity = [0, nan, -9.81]\n", "loads.gravity"),
    "heavy_material": ('[materials]\ndefault = "materials/heavy.toml"\n', "areal_density"),
    "unknown_material": ('[materials]\ndefault = "no-such-fabric"\n', "materials.default"),
    "unknown_piece": ('[materials.pieces]\nnope = "denim"\n[garment]\nspacing = 0.08\n',
                      "materials.pieces.nope"),
    "missing_fixed": ('fixed = ["skirt_front:99999"]\n[garment]\nspacing = 0.08\n', "fixed.0"),
    "missing_project": ('[garment]\nproject = "no-such-project"\n', "no-such-project"),
    "missing_avatar": ('[avatar]\nsource = "no-such-body.obj"\n[garment]\nspacing = 0.08\n',
                       "no-such-body.obj"),
    "too_many_steps": ("[simulation]\nduration = 3600\ntime_step = 1e-3\n", "--max-steps"),
}


def write_scene(folder: Path, name: str, text: str) -> Path:
    heavy_fabric(folder)
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def one_error_line(run, *needles: str) -> str:
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, run.stderr
    assert lines[0].startswith("efabric: ") and "Traceback" not in run.stderr
    assert "Warning" not in run.stderr  # no numpy RuntimeWarning before the error
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("name", list(BAD_SCENES))
def test_bad_scene_is_refused_before_out_exists(tmp_path, efabric_cmd, name):
    text, needle = BAD_SCENES[name]
    scene = write_scene(tmp_path, name, text)
    out = tmp_path / "out"
    # from another working directory: paths in the scene are taken from the scene's folder
    run = efabric_cmd("simulate", scene, "-o", out, cwd=tmp_path.parent, timeout=120)
    one_error_line(run, needle)
    assert not out.exists()


def test_failing_run_leaves_an_earlier_output_unchanged(tmp_path, efabric_cmd):
    out = tmp_path / "out"
    out.mkdir()
    earlier = {"scene.trj": b"EFTRJ earlier frames" * 50, "scene.png": b"\x89PNG earlier",
               "summary.json": b'{"steps": 3}\n'}
    for name, data in earlier.items():
        (out / name).write_bytes(data)
    for text in ("[simulation]\ntime_step = 10\n", '[materials]\ndefault = "materials/heavy.toml"\n',
                 'fixed = ["skirt_front:99999"]\n[garment]\nspacing = 0.08\n',
                 "[simulation]\nduration = 0.05\n[garment]\nspacing = 0.08\n"):
        scene = tmp_path / "scene.toml"
        scene.write_text(text)
        if not (tmp_path / "materials").exists():
            heavy_fabric(tmp_path)
        extra = ["--max-frames", "1"] if "duration = 0.05" in text else []  # refused by the estimate
        one_error_line(efabric_cmd("simulate", scene, "-o", out, *extra, timeout=120))
        assert {p.name: p.read_bytes() for p in out.iterdir()} == earlier


@pytest.mark.parametrize("option, limit, raised, what", [
    ("--max-steps", "2", "10", "steps"),
    ("--max-frames", "1", "10", "frames"),
    ("--max-trajectory-gb", "1e-6", "1", "GB of trajectory"),
    ("--max-memory-gb", "0.01", "16", "GB of memory"),
])
def test_limit_refuses_with_the_estimate_and_the_option(tmp_path, efabric_cmd, option, limit, raised, what):
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY)
    out = tmp_path / "out"
    line = one_error_line(efabric_cmd("simulate", scene, "-o", out, option, limit, timeout=120),
                          "tiny.toml", what, option, "estimate: 3 steps, 2 frames")
    assert "beyond the limit" in line
    assert not out.exists()


def test_raised_limits_let_a_run_through(tmp_path, efabric_cmd):
    """Every limit just above the tiny run's estimate: it runs and writes its files."""
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY)
    out = tmp_path / "out"
    run = efabric_cmd("simulate", scene, "-o", out, "--max-steps", "3", "--max-frames", "2",
                      "--max-trajectory-gb", "0.001", "--max-memory-gb", "8", "--allow-crossings",
                      timeout=300)
    assert run.returncode == 0, run.stderr  # 3 steps leave the seams open: --allow-crossings warns only
    assert (out / "tiny.trj").stat().st_size > 0 and (out / "summary.json").exists()
