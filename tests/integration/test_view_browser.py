"""The 3-D replay in a real browser (headless Chromium over the DevTools pipe).

report.html's embedded replay opens from file:// with the network off, draws the cell, scrubs and jumps to
a check's marker; `cell view DIR` serves the same on 127.0.0.1 only, refuses paths outside its client,
scrubs and jumps, and stops cleanly on Ctrl-C; `cell view --scene` shows a cell with no run.

Set CELL_DOCS_SCREENSHOTS=1 to refresh docs/view.png and docs/report_replay.png from these tests.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cell.cli import app
from cell.viz import replay, report
from tests.integration.cdp import CHROMIUM, Browser, png_pixels
from tests.integration.test_report import TINY

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed at /usr/bin/chromium"),
]

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("view")
    (root / "tiny.toml").write_text(TINY)
    out = root / "out"
    # The report test's tiny bowl (three hoop courses laid as planned, `drop_tows = false`): the machine
    # checks pass, the process checks do not, so the run exits 1 with everything written. With the tow
    # planner's default (drop where over the steering limit) a 45 mm bowl lays no tow and is refused (2).
    assert app.main(["run", str(root / "tiny.toml"), "--out", str(out)]) == 1
    assert json.loads((out / "summary.json").read_text())["mechanical_valid"]
    return out


@pytest.fixture(scope="module")
def rep(run_dir: Path) -> replay.Replay:
    return replay.build(run_dir, report.load(run_dir))


def _save(name: str, b: Browser) -> None:
    """Write a screenshot of the page to docs/NAME when CELL_DOCS_SCREENSHOTS is set."""
    if os.environ.get("CELL_DOCS_SCREENSHOTS"):
        (DOCS / name).write_bytes(b.screenshot())


def _not_blank(png: bytes) -> bool:
    """More than a flat background: several distinct colours over a good share of the pixels."""
    px = png_pixels(png).reshape(-1, 3).astype(int)
    background = np.median(px, axis=0)
    return bool(np.mean(np.abs(px - background).sum(axis=1) > 30) > 0.02 and len(np.unique(px, axis=0)) > 50)


def _drawn(b: Browser, timeout: float = 15.0) -> bytes:
    """A screenshot once the scene's meshes, which arrive over the websocket, are drawn (or the last one)."""
    deadline = time.monotonic() + timeout
    while True:
        png = b.screenshot()
        if _not_blank(png) or time.monotonic() > deadline:
            return png
        time.sleep(0.3)


def _differs(a: bytes, b: bytes) -> bool:
    return bool(np.mean(np.abs(png_pixels(a).astype(int) - png_pixels(b).astype(int)).sum(axis=2) > 10) > 0.001)


