"""A meshcat server on localhost, started for a session and stopped with it.

:class:`ViewerServer` runs :mod:`redres.viewer.bridge` as a subprocess, connects a
``meshcat.Visualizer`` to it, and kills the subprocess when the session ends (its ports
close with it), whether the session ends normally, by an error or by Ctrl-C.
"""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
import time

import meshcat

from ..exceptions import ViewerError

START_TIMEOUT = 30.0  # [s] for the server to print its URLs


class _Command:
    """A viewer command that meshcat-python has no class for (its JavaScript viewer has)."""

    def __init__(self, kind: str, name: str, **fields):
        self.kind, self.name, self.fields = kind, name, fields

    def lower(self) -> dict:
        return {"type": self.kind, "path": self.name, "name": self.name, **self.fields}


class ViewerServer:
    """A meshcat server on 127.0.0.1 for the length of a ``with`` block.

    Attributes:
        visualizer: The ``meshcat.Visualizer`` connected to it.
        web_url: Where a browser sees the scene. ``zmq_url``: where clients send commands.
    """

    def __init__(self):
        self._process: subprocess.Popen | None = None
        self.visualizer: meshcat.Visualizer | None = None
        self.web_url = self.zmq_url = ""

    def start(self) -> ViewerServer:
        """Start the server and connect to it.

        Raises:
            ViewerError: The server did not start (its error output is quoted).
        """
        self._process = subprocess.Popen([sys.executable, "-u", "-m", "redres.viewer.bridge"],
                                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                                         start_new_session=True)
        try:
            self.zmq_url = self._read_url("zmq_url=")
            self.web_url = self._read_url("web_url=")
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL; the caller decides
                self.visualizer = meshcat.Visualizer(zmq_url=self.zmq_url)
        except BaseException:
            self.stop()
            raise
        return self

    def _read_url(self, prefix: str) -> str:
        process = self._process
        assert process is not None and process.stdout is not None and process.stderr is not None  # started
        deadline = time.monotonic() + START_TIMEOUT
        while time.monotonic() < deadline:
            line = process.stdout.readline().decode("utf-8", "replace").strip()
            if line.startswith(prefix):
                return line[len(prefix):]
            if not line and process.poll() is not None:
                error = process.stderr.read().decode("utf-8", "replace").strip().splitlines()
                raise ViewerError(f"the meshcat server exited with status {process.returncode}"
                                  + (f": {error[-1]}" if error else ""))
        raise ViewerError(f"the meshcat server printed no {prefix.rstrip('=')} within {START_TIMEOUT:g} s")

    def stop(self) -> None:
        """Kill the server and wait for it (idempotent)."""
        if self.visualizer is not None:
            self.visualizer.window.zmq_socket.close(linger=0)
            self.visualizer = None
        if self._process is not None:
            self._process.kill()
            self._process.wait()
            for stream in (self._process.stdout, self._process.stderr):
                if stream is not None:
                    stream.close()
            self._process = None

    def _started(self):
        if self.visualizer is None:
            raise ViewerError("the viewer server is not started (use it in a 'with' block or call start())")
        return self.visualizer

    def send(self, kind: str, name: str, **fields) -> None:
        """Send a viewer command by its JavaScript name (e.g. ``set_control``) and fields."""
        self._started().window.send(_Command(kind, name, **fields))

    def control_events(self) -> dict[str, float]:
        """The sliders moved in a browser since the last call: name -> value."""
        socket = self._started().window.zmq_socket
        socket.send(b"control_events")
        return json.loads(socket.recv().decode("utf-8"))

    def __enter__(self) -> ViewerServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
