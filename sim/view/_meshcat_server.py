"""Meshcat's ZMQ-to-websocket bridge, bound to the loopback interface only.

``meshcat.servers.zmqserver`` binds its ZMQ socket to 127.0.0.1 but its web server to
every interface (tornado's ``listen(port)`` without an address). This module serves the
same viewer with both sockets on 127.0.0.1, and exits when the process that started it
is gone (so a killed notebook kernel leaves no server behind).

Run as ``python -m sim.view._meshcat_server --parent-pid PID``; it prints ``zmq_url=...`` and
``web_url=...`` on two lines, like meshcat's own server.
"""

from __future__ import annotations

import argparse
import os

import tornado.ioloop
import tornado.web
from meshcat.servers.zmqserver import (
    VIEWER_HTML,
    VIEWER_ROOT,
    StaticFileHandlerNoCache,
    WebSocketHandler,
    ZMQWebSocketBridge,
)

LOOPBACK = "127.0.0.1"


class _LoopbackApplication(tornado.web.Application):
    """A tornado application whose ``listen`` binds to 127.0.0.1 whatever it is given."""

    def listen(self, port: int, address: str | None = None, **kwargs):
        return super().listen(port, address=LOOPBACK, **kwargs)


class LoopbackBridge(ZMQWebSocketBridge):
    """meshcat's bridge with the web server on the loopback interface."""

    def make_app(self) -> tornado.web.Application:
        return _LoopbackApplication(
            [
                (
                    r"/static/(.*)",
                    StaticFileHandlerNoCache,
                    {"path": VIEWER_ROOT, "default_filename": VIEWER_HTML},
                ),
                (r"/", WebSocketHandler, {"bridge": self}),
            ]
        )


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--parent-pid", type=int, default=None, help="exit when this process is gone")
    args = p.parse_args(argv)
    bridge = LoopbackBridge(host=LOOPBACK)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    if args.parent_pid is not None:
        parent = args.parent_pid

        def check_parent() -> None:
            if not _alive(parent):
                bridge.ioloop.stop()

        tornado.ioloop.PeriodicCallback(check_parent, 1000).start()
    bridge.run()


if __name__ == "__main__":
    main()
