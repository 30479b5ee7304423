"""The command line in a fresh virtual environment built by the Makefile's own install step, so a
dependency that is used but not declared (like `click` once was) cannot hide behind the developer's
environment."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
OFFLINE = ("Could not find a version that satisfies", "No matching distribution found",
           "Failed to establish a new connection", "Temporary failure in name resolution",
           "Network is unreachable", "Name or service not known", "Connection refused", "ConnectTimeoutError",
           "ReadTimeoutError", "Max retries exceeded")


@pytest.mark.slow
def test_the_command_line_runs_in_a_fresh_venv(tmp_path):
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    venv = tmp_path / "venv"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    start = time.monotonic()
    build = subprocess.run(["make", "-C", str(REPO), "install", f"VENV={venv}", "NPM=none"],
                           capture_output=True, text=True, timeout=1200, env=env)
    seconds = time.monotonic() - start
    print(f"make install into a fresh venv: {seconds:.0f} s")
    if build.returncode != 0 and any(s in build.stdout + build.stderr for s in OFFLINE):
        pytest.skip(f"no package index reachable: {(build.stdout + build.stderr).strip().splitlines()[-1]}")
    assert build.returncode == 0, build.stdout + build.stderr
    efabric = venv / "bin" / "efabric"

    def run(*args):
        return subprocess.run([str(efabric), *map(str, args)], capture_output=True, text=True, timeout=300,
                              env=env, cwd=tmp_path)

    version = run("--version")
    assert (version.returncode, version.stdout, version.stderr) == (0, "efabric 0.1.0\n", "")
    helped = run("--help")
    assert helped.returncode == 0 and "lab" in helped.stdout and "pattern" in helped.stdout
    bad = run("lab", "tensile", "--angle", "x")
    assert bad.returncode == 2 and bad.stdout == "" and bad.stderr.count("\n") == 1
    assert bad.stderr.startswith("efabric: lab tensile: ") and "Traceback" not in bad.stderr
    listed = run("lab", "library", "--json")
    assert listed.returncode == 0, listed.stderr
    assert len(json.loads(listed.stdout)["fabrics"]) > 30
    skirt = REPO / "src" / "efabric" / "data" / "garments" / "skirt.dxf"
    imported = run("pattern", "import", skirt, "-o", tmp_path / "skirt", "--spacing", "0.05", "--json")
    assert imported.returncode == 0, imported.stderr
    pieces = [p["name"] for p in json.loads(imported.stdout)["pieces"]]
    assert pieces == ["skirt_front", "skirt_back", "waistband"]
