"""Without a writable HOME (and with a read-only package) efabric still imports and compiles its
kernels: NUMBA_CACHE_DIR falls back to a per-user temporary folder, a user's own setting is kept."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import efabric
from efabric import environment

SRC = Path(efabric.__file__).resolve().parent

KERNEL = """
import os, numpy as np
import efabric as ef
from efabric.physics.forces.bending.force import BendingForce
verts = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], float)
model = ef.build_cloth_model(verts, np.array([[0, 1, 2], [1, 3, 2]]), ef.resolve_material("cotton-shirting"))
x = np.column_stack([verts, [0, 0, 0, 0.1]])
assert np.all(np.isfinite(BendingForce(model).evaluate(x, 0 * x, 0.0, jacobian=True).forces))
print("cache", os.environ.get("NUMBA_CACHE_DIR"))
"""


def no_home() -> str:
    """A HOME that cannot be created: root can make /nonexistent, nobody can make a folder in /proc."""
    return "/proc/efabric-no-home" if Path("/proc/self").exists() else "/nonexistent"


def env_without_home(tmp_path: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("XDG_CACHE_HOME", "NUMBA_CACHE_DIR")}
    (tmp_path / "tmp").mkdir(exist_ok=True)
    env.update(HOME=no_home(), TMPDIR=str(tmp_path / "tmp"), **extra)
    return env


def run(args: list[str], env: dict[str, str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], env=env, cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


def test_commands_run_without_a_writable_home(tmp_path):
    env = env_without_home(tmp_path)
    done = run(["-m", "efabric", "--version"], env, tmp_path)
    assert done.returncode == 0 and done.stdout.startswith("efabric "), done.stderr
    done = run(["-m", "efabric", "lab", "library", "--json"], env, tmp_path)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    done = run(["-c", KERNEL], env, tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]


def read_only_copy(tmp_path: Path) -> tuple[list[str], Path] | None:
    """A copy of the package on a read-only folder: a read-only bind mount as root (chmod does not stop
    root), chmod otherwise; the command prefix that runs inside it, or None where neither can be made."""
    pkg = tmp_path / "pkg"
    shutil.copytree(SRC, pkg / "efabric", ignore=shutil.ignore_patterns("__pycache__"))
    if os.geteuid() != 0:
        for folder, _dirs, _files in os.walk(pkg):
            os.chmod(folder, 0o555)
        return [], pkg
    if shutil.which("unshare") is None:
        return None
    probe = subprocess.run(["unshare", "-m", "sh", "-c", f"mount --bind {pkg} {pkg} && "
                            f"mount -o remount,ro,bind {pkg} && ! touch {pkg}/x 2>/dev/null"],
                           capture_output=True)
    if probe.returncode != 0:
        return None
    return ["unshare", "-m", "sh", "-c", f'mount --bind {pkg} {pkg} && mount -o remount,ro,bind {pkg} && '
            'exec "$@"', "sh"], pkg


def test_read_only_package_without_home_caches_in_temp(tmp_path):
    made = read_only_copy(tmp_path)
    if made is None:
        pytest.skip("cannot make a read-only folder here (root without mount namespaces)")
    prefix, pkg = made
    try:
        env = env_without_home(tmp_path, PYTHONPATH=str(pkg))
        done = subprocess.run([*prefix, sys.executable, "-c", KERNEL], env=env, cwd=tmp_path,
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-2000:]
        folder = tmp_path / "tmp" / f"efabric-numba-{os.getuid()}"
        assert f"cache {folder}" in done.stdout and any(folder.iterdir())
        assert not list((pkg / "efabric").rglob("*.nbi"))
        # a user's own NUMBA_CACHE_DIR is kept, even one that cannot be written (numba's error stands)
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
        done = subprocess.run([*prefix, sys.executable, "-c", "import efabric, os; "
                               "print(os.environ['NUMBA_CACHE_DIR'])"], env=env, cwd=tmp_path,
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0 and done.stdout.strip() == str(tmp_path / "mine")
    finally:
        for folder, _dirs, _files in os.walk(pkg):
            os.chmod(folder, 0o755)


def test_fallback_only_when_nothing_else_is_writable(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(environment, "_in_tree_writable", lambda package: False)
    monkeypatch.setattr(environment, "user_cache_folder", lambda: Path("/proc/efabric-no-home/.cache/numba"))
    monkeypatch.setattr(environment.tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(environment, "_reload_numba_config", lambda: None)  # this process's numba stays
    assert environment.numba_cache_dir() == str(tmp_path / f"efabric-numba-{os.getuid()}")
    assert os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / f"efabric-numba-{os.getuid()}")
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/somewhere/else")
    assert environment.numba_cache_dir() is None and os.environ["NUMBA_CACHE_DIR"] == "/somewhere/else"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setattr(environment, "user_cache_folder", lambda: tmp_path / "cache" / "numba")
    assert environment.numba_cache_dir() is None and "NUMBA_CACHE_DIR" not in os.environ
    monkeypatch.setattr(environment, "_in_tree_writable", lambda package: True)
    monkeypatch.setattr(environment, "user_cache_folder", lambda: Path("/proc/efabric-no-home/.cache/numba"))
    assert environment.numba_cache_dir() is None and "NUMBA_CACHE_DIR" not in os.environ


# The demo's settings are checked before anything is written (issue 20: `--duration inf` wrote
# out/pattern.png and then ran forever).

@pytest.mark.parametrize(("args", "item"), [
    (["--duration", "inf"], "--duration"), (["--duration", "nan"], "--duration"),
    (["--duration", "-1"], "--duration"), (["--duration", "0"], "--duration"),
    (["--duration", "1e9"], "simulation.duration"),
    (["--garmentcode", "spec.json", "--body", "body.obj", "--lift", "nan"], "--lift"),
])
def test_bad_demo_settings_are_refused_before_out_exists(tmp_path, monkeypatch, capsys, args, item):
    from efabric.cli.main import main

    out = tmp_path / "out"
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["efabric", "demo", "-o", str(out), *args])
    with pytest.raises(SystemExit) as ex:
        main()
    err = capsys.readouterr().err
    assert ex.value.code == 2 and len(err.strip().splitlines()) == 1 and item in err, err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == []


def test_run_demo_checks_its_scene_before_writing(tmp_path):
    from efabric.demo import run_demo
    from efabric.errors import ConfigError

    out = tmp_path / "out"
    for duration in (float("inf"), float("nan"), -1.0, 1e9):
        with pytest.raises(ConfigError, match="simulation.duration"):
            run_demo("skirt", str(out), duration)
        assert not out.exists()


def test_demo_out_that_is_a_file_is_left_alone(tmp_path, monkeypatch, capsys):
    from efabric.cli.main import main

    out = tmp_path / "out"
    out.write_text("mine\n")
    monkeypatch.setattr(sys, "argv", ["efabric", "demo", "-o", str(out), "--duration", "0.1"])
    with pytest.raises(SystemExit) as ex:
        main()
    assert ex.value.code == 2 and "not a folder" in capsys.readouterr().err
    assert out.read_text() == "mine\n"