def test_report_replay_works_offline_from_file(run_dir: Path, rep: replay.Replay, tmp_path: Path) -> None:
    url = (run_dir / report.REPORT).as_uri()
    with Browser(tmp_path / "profile", offline=True) as b:
        b.open(url)
        b.wait_for("document.getElementById('replay').dataset.ready === '1'")
        b.eval("document.getElementById('replay').scrollIntoView()")
        rect = json.loads(
            b.eval(
                "(() => { const r = document.querySelector('#replay canvas').getBoundingClientRect();"
                " return JSON.stringify({x: r.x + scrollX, y: r.y + scrollY, width: r.width, height: r.height}); })()"
            )
        )
        clip = {k: rect[k] for k in ("x", "y", "width", "height")}
        first = b.screenshot(clip)
        t0 = b.eval("document.getElementById('replay-time').textContent")
        # Scrub to the middle (the run starts and ends at home): the time label and the frame change.
        b.eval(
            "(() => { const s = document.getElementById('replay-scrub'); s.value = Math.floor(s.max / 2);"
            " s.dispatchEvent(new Event('input')); })()"
        )
        t1 = b.eval("document.getElementById('replay-time').textContent")
        last = b.screenshot(clip)
        # A marker on the timeline jumps to its time.
        marker = json.loads(
            b.eval("JSON.stringify(JSON.parse(document.getElementById('replay-data').textContent).markers[0])")
        )
        b.eval("document.querySelector('#replay-ticks .replay-marker').click()")
        t2 = b.eval("document.getElementById('replay-time').textContent")
        # Play runs the clock on from there; pressing again pauses it.
        b.eval("document.getElementById('replay-play').click()")
        b.wait_for(f"document.getElementById('replay-time').textContent !== {json.dumps(t2)}", timeout=10)
        b.eval("document.getElementById('replay-play').click()")
        paused = b.eval("document.getElementById('replay-play').textContent")
        _save("report_replay.png", b)
        errors, requests = b.errors(), b.requests()
    assert not errors, errors
    assert all(u.startswith(("file:", "data:")) for u in requests), requests
    assert _not_blank(first)
    # The label shows the frame's time to 10 ms, rounded from the float32 time the page holds.
    assert t0 == f"t = {rep.t[0]:.2f} s" and t1.startswith("t = ") and t1.endswith(" s")
    assert abs(float(t1.split()[2]) - rep.t[(len(rep.t) - 1) // 2]) <= 0.005 + 1e-5
    assert _differs(first, last), "scrubbing did not change the rendered frame"
    assert paused == "play"
    assert t2 == f"t = {marker['t']:.2f} s" and rep.t[marker["frame"]] == pytest.approx(marker["t"])


def _start_view(*args: str) -> tuple[subprocess.Popen, str]:
    """`cell view ARGS --port 0` in a subprocess; returns it and its printed URL."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "cell.cli", "view", *args, "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    deadline = time.monotonic() + 60
    out = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        out.append(line)
        m = re.search(r"at (http://\S+/) \(Ctrl-C", line)
        if m:
            return proc, m.group(1)
    proc.kill()
    raise AssertionError("cell view printed no URL:\n" + "".join(out))


def _get(host: str, port: int, path: str) -> str:
    """The status line of a raw GET (no client-side path normalisation)."""
    with socket.create_connection((host, port), timeout=10) as s:
        s.sendall(f"GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n".encode())
        return s.recv(4096).decode("latin-1").split("\r\n", 1)[0]


def _other_addresses() -> list[str]:
    """This machine's outward IPv4 address, if it has one besides loopback (a UDP connect sends nothing)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.1", 9))  # TEST-NET-1: only picks the route's source address
        except OSError:
            return []
        addr = s.getsockname()[0]
    return [] if addr.startswith("127.") or addr == "0.0.0.0" else [addr]


def _panel_time(b: Browser) -> str:
    return re.search(r"t = [0-9.]+ s", b.eval("document.body.innerText")).group(0)


def test_cell_view_serves_the_replay_on_localhost(run_dir: Path, rep: replay.Replay, tmp_path: Path) -> None:
    proc, url = _start_view(str(run_dir))
    try:
        host, port = re.match(r"http://([^:/]+):(\d+)/", url).groups()
        assert host == "127.0.0.1"
        # Only viser's client is served: not the results folder's files, nothing outside it.
        for path in (
            "/summary.json",
            "/log.npz",
            "/../../../../etc/passwd",
            "/%2e%2e/%2e%2e/etc/passwd",
            "/..%2f..%2fetc/passwd",
        ):
            assert " 200 " not in _get(host, int(port), path), path
        assert " 200 " in _get(host, int(port), "/")
        # Bound to the loopback interface only: the machine's other addresses refuse the connection.
        for addr in _other_addresses():
            with pytest.raises(OSError):
                socket.create_connection((addr, int(port)), timeout=2).close()
        with Browser(tmp_path / "profile", width=960, height=640) as b:
            b.open(url)
            b.wait_for("document.body.innerText.includes('t = 0.00 s') && !!document.querySelector('canvas')")
            first = _drawn(b)
            # Scrub with the keyboard: End moves the slider to the last frame.
            b.eval("document.querySelector('[role=slider]').focus()")
            for kind in ("keyDown", "keyUp"):
                b.send(
                    "Input.dispatchKeyEvent", {"type": kind, "key": "End", "code": "End", "windowsVirtualKeyCode": 35}
                )
            b.wait_for(f"document.body.innerText.includes('t = {rep.t[-1]:.2f} s')")
            time.sleep(0.5)
            last = b.screenshot()
            m = rep.markers[0]
            b.eval(
                "Array.from(document.querySelectorAll('button'))"
                f".find(e => e.innerText.startsWith({json.dumps(m.label)})).click()"
            )
            b.wait_for(f"document.body.innerText.includes('t = {rep.t[m.frame]:.2f} s')")
            jumped = _panel_time(b)
            play = "Array.from(document.querySelectorAll('button')).find(e => e.innerText === 'play / pause').click()"
            b.eval(play)
            b.wait_for(f"!document.body.innerText.includes({json.dumps(jumped)})", timeout=10)
            b.eval(play)
            if os.environ.get("CELL_DOCS_SCREENSHOTS"):
                # Dismiss viser's "software WebGL" notice for the picture, let the jump's poses arrive.
                b.eval("document.querySelectorAll('.mantine-Notification-closeButton').forEach(e => e.click())")
                time.sleep(1.0)
            _save("view.png", b)
            errors = b.errors()
        assert not errors, errors
        assert _not_blank(first)
        assert _differs(first, last), "scrubbing did not change the rendered frame"
        assert jumped == f"t = {rep.t[m.frame]:.2f} s"
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            rc = proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
    tail = proc.stdout.read()
    assert rc == 0 and "stopped" in tail and "Traceback" not in tail, tail


def test_cell_view_scene_shows_a_cell_without_a_run(tmp_path: Path) -> None:
    proc, url = _start_view("--scene", "bowl")
    try:
        with Browser(tmp_path / "profile", width=480, height=360) as b:
            b.open(url)
            b.wait_for("document.body.innerText.includes('arm1') && !!document.querySelector('canvas')")
            shot = _drawn(b)
            errors = b.errors()
        assert not errors, errors
        assert _not_blank(shot)
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0


def test_the_replay_shows_the_force_the_roller_segments_sensed(run_dir: Path, rep: replay.Replay) -> None:
    # The side panel's compaction force is the sum of the segments' touch sensors at the frame's log row.
    with np.load(run_dir / "log.npz") as z:
        total = z["segment_force_n"].sum(axis=1)
    assert rep.force is not None
    np.testing.assert_allclose(rep.force, total[rep.rows], rtol=1e-6)
    assert rep.force[rep.layup].max() > 0.0 and rep.force[0] == 0.0  # pressed while laying, not at home
