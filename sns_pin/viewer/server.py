"""A meshcat server that listens on 127.0.0.1 unless told otherwise.

meshcat's own ``meshcat-server`` binds its web server to every network
interface. This one subclasses meshcat's ``ZMQWebSocketBridge`` so that both
its ZeroMQ socket and its HTTP/WebSocket server bind to ``host`` only
(default ``127.0.0.1``), and runs it in a subprocess, as meshcat does.

    python -m sns_pin.viewer.server [--host 127.0.0.1] [--port 7000]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time

from meshcat.servers.zmqserver import ZMQWebSocketBridge

from sns_pin.exceptions import ViewerError

LOCALHOST = "127.0.0.1"


class LocalBridge(ZMQWebSocketBridge):
    """meshcat's bridge with the HTTP server bound to ``self.host`` only."""

    def make_app(self):
        app = super().make_app()
        listen = app.listen

        def listen_on_host(port, **kwargs):
            return listen(port, address=self.host, **kwargs)

        app.listen = listen_on_host
        return app


class ViewerServer:
    """A local meshcat server in a subprocess; a context manager.

    Args:
        host: Interface to listen on. Anything but ``127.0.0.1`` exposes the
            viewer to the network: pass it explicitly (``"0.0.0.0"`` = all).
        port: HTTP port, or ``None`` for the first free one from 7000.
        timeout: How long to wait for the server to print its URLs, in s.

    Attributes:
        zmq_url: Where meshcat clients connect (``tcp://host:port``).
        web_url: What to open in a browser.

    Raises:
        ViewerError: The server did not start (the port is taken, say).

    The server ends with this object's :meth:`close`, or with this process
    however it ends (it watches its stdin, a pipe from this process).
    """

    def __init__(self, host: str = LOCALHOST, port: int | None = None, timeout: float = 20.0) -> None:
        command = [sys.executable, "-m", "sns_pin.viewer.server", "--host", host]
        if port is not None:
            command += ["--port", str(port)]
        # The child watches its stdin: when this process ends, however it ends, the pipe closes and so does the server.
        self.process = subprocess.Popen(
            command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.zmq_url = self.web_url = None
        # One thread reads what the server prints, so that a silent server cannot block this one past the
        # timeout, and its pipe never fills up: lines go to `printed` until the URLs are known, then nowhere.
        printed: queue.Queue[str | None] = queue.Queue()
        self._started = threading.Event()

        def read() -> None:
            for line in iter(self.process.stdout.readline, ""):
                if not self._started.is_set():
                    printed.put(line)
            printed.put(None)

        self._drain = threading.Thread(target=read, daemon=True)
        self._drain.start()
        deadline = time.monotonic() + timeout
        lines = []
        while self.zmq_url is None or self.web_url is None:
            try:
                line = printed.get(timeout=max(deadline - time.monotonic(), 0.0))
            except queue.Empty:
                lines.append(f"no URLs within {timeout:g} s")
                break
            if line is None:
                break
            lines.append(line)
            if match := re.match(r"zmq_url=(\S+)", line):
                self.zmq_url = match.group(1)
            if match := re.match(r"web_url=(\S+)", line):
                self.web_url = match.group(1)
        self._started.set()
        if self.zmq_url is None or self.web_url is None:
            self.close()
            output = "".join(lines)
            if "Address already in use" in output:
                raise ViewerError(
                    f"port {port} on {host} is taken (expected a free port: another --port, or none for the first free)"
                )
            last = output.strip().splitlines()[-1] if output.strip() else "no output"
            raise ViewerError(f"the meshcat server did not start: {last}")

    @property
    def pid(self) -> int:
        return self.process.pid

    def close(self) -> None:
        if self.process.stdin is not None and not self.process.stdin.closed:
            with contextlib.suppress(OSError):
                self.process.stdin.close()
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if getattr(self, "_drain", None) is not None:
            self._drain.join(timeout=5)
        self.process.stdout.close()

    def __enter__(self) -> ViewerServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="meshcat server bound to one interface (default 127.0.0.1)")
    parser.add_argument("--host", default=LOCALHOST)
    parser.add_argument("--port", type=int, default=None)
    args = parser.parse_args(argv)
    # Ctrl-C in a terminal reaches the whole process group: the command that started this server
    # decides when it ends (it closes our stdin), so that it can finish what it was drawing.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    bridge = LocalBridge(host=args.host, port=args.port)
    threading.Thread(target=_end_with_parent, daemon=True).start()
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    bridge.run()


def _end_with_parent() -> None:
    """Exit when stdin closes: the process that started the server has closed it, or has ended."""
    sys.stdin.read()
    os._exit(0)


if __name__ == "__main__":
    main()
