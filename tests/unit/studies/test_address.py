"""`cell study --address` where no Ray cluster answers: one line, exit 2, nothing written, in bounded time."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator

import pytest

from cell.cli import main
from cell.studies import engine

#: The check's timeout in these tests [s]; the bound on the whole refusal is twice it plus the CLI's start.
TIMEOUT_S = 0.5


@pytest.fixture(autouse=True)
def short_timeout(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(engine.check_reachable, "__defaults__", (TIMEOUT_S,))
    monkeypatch.delenv("RAY_ADDRESS", raising=False)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def listener(request: pytest.FixtureRequest) -> Iterator[int]:
    """A plain TCP listener on localhost: it accepts, then stays silent, or answers as an HTTP/1.1 server."""
    reply: bytes = getattr(request, "param", b"")
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    held: list[socket.socket] = []
    stop = threading.Event()

    def serve() -> None:
        srv.settimeout(0.1)
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                continue
            held.append(conn)
            if reply:
                conn.recv(1024)
                conn.sendall(reply)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield srv.getsockname()[1]
    stop.set()
    thread.join()
    for conn in held:
        conn.close()
    srv.close()


def _refused(tmp_path, capsys, address: str) -> tuple[str, float]:
    out = tmp_path / "out"
    t0 = time.perf_counter()
    code = main(["study", "smoke", "--out", str(out), "--address", address])
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("cell: error:") and "\n" not in err and address in err
    assert not out.exists()
    return err, elapsed


def test_closed_port(tmp_path, capsys):
    err, elapsed = _refused(tmp_path, capsys, f"127.0.0.1:{_closed_port()}")
    assert "no Ray cluster answers" in err
    assert elapsed < 2 * TIMEOUT_S + 5.0


def test_silent_tcp_listener(tmp_path, capsys, listener):
    err, elapsed = _refused(tmp_path, capsys, f"127.0.0.1:{listener}")
    assert "is not a Ray cluster" in err and "no gRPC answer" in err
    assert elapsed < 2 * TIMEOUT_S + 5.0


@pytest.mark.parametrize("listener", [b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n"], indirect=True)
def test_http_service(tmp_path, capsys, listener):
    err, _ = _refused(tmp_path, capsys, f"ray://127.0.0.1:{listener}")
    assert "does not speak gRPC" in err


def test_a_grpc_server_preface_passes():
    """The check accepts what gRPC servers (Ray's head and client server) send first: a SETTINGS frame."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)

    def serve() -> None:
        conn, _ = srv.accept()
        with conn:
            conn.sendall(bytes([0, 0, 6, 4, 0, 0, 0, 0, 0, 0, 3, 0, 0, 0, 100]))  # SETTINGS, max streams 100
            conn.recv(1024)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    engine.check_reachable(f"127.0.0.1:{srv.getsockname()[1]}")
    thread.join()
    srv.close()
