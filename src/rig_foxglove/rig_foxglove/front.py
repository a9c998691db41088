"""Both names of the Foxglove WebSocket protocol on the bridge's one port.

The protocol has two subprotocol names: ``foxglove.sdk.v1`` (foxglove-sdk, foxglove_bridge 3.x,
the Foxglove app 2.x) and ``foxglove.websocket.v1`` (Lichtblick, Foxglove Studio 1.x,
``@foxglove/ws-protocol``), with the same messages under both (Foxglove's stated stance; Lichtblick
took the new name by adding it beside the old one). The SDK's server answers a client that offers
only the old name with HTTP 400, and takes no other name. So the bridge's port belongs to this
front: it accepts each connection, reads the opening handshake, offers the SDK's server (on a
loopback port of its own) ``foxglove.sdk.v1`` in place of a lone ``foxglove.websocket.v1``, gives
the client back the name it asked for, and from then on copies bytes both ways. Nothing past the
handshake is read or changed: the channels, parameters and rate limit are the SDK's on both names.

The SDK's own log lines then name the front's side of each connection; the front logs which
client that is (``client 10.0.0.5:51234 (foxglove.websocket.v1) as 127.0.0.1:40211``).
"""
from __future__ import annotations

import socket
import struct
import threading
from typing import Callable

SDK = "foxglove.sdk.v1"
LEGACY = "foxglove.websocket.v1"
HEADER = b"sec-websocket-protocol"
END_OF_HEAD = b"\r\n\r\n"
HEAD_LIMIT = 16384
"""Bytes an HTTP head may take (browsers send well under 2 KB)."""
HANDSHAKE_TIMEOUT_S = 10.0
"""Wall time for a client to send its head, and for the SDK's server to answer it."""
CHUNK = 1 << 16


def _names_subprotocols(line: bytes) -> bool:
    return line.partition(b":")[0].strip().lower() == HEADER


def offered(head: bytes) -> list[str]:
    """The subprotocols an HTTP head (a request's offer, or a response's choice) names, in order."""
    return [v.strip().decode("latin-1") for line in head.split(b"\r\n")[1:] if _names_subprotocols(line)
            for v in line.partition(b":")[2].split(b",") if v.strip()]


def with_subprotocol(head: bytes, subprotocol: str) -> bytes:
    """The head with its Sec-WebSocket-Protocol header(s) replaced by one naming ``subprotocol``,
    where the first of them was."""
    lines = head.split(b"\r\n")
    at = next(i for i, line in enumerate(lines) if _names_subprotocols(line))
    kept = [line for line in lines if not _names_subprotocols(line)]
    return b"\r\n".join([*kept[:at], b"Sec-WebSocket-Protocol: " + subprotocol.encode(), *kept[at:]])


def _read_head(sock: socket.socket) -> tuple[bytes, bytes]:
    """(the HTTP head without its blank line, the bytes read past it); ConnectionError when the
    peer ends first or sends more than HEAD_LIMIT without ending its head."""
    data = b""
    while END_OF_HEAD not in data:
        if len(data) > HEAD_LIMIT:
            raise ConnectionError("HTTP head too long")
        chunk = sock.recv(4096)
        if not chunk:
            raise ConnectionError("closed during the handshake")
        data += chunk
    head, _, rest = data.partition(END_OF_HEAD)
    return head, rest


_RESET = struct.pack("ii", 1, 0)
"""SO_LINGER on, 0 s: closing the socket resets its connection."""


def _pipe(source: socket.socket, sink: socket.socket, broken: threading.Event) -> None:
    """Copy ``source`` to ``sink`` until ``source`` ends, then end ``sink``'s writing side; when
    either fails (a reset), have both connections reset as they close, as the failed one was, and
    wake the other direction (a read side shut down reads as its end, without a FIN to the peer)."""
    buffer = bytearray(CHUNK)
    view = memoryview(buffer)
    try:
        while n := source.recv_into(buffer):
            sink.sendall(view[:n])
        if not broken.is_set():
            sink.shutdown(socket.SHUT_WR)
    except OSError:
        broken.set()
        for sock in (source, sink):
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, _RESET)
                sock.shutdown(socket.SHUT_RD)
            except OSError:
                pass


class Front:
    """Listens on ``host``:``port`` (0: any free port; ``port`` then says which), and from
    :meth:`serve` on forwards every connection to the SDK's server on 127.0.0.1:``inner_port``.
    ``log(line)`` is called, from the front's threads, once per client. OSError from the
    constructor when the port cannot be had (before the SDK's server is started at all)."""

    def __init__(self, host: str, port: int, log: Callable[[str], None]) -> None:
        family = socket.getaddrinfo(host, port, 0, socket.SOCK_STREAM, 0, socket.AI_PASSIVE)[0][0]
        self._listener = socket.create_server((host, port), family=family)
        self.port: int = self._listener.getsockname()[1]
        self._inner, self._log = 0, log
        self._open: set[socket.socket] = set()
        self._lock = threading.Lock()
        self._closed = False
        self._thread = threading.Thread(target=self._accept, name="foxglove-front", daemon=True)

    def serve(self, inner_port: int) -> None:
        """Forward to the SDK's server on this loopback port from now on."""
        self._inner = inner_port
        self._thread.start()

    def _accept(self) -> None:
        while True:
            try:
                client, address = self._listener.accept()
            except OSError:
                return  # closed
            threading.Thread(target=self._serve, args=(client, address), name="foxglove-front-client",
                             daemon=True).start()

    def _serve(self, client: socket.socket, address) -> None:
        upstream = None
        try:
            client.settimeout(HANDSHAKE_TIMEOUT_S)
            head, rest = _read_head(client)
            names = offered(head)
            legacy = LEGACY in names and SDK not in names
            upstream = socket.create_connection(("127.0.0.1", self._inner), timeout=HANDSHAKE_TIMEOUT_S)
            if not self._track(client, upstream):
                return
            upstream.sendall((with_subprotocol(head, SDK) if legacy else head) + END_OF_HEAD + rest)
            answer, rest = _read_head(upstream)
            if legacy and SDK in offered(answer):
                answer = with_subprotocol(answer, LEGACY)
            client.sendall(answer + END_OF_HEAD + rest)
            chosen = offered(answer)
            self._log(f"client {address[0]}:{address[1]} ({chosen[0] if chosen else 'refused'}) as "
                      "%s:%d" % upstream.getsockname()[:2])
            client.settimeout(None)
            upstream.settimeout(None)
            broken = threading.Event()
            back = threading.Thread(target=_pipe, args=(upstream, client, broken), daemon=True)
            back.start()
            _pipe(client, upstream, broken)
            back.join()
        except OSError:
            pass  # a client that left during the handshake: nothing reached the SDK worth a line
        finally:
            with self._lock:
                self._open.difference_update((client, upstream))
            for sock in (client, upstream):
                if sock is not None:
                    sock.close()

    def _track(self, *socks: socket.socket) -> bool:
        with self._lock:
            if not self._closed:
                self._open.update(socks)
            return not self._closed

    def close(self) -> None:
        """Stop listening and end every connection."""
        with self._lock:
            self._closed = True
            socks = list(self._open)
        try:
            self._listener.shutdown(socket.SHUT_RDWR)  # wakes the accepting thread
        except OSError:
            pass
        self._listener.close()
        for sock in socks:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        if self._thread.is_alive():
            self._thread.join(timeout=HANDSHAKE_TIMEOUT_S)
