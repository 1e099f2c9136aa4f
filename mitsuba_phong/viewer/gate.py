"""The viewer's connections, accepted here rather than by asyncio's server,
so that no client can hold them all, keep the page from loading, or fill the
terminal:

- At most ``MAX_CONNECTIONS`` at once. A connection that is not being
  answered (no request yet, or idle after one) is *waiting*; a new
  connection over the bound closes the one that has waited longest (the
  page's own requests come whole and are answered at once, a slowloris'
  connections wait). Where none waits (every connection a tab or a request
  in progress) the new one is answered 503 and closed.
- A waiting connection that has not delivered a whole request within
  ``HEADER_TIMEOUT`` seconds (of connecting, or of its previous request's
  end) is closed.
- ``accept()`` failing (a full descriptor table: EMFILE, ENFILE; ENOBUFS,
  ENOMEM) is retried every ``ACCEPT_RETRY`` seconds and reported as one
  line at most every ``QUIET`` seconds, not a traceback per try.

Built on the standard library and aiohttp's public API: the runner's
server is the protocol factory (as aiohttp's own sites hand it to asyncio),
connections come through ``loop.connect_accepted_socket``; a middleware
(:meth:`Gate.middleware`) says when a request is being answered."""

from __future__ import annotations

import asyncio
import contextlib
import os
import socket
import sys

from aiohttp import web

#: Connections open at once (a few tabs need a dozen; far under a default
#: descriptor table of 1,024).
MAX_CONNECTIONS = 128
#: Seconds a waiting connection has to deliver a whole request.
HEADER_TIMEOUT = 10.0
#: Seconds between tries of an accept() that failed for want of resources.
ACCEPT_RETRY = 0.5
#: Seconds between two lines about accept() failing.
QUIET = 10.0
#: What a connection over the bound gets, when no waiting one can make room.
REFUSED = (b"HTTP/1.1 503 Service Unavailable\r\nConnection: close\r\nContent-Type: text/plain\r\n"
           b"Content-Length: 33\r\n\r\ntoo many connections: try again.\n")


def listen(host: str, port: int, backlog: int = 128) -> list[socket.socket]:
    """Non-blocking sockets listening on every address of ``host`` (as
    asyncio's ``create_server`` binds them: IPv6 ones IPv6 only), all on one
    port: where ``port`` is 0, the one the first socket got. OSError (also
    ``socket.gaierror``) where it cannot."""
    infos = dict.fromkeys(socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE))
    sockets: list[socket.socket] = []
    try:
        for family, kind, proto, _, address in infos:
            sock = socket.socket(family, kind, proto)
            sockets.append(sock)
            if os.name == "posix":
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if family == socket.AF_INET6:
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
            if port == 0 and len(sockets) > 1:
                address = (address[0], sockets[0].getsockname()[1], *address[2:])
            sock.bind(address)
            sock.listen(backlog)
            sock.setblocking(False)
    except BaseException:
        for sock in sockets:
            sock.close()
        raise
    return sockets


class Gate:
    """Accepts connections for the protocol factory ``factory`` (aiohttp's
    ``runner.server``) on the sockets given to :meth:`start`; bound,
    deadline and retry as the module says. ``limit`` and ``deadline``
    default to the module's constants at construction."""

    def __init__(self, limit: int | None = None, deadline: float | None = None):
        self.limit = MAX_CONNECTIONS if limit is None else limit
        self.deadline = HEADER_TIMEOUT if deadline is None else deadline
        #: every open connection's transport, in the order they began
        #: waiting; a waiting one's value is its deadline's timer, None while answered
        self.open: dict[asyncio.Transport, asyncio.TimerHandle | None] = {}
        self.failed = 0  # accept() failures since the last line about them
        self.told = None  # when that line was written (the loop's clock)
        self.sockets: list[socket.socket] = []
        self.tasks: list[asyncio.Task] = []

    def start(self, factory, sockets: list[socket.socket]) -> None:
        self.factory, self.sockets = factory, sockets
        loop = asyncio.get_running_loop()
        self.tasks = [loop.create_task(self.accept(sock)) for sock in sockets]

    async def stop(self) -> None:
        """Stop accepting; the sockets closed (the connections are aiohttp's
        to shut down)."""
        for task in self.tasks:
            task.cancel()
        for task in self.tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        for sock in self.sockets:
            sock.close()
        for timer in self.open.values():
            if timer is not None:
                timer.cancel()

    # ---------------------------------------------------------------- accepting

    async def accept(self, sock: socket.socket) -> None:
        loop = asyncio.get_running_loop()
        while True:
            try:
                connection, _ = await loop.sock_accept(sock)
            except (ConnectionAbortedError, InterruptedError):  # gone before it was taken
                continue
            except OSError as error:  # EMFILE, ENFILE, ENOBUFS, ENOMEM, or what else the kernel says
                self.report(error, loop.time())
                await asyncio.sleep(ACCEPT_RETRY)
                continue
            await self.admit(connection)

    def report(self, error: OSError, now: float) -> None:
        """One line about accept() failing, at most every QUIET seconds."""
        self.failed += 1
        if self.told is None or now - self.told >= QUIET:
            since = "" if self.told is None else f"; {self.failed} tries failed in the last {now - self.told:.0f} s"
            sys.stderr.write(f"mitsuba-phong view: cannot accept a connection: {error.strerror or error} "
                             f"(retrying every {ACCEPT_RETRY:g} s{since})\n")
            sys.stderr.flush()
            self.told, self.failed = now, 0

    async def admit(self, connection: socket.socket) -> None:
        """The connection to aiohttp, waiting; over the bound, the longest
        waiting one closed first, or this one refused."""
        for transport in [t for t in self.open if t.is_closing()]:
            self.forget(transport)
        if len(self.open) >= self.limit and not self.evict():
            with contextlib.suppress(OSError):
                connection.setblocking(False)
                connection.send(REFUSED)
            connection.close()
            return
        try:
            connection.setblocking(False)
            transport, _ = await asyncio.get_running_loop().connect_accepted_socket(self.factory, connection)
        except OSError:
            connection.close()
            return
        if transport not in self.open:  # (else a request of it is being answered already)
            self.open[transport] = None
            self.wait(transport)

    def evict(self) -> bool:
        """Close the connection that has waited longest; False where none waits."""
        for transport, timer in self.open.items():
            if timer is not None:
                self.close(transport)
                return True
        return False

    # ---------------------------------------------------------------- waiting

    def wait(self, transport) -> None:
        """``transport`` waits for a request: its deadline starts now."""
        if transport in self.open and not transport.is_closing():
            self.forget(transport)
            loop = asyncio.get_running_loop()
            self.open[transport] = loop.call_later(self.deadline, self.close, transport)

    def answering(self, transport) -> None:
        """A request of ``transport`` is being answered: no deadline meanwhile
        (also where :meth:`admit` has not yet counted it)."""
        if transport is not None:
            timer = self.open.get(transport)
            if timer is not None:
                timer.cancel()
            self.open[transport] = None

    def forget(self, transport) -> None:
        timer = self.open.pop(transport, None)
        if timer is not None:
            timer.cancel()

    def close(self, transport) -> None:
        """Abort ``transport`` (no lingering: its descriptor is free at once)."""
        self.forget(transport)
        transport.abort()

    @web.middleware
    async def middleware(self, request, handler):
        """Marks the connection answered for the request's handler (a tab's
        WebSocket: as long as it is open), waiting again afterwards."""
        transport = request.transport
        self.answering(transport)
        try:
            return await handler(request)
        finally:
            self.wait(transport)
