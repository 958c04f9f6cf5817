"""``redres view``: bad input is one line before any server starts; no port stays open after."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import umsgpack
from tornado.websocket import websocket_connect

import redres
from redres.cli import main
from redres.viewer import server as viewer_server


def _fake_plan(path, robot: str, variant: str | None, nq: int = 12):
    n = 3
    meta = {"robot": robot, "dt": 0.002} | ({"variant": variant} if variant else {})
    redres.Plan(t=np.arange(n) * 0.002, pose=np.zeros((n, 3)), zeta_ref=np.zeros((n, 3)), zeta=np.zeros((n, 3)),
                zeta_vel=np.zeros((n, 3)), zeta_acc=np.zeros((n, 3)), jerk=np.zeros((n - 1, 3)),
                actuated=np.zeros((n, 6)), actuated_names=["a"] * 6, q=np.zeros((n, nq)), q_names=["j"] * nq, type2=np.ones(n),
                det_a=np.ones(n), meta=meta).save(path)
    return path


@pytest.fixture()
def no_server(monkeypatch):
    def refuse(self):
        raise AssertionError("a server was started")
    monkeypatch.setattr(viewer_server.ViewerServer, "start", refuse)


@pytest.mark.parametrize("case", ["missing", "not a zip", "other robot", "other variant", "bad speed"])
def test_bad_input_is_one_line_before_any_server(tmp_path, capsys, no_server, case):
    argv = ["view", "3prrr"]
    if case == "missing":
        argv += ["--plan", str(tmp_path / "none.npz")]
    elif case == "not a zip":
        (tmp_path / "bad.npz").write_text("not a plan")
        argv += ["--plan", str(tmp_path / "bad.npz")]
    elif case == "other robot":
        argv += ["--plan", str(_fake_plan(tmp_path / "five.npz", "five_bar", None, nq=4))]
    elif case == "other variant":
        argv += ["--variant", "3PRRR", "--plan", str(_fake_plan(tmp_path / "rrr.npz", "3prrr", "3RRR"))]
    else:
        argv += ["--speed", "-1"]
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("redres: error: "), captured.err
    assert "Traceback" not in captured.err and captured.out == ""
    if case in ("other robot", "other variant"):
        assert "not of the robot viewed" in lines[0]


def _port(url: str) -> int:
    return int(url.split("://", 1)[1].split("/", 1)[0].rsplit(":", 1)[1])


def _listening(port: int) -> bool:
    with socket.socket() as probe:
        return probe.connect_ex(("127.0.0.1", port)) == 0


def _closed_soon(port: int, within: float = 5.0) -> bool:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        if not _listening(port):
            return True
        time.sleep(0.1)
    return False


def _start(argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "redres.cli", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))


def _line_starting(process: subprocess.Popen, prefix: str) -> str:
    for line in process.stdout:
        if line.startswith(prefix):
            return line.strip()
    raise AssertionError(f"the command ended without printing {prefix!r}: {process.stderr.read()}")


@pytest.mark.slow  # runs the command (loads the robot)
def test_html_page_written_and_no_port_left(tmp_path):
    page = tmp_path / "five_bar.html"
    process = _start(["view", "five_bar", "--html", str(page)])
    port = _port(_line_starting(process, "meshcat: "))
    out, err = process.communicate(timeout=120)
    assert process.returncode == 0, err
    assert "MeshCat.Viewer" in page.read_text() and not list(tmp_path.glob(".*.tmp"))
    assert not _listening(port)


async def _browse(port: int, event: dict) -> list[dict]:
    """Act as a browser: connect, move a slider, collect what the server sends until the status line."""
    connection = await websocket_connect(f"ws://127.0.0.1:{port}/")
    received = []
    sent = False
    while True:
        message = await asyncio.wait_for(connection.read_message(), timeout=60)
        command = umsgpack.unpackb(message)
        received.append(command)
        if command.get("type") == "set_control" and command.get("name") == "status":
            if sent:
                connection.close()
                return received
            connection.write_message(json.dumps(event))  # what the slider's callback sends
            sent = True


@pytest.mark.slow  # starts the command and moves a slider through the server
def test_live_view_follows_a_slider_and_stops_on_ctrl_c():
    process = _start(["view", "five_bar"])
    try:
        port = _port(_line_starting(process, "meshcat: "))
        robot = redres.load("five_bar")
        target = float(robot.pose(robot.q_home)[0]) + 0.01
        received = asyncio.run(_browse(port, {"type": "control", "name": "task x", "value": target}))
        statuses = [c["value"] for c in received if c.get("name") == "status"]
        assert statuses[-1].startswith("1/cond(A) = ") and len(statuses) >= 2
        last_status = max(k for k, c in enumerate(received) if c.get("name") == "status")
        first_status = min(k for k, c in enumerate(received) if c.get("name") == "status")
        assert any(c.get("type") == "set_transform" for c in received[first_status + 1:last_status])  # redrawn
        process.send_signal(signal.SIGINT)
        process.wait(timeout=30)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == 130
    assert "interrupted" in process.stderr.read() and not _listening(port)


@pytest.mark.slow  # runs the command (loads the robot)
def test_server_ends_when_its_command_is_killed():
    process = _start(["view", "five_bar"])
    try:
        port = _port(_line_starting(process, "meshcat: "))
        _line_starting(process, "waiting for a browser")
        assert _listening(port)
    finally:
        process.kill()  # SIGKILL: no clean-up runs in the command
        process.wait()
    assert _closed_soon(port)
