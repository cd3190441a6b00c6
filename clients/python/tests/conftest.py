"""The real besd binary on a free port with a temporary database, one per test.

The binary is ``$BESD_BIN`` (``cargo test`` sets it to the one it built), else the debug build
of this repository.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Callable

import pytest

REPO = Path(__file__).resolve().parents[3]
STARTUP = 30.0


def besd_binary() -> Path:
    path = Path(os.environ.get("BESD_BIN") or REPO / "target" / "debug" / "besd")
    if not path.is_file():
        pytest.fail(f"no besd binary at {path}: run `cargo build` or set BESD_BIN")
    return path


class Server:
    def __init__(self, directory: Path, token: str | None, addr: str) -> None:
        self.token = token
        self.log = directory / "server.log"
        env = {k: v for k, v in os.environ.items() if not k.startswith("BESD_")}
        if token is not None:
            env["BESD_TOKEN"] = token
        with open(self.log, "wb") as log:
            self.process = subprocess.Popen(
                [
                    str(besd_binary()),
                    "serve",
                    "--addr",
                    addr,
                    "--db",
                    str(directory / "besd.db"),
                    "--log-format",
                    "json",
                ],
                stdout=subprocess.DEVNULL,
                stderr=log,
                env=env,
            )
        self.addr = self._wait_for_address()
        self.url = f"http://{self.addr}"

    def _wait_for_address(self) -> str:
        deadline = time.monotonic() + STARTUP
        while time.monotonic() < deadline:
            for line in self.log.read_text().splitlines():
                fields = json.loads(line).get("fields", {}) if line.startswith("{") else {}
                if fields.get("message") == "besd is serving":
                    return str(fields["addr"])
            if self.process.poll() is not None:
                raise RuntimeError(
                    f"besd serve exited with {self.process.returncode}:\n{self.log.read_text()}"
                )
            time.sleep(0.02)
        raise RuntimeError(f"besd serve did not start within {STARTUP} s:\n{self.log.read_text()}")

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


@pytest.fixture
def start_server(tmp_path: Path) -> Iterator[Callable[..., Server]]:
    """Starts servers that are stopped when the test ends: ``start_server(token=None,
    addr="127.0.0.1:0")``."""
    servers: list[Server] = []

    def start(token: str | None = None, addr: str = "127.0.0.1:0") -> Server:
        directory = tmp_path / f"server{len(servers)}"
        directory.mkdir()
        servers.append(Server(directory, token, addr))
        return servers[-1]

    yield start
    for server in servers:
        server.stop()


@pytest.fixture
def server(start_server: Callable[..., Server]) -> Server:
    return start_server()


@pytest.fixture(autouse=True)
def no_ambient_settings(monkeypatch: pytest.MonkeyPatch) -> None:
    """A test says which server and token it means; the caller's shell does not."""
    for name in ("BESD_SERVER", "BESD_TOKEN"):
        monkeypatch.delenv(name, raising=False)
