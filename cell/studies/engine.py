"""The study engine: Ray, embedded on this machine's cores by default, or a cluster's.

`Engine` starts (or joins) Ray and maps a function over items as Ray tasks, one item a task, at most
`workers` in flight, yielding each result as it finishes. Ray is an optional dependency (the ``study``
extra): it is imported only when an engine starts, and its absence is one line that says how to install it.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import socket
from collections.abc import Callable, Iterator, Sequence
from types import TracebackType
from typing import Any
from urllib.parse import urlsplit

from cell.errors import CellError

#: What to install when Ray is missing.
INSTALL = 'pip install "afp-cell[study]" (Ray, Optuna and tomli-w)'
#: How long a cluster's address may take to accept a connection, and then to answer it [s].
CONNECT_TIMEOUT_S = 5.0


class EngineError(CellError):
    """The engine cannot start: Ray is missing, or the cluster's address does not answer."""


def _ray() -> Any:
    try:
        import ray  # noqa: PLC0415 (a heavy optional dependency, imported when an engine starts)
    except ImportError:
        raise EngineError(f"cell study needs Ray: {INSTALL}") from None
    return ray


def _host_port(address: str) -> tuple[str, int]:
    """(host, port) of ``ray://HOST:PORT`` or ``HOST:PORT``.

    Raises:
        EngineError: Not of that form.
    """
    parts = urlsplit(address if "://" in address else f"ray://{address}")
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme != "ray" or not parts.hostname or port is None:
        raise EngineError(
            f"--address = {address!r} is not allowed; expected ray://HOST:PORT (a cluster's Ray client server) "
            "or HOST:PORT (its head node)"
        )
    return parts.hostname, port


#: The client's HTTP/2 connection preface and an empty SETTINGS frame (RFC 9113 §3.4 and §6.5).
_H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])
#: SETTINGS, the frame type a server's preface starts with (RFC 9113 §3.4).
_H2_SETTINGS = 4


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Raise one line unless a gRPC server answers at `address` within `timeout` [s] per step.

    Ray's head (its GCS) and its client server both speak gRPC, that is HTTP/2: the address must accept a
    TCP connection, and answer the client's HTTP/2 preface with a server preface (a SETTINGS frame). Ray
    itself, pointed at anything else (a closed port, or a service that accepts connections but is not
    Ray), retries for minutes; this check bounds the wait to 2 × `timeout`.

    Raises:
        EngineError: The address is malformed, nothing answers there, or what answers is not gRPC.
    """
    host, port = _host_port(address)
    hint = "start one with `ray start --head` there, or leave --address and RAY_ADDRESS unset to run on this machine"
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except OSError as exc:
        why = f"no answer in {timeout:g} s" if isinstance(exc, TimeoutError) else exc.strerror or type(exc).__name__
        raise EngineError(f"--address = {address!r}: no Ray cluster answers at {host}:{port} ({why}); {hint}") from None
    with sock:
        try:
            sock.settimeout(timeout)
            sock.sendall(_H2_PREFACE)
            head = _read(sock, 9)  # a frame header: length (3), type (1), flags (1), stream (4)
            what = "it does not speak gRPC" if head else "it closed the connection"
        except TimeoutError:
            head, what = b"", f"no gRPC answer in {timeout:g} s"
        except OSError as exc:
            head, what = b"", exc.strerror or type(exc).__name__
    if len(head) < 9 or head[3] != _H2_SETTINGS or any(head[5:9]):
        raise EngineError(
            f"--address = {address!r}: {host}:{port} accepts connections but is not a Ray cluster ({what}); {hint}"
        )


def _read(sock: socket.socket, n: int) -> bytes:
    """Up to `n` bytes, fewer only if the peer closes the connection."""
    out = b""
    while len(out) < n:
        chunk = sock.recv(n - len(out))
        if not chunk:
            break
        out += chunk
    return out


class Engine:
    """Ray, started embedded on this machine (the default) or joined on a cluster.

    Args:
        address: ``ray://HOST:PORT`` or ``HOST:PORT`` of a cluster; None reads ``RAY_ADDRESS``, and without
            it Ray starts here, quietly, with no dashboard.
        workers: Tasks in flight at once (and the local instance's CPUs); None: this machine's cores, or
            the cluster's CPUs.
    """

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        self.address = address or os.environ.get("RAY_ADDRESS") or None
        self.workers = workers
        self._started = False

    def __enter__(self) -> Engine:
        if self.address is not None:
            check_reachable(self.address)  # at once: a wrong address is one line before any work
        return self

    def start(self) -> None:
        """Start or join Ray (`map` does it when it first has work: a study with nothing to compute never
        starts it). Idempotent.

        Raises:
            EngineError: Ray is missing, the address does not answer, or Ray fails to start.
        """
        ray = _ray()
        if ray.is_initialized():  # this engine, or a caller (a test module, a notebook), already runs Ray
            return
        quiet = {"logging_level": logging.ERROR, "log_to_driver": False}
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        # Ray's raylet runs its workers at nice 15 by default: on a busy machine a study's evaluations would
        # then get a fraction of the CPU a `cell run` gets. They run at the caller's priority instead.
        os.environ.setdefault("RAY_worker_niceness", "0")
        try:
            if self.address is None:
                ray.init(num_cpus=self.workers or os.cpu_count() or 1, include_dashboard=False, **quiet)
            else:
                check_reachable(self.address)
                if self.address.startswith("ray://") and importlib.util.find_spec("grpc") is None:
                    raise EngineError(
                        f'--address {self.address}: a ray:// address needs Ray\'s client: pip install "ray[client]"'
                    )
                ray.init(address=self.address, **quiet)
        except CellError:
            raise
        except Exception as exc:  # Ray's own errors are many kinds; each is one line here
            raise EngineError(f"Ray did not start ({type(exc).__name__}: {' '.join(str(exc).split())[:300]})") from None
        self._started = True

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if self._started:
            _ray().shutdown()
            self._started = False

    @property
    def slots(self) -> int:
        """Tasks kept in flight: `workers`, or the CPUs Ray offers."""
        if self.workers:
            return self.workers
        return max(1, int(_ray().cluster_resources().get("CPU", 1)))

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any, BaseException | None]]:
        """Run ``fn(item)`` for every item as a Ray task (1 CPU each), as they finish.

        Yields:
            (index into `items`, the result or None, None or the task's failure: a Ray error, a worker
            that died, an exception `fn` raised).
        """
        if not items:
            return
        self.start()
        ray = _ray()
        remote = ray.remote(num_cpus=1, max_retries=0)(fn)
        pending: dict[Any, int] = {}
        queue = list(range(len(items)))[::-1]
        slots = self.slots
        while queue or pending:
            while queue and len(pending) < slots:
                i = queue.pop()
                pending[remote.remote(items[i])] = i
            done, _ = ray.wait(list(pending), num_returns=1)
            ref = done[0]
            i = pending.pop(ref)
            try:
                value, error = ray.get(ref), None
            except Exception as exc:  # ray.exceptions.RayError and a task's own exception alike
                value, error = None, exc
            yield i, value, error
