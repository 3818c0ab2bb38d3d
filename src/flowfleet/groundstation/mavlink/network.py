"""Connections to many vehicles: sockets, checked reception, sending, the tlog.

:class:`MavlinkNetwork` owns the open pymavlink connections of a ground station, reads
every byte that arrived on any of them (:meth:`poll`), passes it through a
:class:`~flowfleet.groundstation.mavlink.protocol.FrameReader` per connection and hands the accepted
messages on with the connection they came from and the address that sent them. Every
accepted message and every message sent is written to the tlog.
"""

from __future__ import annotations

import select
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from flowfleet.groundstation.mavlink.protocol import (
    GCS_COMPONENT,
    GCS_SYSTEM,
    Endpoint,
    FrameReader,
    Tlog,
    encoder,
    open_connection,
    parse_connection,
)

__all__ = ["Received", "MavlinkNetwork"]

#: Most bytes read from one connection in one poll (a burst beyond it waits its turn).
_MAX_READS = 512


def _read(conn: Any) -> tuple[bytes, Any]:
    """One read from a pymavlink connection: (bytes, sender address or None); b"" if none.

    A listening UDP socket is read with ``recvfrom`` so that the sender of each datagram
    is known (two vehicles with one system id are told apart by it); the sender is added
    to the connection's clients as pymavlink's own ``recv`` does, so replies reach it.
    """
    try:
        if getattr(conn, "udp_server", False):
            data, address = conn.port.recvfrom(65535)
            conn.clients.add(address)
            conn.clients_last_alive[address] = time.time()
            return data, address
        data = conn.recv()
    except (BlockingIOError, InterruptedError):
        return b"", None
    except (OSError, ValueError):
        return b"", None
    if isinstance(data, str):
        data = data.encode("latin-1")
    return data or b"", getattr(conn, "last_address", None)


@dataclass(frozen=True)
class Received:
    """An accepted message, where it came from, and when (wall clock, s)."""

    message: Any
    connection: int
    address: Any
    wall: float


class MavlinkNetwork:
    """The ground station's side of every connection.

    Parameters
    ----------
    connections : iterable of str
        Connection strings (see :func:`~flowfleet.groundstation.mavlink.protocol.parse_connection`).
    tlog : Tlog, optional
        Where every accepted and sent message is logged.
    system, component : int
        The ground station's own ids.
    """

    def __init__(self, connections: Iterable[str], tlog: Tlog | None = None,
                 system: int = GCS_SYSTEM, component: int = GCS_COMPONENT) -> None:
        self.endpoints: list[Endpoint] = [parse_connection(c) for c in connections]
        seen: set[str] = set()
        for ep in self.endpoints:
            if ep.text in seen:
                from flowfleet.core.errors import ConfigError

                raise ConfigError("--connect", f"{ep.text!r} is given twice")
            seen.add(ep.text)
        self.tlog = tlog
        self.mav = encoder(system, component)
        self.connections: list[Any] = []
        self.readers: list[FrameReader] = []
        try:
            for ep in self.endpoints:
                self.connections.append(open_connection(ep, system, component))
                self.readers.append(FrameReader(systems=None, datagram=ep.datagram))
        except BaseException:
            self.close()
            raise
        self.bytes_received = 0
        self.sent = 0

    def set_systems(self, systems: Iterable[int]) -> None:
        """From now on accept messages from these system ids only."""
        for reader in self.readers:
            reader.systems = set(systems)

    def _fds(self) -> list[int]:
        out = []
        for c in self.connections:
            fd = getattr(c, "fd", None)
            if fd is None and hasattr(c, "port"):
                fd = c.port.fileno()
            out.append(fd)
        return out

    def wait(self, timeout: float, extra: Iterable[Any] = ()) -> list[Any]:
        """Sleep up to ``timeout`` s or until a connection (or an ``extra`` file) is readable.

        Returns the readable ``extra`` files.
        """
        fds = [fd for fd in self._fds() if fd is not None]
        extra = list(extra)
        try:
            ready, _, _ = select.select(fds + extra, [], [], max(0.0, timeout))
        except (OSError, ValueError):
            time.sleep(max(0.0, timeout))
            return []
        return [f for f in ready if f in extra]

    def poll(self) -> list[Received]:
        """Every accepted message that has arrived on any connection, in order of arrival."""
        out: list[Received] = []
        for i, (conn, reader) in enumerate(zip(self.connections, self.readers, strict=True)):
            for _ in range(_MAX_READS):
                data, address = _read(conn)
                if not data:
                    break
                self.bytes_received += len(data)
                wall = time.time()
                for m in reader.feed(data):
                    if self.tlog is not None:
                        self.tlog.write(m.get_msgbuf(), wall)
                    out.append(Received(m, i, address, wall))
        return out

    def send(self, connection: int, message: Any) -> None:
        """Pack ``message`` as the ground station and send it on one connection (logged)."""
        buf = message.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        try:
            self.connections[connection].write(buf)
        except OSError:
            return
        self.sent += 1
        if self.tlog is not None:
            self.tlog.write(buf)

    def broadcast(self, message: Any) -> None:
        """Send ``message`` on every connection."""
        for i in range(len(self.connections)):
            self.send(i, message)

    def rejected(self) -> dict[str, int]:
        """Frames thrown away so far, by the check they failed (all connections)."""
        total: dict[str, int] = {}
        for reader in self.readers:
            for k, v in reader.rejected.items():
                total[k] = total.get(k, 0) + v
        return total

    def close(self) -> None:
        """Close every connection."""
        for c in self.connections:
            try:
                c.close()
            except Exception:  # noqa: BLE001 - closing is best effort
                pass
        self.connections = []
