"""The meshcat server program that ``redres view`` runs: meshcat's bridge, on localhost only,
and carrying slider events back.

meshcat-python's own server listens on every interface and drops what the browser sends
(except captured images); its JavaScript viewer can draw sliders (``set_control``), whose
callback is JavaScript run in the page. This program (run as
``python -m redres.viewer.bridge``) subclasses meshcat's ``ZMQWebSocketBridge`` so that

* its web server listens on 127.0.0.1 only (its ZeroMQ socket already does);
* the ``set_control``, ``set_control_value`` and ``delete_control`` commands are forwarded
  to the browsers (and replayed to a browser that connects later);
* a browser's ``{"type": "control", "name", "value"}`` message is kept, and the ZeroMQ
  request ``control_events`` answers the values changed since the last request (JSON).

It prints ``zmq_url=...`` and ``web_url=...`` on two lines, like meshcat's server, and
ends by itself once the process that started it is gone (its parent changes), so that no
server outlives its command even if that command is killed.
"""

from __future__ import annotations

import json
import os

import tornado.ioloop
import tornado.web
from meshcat.servers import zmqserver

ORPHAN_CHECK = 1.0  # [s] between two looks at whether the parent process is still there
CONTROL_COMMANDS = ("set_control", "set_control_value", "delete_control")
LOCALHOST = "127.0.0.1"


class _LocalApplication(tornado.web.Application):
    """A tornado application that listens on localhost only, whatever address it is given."""

    def listen(self, port, address=None, **kwargs):
        return super().listen(port, address=LOCALHOST, **kwargs)


class _WebSocketHandler(zmqserver.WebSocketHandler):
    def open(self):
        super().open()
        for command in self.bridge.controls.values():
            self.write_message(command, binary=True)

    def on_message(self, message):
        try:
            event = json.loads(message)
        except (TypeError, ValueError):
            return  # not a message of ours, nor meshcat's: ignore it
        if isinstance(event, dict) and event.get("type") == "control":
            self.bridge.events[str(event.get("name"))] = event.get("value")
        else:
            super().on_message(message)


class LocalBridge(zmqserver.ZMQWebSocketBridge):
    """meshcat's bridge on localhost, with sliders whose values come back over ZeroMQ."""

    def __init__(self):
        self.controls: dict[str, bytes] = {}  # slider name -> its last set_control command
        self.events: dict[str, object] = {}  # slider name -> value moved to, since the last poll
        super().__init__(host=LOCALHOST)

    def make_app(self):
        return _LocalApplication([
            (r"/static/(.*)", zmqserver.StaticFileHandlerNoCache,
             {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML}),
            (r"/", _WebSocketHandler, {"bridge": self}),
        ])

    def handle_zmq(self, frames):
        command = frames[0].decode("utf-8")
        if command in CONTROL_COMMANDS and len(frames) == 3:
            name = frames[1].decode("utf-8")
            if command == "delete_control":
                self.controls.pop(name, None)
            elif command == "set_control":
                self.controls[name] = frames[2]
            self.forward_to_websockets(frames)
            self.zmq_socket.send(b"ok")
        elif command == "control_events":
            events, self.events = self.events, {}
            self.zmq_socket.send(json.dumps(events).encode("utf-8"))
        else:
            super().handle_zmq(frames)


def main() -> None:
    """Run the bridge until killed or orphaned."""
    parent = os.getppid()
    bridge = LocalBridge()
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)

    def stop_if_orphaned():
        if os.getppid() != parent:
            bridge.ioloop.stop()

    tornado.ioloop.PeriodicCallback(stop_if_orphaned, ORPHAN_CHECK * 1000).start()
    bridge.run()


if __name__ == "__main__":
    main()
