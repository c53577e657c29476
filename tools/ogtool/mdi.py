"""A client of og-firmware's MDI socket (docs/gcode.md): one request a line, one reply a line."""

from __future__ import annotations

import json
import socket
import time
from pathlib import Path
from typing import Any

from ogtool.errors import OgToolError


class MdiError(OgToolError):
    """The MDI socket failed or og-firmware refused a request; the message quotes its reply."""


class MdiClient:
    """A connection to og-firmware --mdi PATH.

    move() waits for "ok" (the move ended and the machine is in position); status() is the '?'
    JSON; replies that are status lines (starting with '{') are told apart from move replies.
    """

    def __init__(self, path: Path, timeout_s: float = 60.0) -> None:
        self.path = path
        self.timeout_s = timeout_s
        self._buf = b""
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            self._sock.connect(str(path))
        except OSError as e:
            self._sock.close()
            raise MdiError(f"{path}: cannot connect to og-firmware's MDI socket: {e}") from e

    def close(self) -> None:
        """Close the connection."""
        self._sock.close()

    def __enter__(self) -> MdiClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _line(self, timeout_s: float) -> str:
        self._sock.settimeout(timeout_s)
        try:
            while b"\n" not in self._buf:
                chunk = self._sock.recv(4096)
                if not chunk:
                    raise MdiError(f"{self.path}: og-firmware closed the MDI connection")
                self._buf += chunk
        except socket.timeout:
            raise MdiError(f"{self.path}: no reply within {timeout_s:g} s") from None
        except OSError as e:
            raise MdiError(f"{self.path}: {e}") from e
        line, self._buf = self._buf.split(b"\n", 1)
        return line.decode(errors="replace")

    def send(self, text: str) -> None:
        """Send one request line without waiting (its reply comes with reply()): a '?' or '!'
        while a move runs."""
        if "\n" in text:
            raise MdiError(f"an MDI request is one line: {text!r}")
        try:
            self._sock.sendall(text.encode() + b"\n")
        except OSError as e:
            raise MdiError(f"{self.path}: cannot send {text!r}: {e}") from e

    def reply(self, timeout_s: float | None = None) -> str:
        """The next reply line, in the order og-firmware sent them."""
        return self._line(self.timeout_s if timeout_s is None else timeout_s)

    def request(self, text: str, timeout_s: float | None = None) -> str:
        """Send one request line and return its reply line."""
        self.send(text)
        return self.reply(timeout_s)

    def move(self, gcode: str) -> None:
        """Run one G-code line; returns once og-firmware answered "ok", else raises MdiError."""
        reply = self.request(gcode)
        if reply != "ok":
            raise MdiError(f"og-firmware refused or stopped {gcode!r}: {reply}")

    def wait_ready(self, timeout_s: float = 30.0) -> dict[str, Any]:
        """The status once og-firmware has booted, configured and enabled the drives and serves
        MDI moves (phase "run"); raises MdiError when it halted on a fault or the time ran out.
        Nothing else may talk to the drives (SDO) while og-firmware configures them."""
        end = time.monotonic() + timeout_s
        while True:
            st = self.status()
            if st.get("phase") == "run":
                return st
            if st.get("phase") in ("halted", "done", "stopping") or st.get("fault"):
                raise MdiError(
                    f"og-firmware is not ready: phase {st.get('phase')!r}, fault "
                    f"{st.get('fault')!r}"
                )
            if time.monotonic() > end:
                raise MdiError(
                    f"og-firmware not ready after {timeout_s:g} s: phase {st.get('phase')!r}"
                )
            time.sleep(0.05)

    def status(self) -> dict[str, Any]:
        """The '?' status (state, phase, line, p_m, q_m, following_error_m, fault, cycles)."""
        reply = self.request("?")
        try:
            data = json.loads(reply)
        except json.JSONDecodeError:
            raise MdiError(f"og-firmware's status is not JSON: {reply!r}") from None
        if not isinstance(data, dict):
            raise MdiError(f"og-firmware's status is not a JSON object: {reply!r}")
        return data
