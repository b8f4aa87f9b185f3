"""A null-modem pair of pseudo-terminals in pure Python (what ``socat pty,raw pty,raw`` does).

Two ptys; a daemon thread copies every byte written on one's slave to the
other's, both ways. ``a`` and ``b`` are the two slave paths: a Modbus RTU
server opens one, the client the other.
"""

from __future__ import annotations

import os
import select
import threading
import tty


class PtyPair:
    """Two linked serial device paths ``a`` and ``b``; ``close()`` ends the relay."""

    def __init__(self) -> None:
        self._fds = []
        paths = []
        for _ in range(2):
            master, slave = os.openpty()
            tty.setraw(slave)
            paths.append(os.ttyname(slave))
            self._fds.append((master, slave))
        self.a, self.b = paths
        self._stop_r, self._stop_w = os.pipe()
        self._thread = threading.Thread(target=self._relay, name="pty-relay", daemon=True)
        self._thread.start()

    def _relay(self) -> None:
        (ma, _), (mb, _) = self._fds
        peer = {ma: mb, mb: ma}
        while True:
            ready, _, _ = select.select([ma, mb, self._stop_r], [], [])
            if self._stop_r in ready:
                return
            for fd in ready:
                try:
                    data = os.read(fd, 4096)
                except OSError:  # no process has the slave open (EIO): nothing to relay
                    data = b""
                if data:
                    os.write(peer[fd], data)

    def close(self) -> None:
        os.write(self._stop_w, b"x")
        self._thread.join(2.0)
        for master, slave in self._fds:
            os.close(master)
            os.close(slave)
        os.close(self._stop_r)
        os.close(self._stop_w)
