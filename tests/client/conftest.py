"""A real server for the client: uvicorn in a thread on a free loopback port, one worker process,
over a temporary data folder, with a token of the owner "alice"."""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
import uvicorn

from efabric.server.app import create_app
from efabric.server.settings import ServerConfig

SKIRT = '[simulation]\nduration = 0.5\n[garment]\nbundled = "skirt"\nspacing = 0.1\n'


@dataclass(frozen=True)
class LiveServer:
    url: str
    token: str
    app: object

    def token_for(self, owner: str) -> str:
        return self.app.state.store.create_token(owner)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def live_server(tmp_path_factory):
    app = create_app(ServerConfig(data=tmp_path_factory.mktemp("server") / "data"))
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        assert thread.is_alive() and time.monotonic() < deadline, "the server did not start"
        time.sleep(0.05)
    host, port = sock.getsockname()
    yield LiveServer(f"http://{host}:{port}", app.state.store.create_token("alice"), app)
    server.should_exit = True
    thread.join(60)
    sock.close()


@pytest.fixture
def skirt_scene(tmp_path: Path) -> Path:
    """The bundled skirt, coarse and short (16 frames)."""
    path = tmp_path / "skirt.toml"
    path.write_text(SKIRT)
    return path


@pytest.fixture(autouse=True)
def _no_service_environment(monkeypatch):
    """The commands' EFABRIC_SERVER and EFABRIC_TOKEN of whoever runs the tests do not count."""
    monkeypatch.delenv("EFABRIC_SERVER", raising=False)
    monkeypatch.delenv("EFABRIC_TOKEN", raising=False)
