"""`efabric simulate`: a scene runs end to end (exit 3 when its final state fails a check); a bad
scene is one line, exit 2, nothing written."""

import json
import subprocess
import sys
from pathlib import Path

EFABRIC = [sys.executable, "-m", "efabric"]


def test_simulate_writes_its_results_then_exits_3_when_the_final_state_fails_a_check(tmp_path):
    # 0.05 s is far too short for the seams to close: the results are written, then exit status 3
    scene = tmp_path / "scene.toml"
    scene.write_text('[simulation]\nduration = 0.05\n[garment]\nbundled = "skirt"\nspacing = 0.06\n')
    out = tmp_path / "out"
    run = subprocess.run([*EFABRIC, "simulate", str(scene), "-o", str(out), "--json"],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 3, run.stderr
    summary = json.loads(run.stdout)
    assert summary["simulated_seconds"] > 0.04 and summary["vertices"] > 100
    assert (out / "scene.trj").stat().st_size > 0 and (out / "scene.png").exists()
    assert json.loads((out / "summary.json").read_text())["steps"] == summary["steps"]
    gap = summary["largest_seam_gap_m"]
    assert gap > 0.01 and summary["failed_checks"][0] == f"a seam open by {1e3 * gap:.1f} mm"
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "scene.toml" in lines[0] and "fails its checks: a seam open by" in lines[0]
    assert "--allow-crossings" in lines[0]


def test_allow_crossings_turns_a_failed_check_into_a_warning(tmp_path, capsys):
    from efabric.cli.main import run

    scene = tmp_path / "scene.toml"
    scene.write_text('[simulation]\nduration = 0.05\n[garment]\nbundled = "skirt"\nspacing = 0.08\n')
    assert run(["simulate", str(scene), "-o", str(tmp_path / "out"), "--allow-crossings"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("efabric: warning: UserWarning: the final state fails its checks")


def test_bad_scene_is_one_line_and_exit_2(tmp_path):
    scene = tmp_path / "bad.toml"
    scene.write_text("[simulation]\ntime_step = 0\n")
    out = tmp_path / "out"
    run = subprocess.run([*EFABRIC, "simulate", str(scene), "-o", str(out)], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.toml" in lines[0] and "simulation.time_step" in lines[0]
    assert not Path(out).exists()


def test_demo_dresses_a_garmentcode_pattern_on_a_garmentcode_body(tmp_path, real_data):
    folder = real_data / "garmentcode"
    out = tmp_path / "out"
    args = ["demo", "--garmentcode", str(folder / "dress_pencil_specification.json"),
            "--body", str(folder / "mean_all_tpose.obj"), "--duration", "0.05", "-o", str(out), "--json"]
    run = subprocess.run([*EFABRIC, *args, "--allow-crossings"], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr  # the seams are open after 0.05 s: a warning only
    assert "warning: UserWarning: the final state fails its checks: a seam open by" in run.stderr
    summary = json.loads(run.stdout)
    assert summary["garment"] == "dress_pencil" and summary["avatar_triangles"] > 40_000
    assert summary["vertices"] > 500 and summary["simulated_seconds"] > 0.04
    assert (out / "dress_pencil.trj").stat().st_size > 0 and (out / "dress_pencil.png").exists()


def test_demo_garmentcode_needs_a_body(tmp_path):
    out = tmp_path / "out"
    run = subprocess.run([*EFABRIC, "demo", "--garmentcode", "spec.json", "-o", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "--body" in lines[0] and "go together" in lines[0]
    assert not out.exists()
