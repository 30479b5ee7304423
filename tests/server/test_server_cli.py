"""`efabric token create` and `efabric serve`'s refusals, through the command's error boundary."""

from __future__ import annotations

import json

from efabric.cli.main import run
from efabric.server.store import Store, token_hash


def test_token_create_prints_a_token_stored_only_as_its_hash(tmp_path, capsys):
    data = tmp_path / "data"
    assert run(["token", "create", "alice", "--data", str(data), "--json"]) == 0
    made = json.loads(capsys.readouterr().out)
    assert made["owner"] == "alice" and len(made["token"]) >= 40
    store = Store(f"sqlite:///{data / 'jobs.sqlite'}")
    try:
        assert store.owner(made["token"]) == "alice" and store.owner(made["token"] + "x") is None
    finally:
        store.close()
    assert made["token"].encode() not in (data / "jobs.sqlite").read_bytes()
    assert token_hash(made["token"]).encode() in (data / "jobs.sqlite").read_bytes()


def test_serve_refuses_what_it_cannot_do_in_one_line(tmp_path, capsys):
    assert run(["serve", "--backend", "ray", "--data", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == "efabric: --backend: the Ray backend is not built yet; use " \
                                              "--backend local"
    (tmp_path / "file").write_text("x")
    assert run(["serve", "--data", str(tmp_path / "file")]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
