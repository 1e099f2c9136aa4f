"""The viewer's web server (aiohttp): the page, its two assets, and one
WebSocket per tab.

Safe by default: it binds 127.0.0.1 unless told otherwise; a request whose
Host is not the server's own address is refused (DNS rebinding), and so is a
WebSocket handshake from another Origin or without the session's token
(``?token=``, random per start, in the printed URL). It serves only its own
files and saves only into the output folder given at start (names it
chooses). Every value passes the validation gate (:mod:`.session`).
Connections are bounded, and a request must come whole within a deadline
(:mod:`.gate`); the browser's file with the token goes with the process
(:mod:`.browser`).

Protocol. The page sends JSON text messages, at most ``MAX_MESSAGE`` bytes:
``{"seq": N, "set": {KEY: VALUE}}``, ``{"seq": N, "switch": {NAME: CHOICE}}``,
``{"seq": N, "view": TERM}``, ``{"seq": N, "split": null | {"switch": NAME,
"choice": CHOICE}}``, ``{"seq": N, "save": true}``. Updates coalesce: those
that arrive while a frame renders are merged, the latest value of each key
winning. A save is one pending per tab (more while one is pending add
nothing: it saves the view as it is when it runs), and the render loop runs
one save a pass, so that frames come between saves. The server sends JSON text — ``{"type": "state", ...}`` (controls,
switches, views), ``{"type": "error", "message": ...}`` (one line),
``{"type": "busy", "on": bool}``, ``{"type": "saved", "files": [...]}`` — and
binary frames: 4 bytes little-endian, the last ``seq`` of that tab's
messages the frame includes, 4 bytes the samples per pixel, then a JPEG.
A malformed message gets an error reply; an oversized one closes that tab's
socket; the server keeps serving."""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import json
import logging
import pathlib
import secrets
import socket

from aiohttp import WSMsgType, web

from .. import interrupts
from ..rendering import raised_in_render
from ..validate import one_line
from .browser import open_browser, remove_opened  # noqa: F401 (the command line's)
from .gate import Gate, listen
from .tabs import Tab

STATIC = pathlib.Path(__file__).parent / "static"
#: The files the server serves, and nothing else.
ASSETS = {"viewer.js": "text/javascript", "viewer.css": "text/css"}
#: Largest message a tab may send, in bytes.
MAX_MESSAGE = 64 * 1024
#: Seconds without a message after which frames accumulate towards the
#: scene's spp (before: 1 spp a frame, so that a pass never delays a move).
STILL = 0.25
#: What a message may carry besides its sequence number.
FIELDS = ("set", "switch", "view", "split", "save")


def host_port(name: str, port: int | None) -> str:
    """``name:port`` as a Host header and a URL write it (``[::1]:8000``)."""
    shown = f"[{name}]" if ":" in name else name
    return shown if port is None else f"{shown}:{port}"


class Viewer:
    """The server's state: the session (used from one worker thread), the
    connected tabs, the updates waiting for the next frame."""

    def __init__(self, session, host: str = "127.0.0.1", token: str | None = None):
        self.session, self.host = session, host
        self.token = token or secrets.token_urlsafe(16)
        self.port = None  # once bound
        self.hosts: set[str] = set()  # the Hosts it answers to, once bound (allowed_hosts)
        self.tabs: dict[web.WebSocketResponse, Tab] = {}  # each tab's socket -> its outbox
        self.pending: dict = {}  # merged updates, by field
        self.senders: dict[web.WebSocketResponse, int] = {}  # seq of each tab's pending messages
        self.saves: dict[web.WebSocketResponse, None] = {}  # the tabs with a save pending, in order
        self.gate = Gate()  # the connections: a bound, a deadline for requests
        self.worker = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="viewer")
        self.wake = asyncio.Event()
        self.last = None  # the latest frame: (spp, JPEG bytes)
        self.moved = 0.0  # when the latest message came (the event loop's clock)
        self.still = None  # the timer that resumes accumulating
        self.state_due = False  # values changed since the tabs last got the state

    # ---------------------------------------------------------------- HTTP

    def allowed_hosts(self) -> set[str]:
        """The Host headers this server answers to (its Origins are these
        after ``http://``): its address, the loopback names, and where it
        listens on every address (0.0.0.0, ::) this machine's own name and
        addresses — never whatever a client says. An IPv6 address is written
        in brackets, and at port 80 a browser leaves the port out."""
        names = {self.host, "localhost", "127.0.0.1", "::1"}
        if self.host in ("0.0.0.0", "::"):
            hostname = socket.gethostname()
            names |= {hostname, socket.getfqdn()}
            with contextlib.suppress(OSError):
                names |= {info[4][0] for info in socket.getaddrinfo(hostname, None)}
        hosts = {host_port(name, self.port) for name in names}
        if self.port == 80:
            hosts |= {host_port(name, None) for name in names}
        return hosts

    @web.middleware
    async def check_host(self, request, handler):
        # request.host falls back to the server's own name without a Host header
        if request.headers.get("Host") not in self.hosts:
            # no URL here: it carries the token
            raise web.HTTPMisdirectedRequest(text="this server answers only to its own address\n")
        return await handler(request)

    def url(self) -> str:
        """The page's address, with the session's token."""
        host = "127.0.0.1" if self.host == "0.0.0.0" else "::1" if self.host == "::" else self.host
        return f"http://{host_port(host, None if self.port == 80 else self.port)}/?token={self.token}"

    async def index(self, request):
        if request.query.get("token") != self.token:
            raise web.HTTPForbidden(text="the viewer's URL carries its token: use the URL it printed\n")
        return web.FileResponse(STATIC / "index.html")

    async def asset(self, request):
        name = request.match_info["name"]
        if name not in ASSETS:
            raise web.HTTPNotFound()
        return web.FileResponse(STATIC / name, headers={"Content-Type": ASSETS[name]})

    def app(self) -> web.Application:
        app = web.Application(middlewares=[self.gate.middleware, self.check_host], client_max_size=MAX_MESSAGE)
        app.router.add_get("/", self.index)
        app.router.add_get("/static/{name}", self.asset)
        app.router.add_get("/ws", self.socket)
        app.on_startup.append(self.start_loop)
        app.on_cleanup.append(self.stop_loop)
        return app

    # ---------------------------------------------------------------- WebSocket

    async def socket(self, request):
        origin = request.headers.get("Origin")
        if request.query.get("token") != self.token:
            raise web.HTTPForbidden(text="updates need the session's token\n")
        if origin not in {f"http://{host}" for host in self.hosts}:
            raise web.HTTPForbidden(text=f"WebSocket from origin {origin} refused\n")
        ws = web.WebSocketResponse(max_msg_size=MAX_MESSAGE, heartbeat=30)
        await ws.prepare(request)
        tab = self.tabs[ws] = Tab(ws, request.transport)
        try:
            tab.post({"type": "state", **await self.run(self.session.state)})
            self.send_frame(self.last, only=ws)  # what the others see
            self.wake.set()
            async for message in ws:
                if message.type == WSMsgType.TEXT:
                    error = self.receive(ws, message.data)
                    if error:
                        tab.post({"type": "error", "message": error})
                elif message.type == WSMsgType.BINARY:
                    tab.post({"type": "error", "message": "messages must be JSON text"})
        finally:
            self.tabs.pop(ws, None)
            self.senders.pop(ws, None)
            await tab.close()
        return ws

    def receive(self, ws, text: str) -> str | None:
        """Merge one message into the pending updates; a one-line error for a malformed one."""
        try:
            message = json.loads(text)
        except ValueError as error:
            return f"malformed message (not JSON: {error})"
        except RecursionError:
            return "malformed message (nested too deeply)"
        if not isinstance(message, dict) or not set(message) - {"seq"} or \
                not set(message) - {"seq"} <= set(FIELDS):
            return f"a message is an object with 'seq' and one or more of {', '.join(FIELDS)}"
        seq = message.get("seq", 0)
        if isinstance(seq, bool) or not isinstance(seq, int) or not 0 <= seq < 2 ** 32:
            return "'seq' must be an integer from 0 to 2^32 - 1"
        for field in ("set", "switch"):
            if field in message and not (isinstance(message[field], dict) and
                                         all(isinstance(k, str) for k in message[field])):
                return f"'{field}' must be an object of names and values"
        for field in set(message) & {"set", "switch"}:  # all well-formed: merged
            merged = self.pending.setdefault(field, {})
            for key, value in message[field].items():
                merged.pop(key, None)
                merged[key] = (value, ws)  # the latest wins
        for field in ("view", "split"):
            if field in message:
                self.pending[field] = (message[field], ws)
        if message.get("save"):  # one pending a tab: it saves the view as it is when it runs
            self.saves[ws] = None
        self.senders[ws] = seq
        self.moved = asyncio.get_running_loop().time()
        self.wake.set()
        return None

    # ---------------------------------------------------------------- rendering

    async def run(self, fn, *args):
        return await asyncio.get_running_loop().run_in_executor(self.worker, fn, *args)

    async def start_loop(self, app):
        self.loop_task = asyncio.create_task(self.render_loop())

    async def stop_loop(self, app):
        self.loop_task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await self.loop_task
        self.worker.shutdown(wait=True)

    def apply(self, pending: dict) -> list[tuple]:
        """Apply merged updates in the worker thread: switches, view, split,
        then values. Returns (tab, error) pairs."""
        errors = []
        for name, (choice, ws) in pending.get("switch", {}).items():
            try:
                self.session.switch(name, choice)
            except (ValueError, RuntimeError) as error:
                errors.append((ws, str(error)))
        for field, setter in (("view", self.session.set_view), ("split", self.session.set_split)):
            if field in pending:
                value, ws = pending[field]
                try:
                    setter(value)
                except (ValueError, RuntimeError) as error:  # RuntimeError: Mitsuba's, loading
                    errors.append((ws, str(error)))
        values = pending.get("set", {})
        if values:
            refused = self.session.set({key: value for key, (value, _) in values.items()})
            errors += [(values[key][1], message) for key, message in refused]  # to the tab that sent it
        return errors

    def open_tabs(self, only=None) -> list:
        """The tab ``only``, or every tab, that is still open."""
        return [self.tabs[ws] for ws in ([only] if only is not None else list(self.tabs))
                if ws in self.tabs and not ws.closed]

    def broadcast(self, message, only=None) -> None:
        """``message`` to every tab (or ``only``), through their outboxes."""
        for tab in self.open_tabs(only):
            tab.post(message)

    def send_frame(self, last, only=None) -> None:
        """The frame ``last`` (spp, JPEG bytes) to every tab (or ``only``)."""
        if last is not None:
            for tab in self.open_tabs(only):
                tab.post_frame(*last)

    async def render_loop(self) -> None:
        """Wait for updates; apply all that came (coalesced), render the next
        pass and send it to every tab; once nothing has moved for ``STILL``
        seconds, send the state and keep accumulating towards the scene's spp."""
        loop = asyncio.get_running_loop()
        while True:
            await self.wake.wait()
            self.wake.clear()
            pending, self.pending = self.pending, {}
            senders, self.senders = self.senders, {}
            saving = next(iter(self.saves), None)  # one save a pass: the frame comes between two
            self.saves.pop(saving, None)
            rebuild = bool({"switch", "view", "split"} & set(pending))
            if rebuild:
                self.broadcast({"type": "busy", "on": True})
            if pending:
                try:
                    errors = await self.run(self.apply, pending)
                except Exception as error:  # a message no check foresaw: the server keeps serving
                    errors = [(None, f"update refused: {error}")]
                for ws, error in errors:
                    self.broadcast({"type": "error", "message": one_line(error)}, only=ws)
            for ws, seq in senders.items():
                if ws in self.tabs:
                    self.tabs[ws].seq = seq
            self.state_due = self.state_due or bool(pending)
            if saving is not None:
                try:
                    files = await self.run(self.session.save)
                    self.broadcast({"type": "saved", "files": files}, only=saving)
                except Exception as error:  # the server keeps serving, whatever failed
                    self.broadcast({"type": "error", "message": f"save failed: {one_line(str(error))}"},
                                   only=saving)
            # The state (the values as taken, switches, views) once the moves
            # pause, before the first pass after STILL: while a control
            # moves, its tab shows its own value, and a state each frame
            # would take its time in the browser from the next frame
            if self.state_due and not pending and loop.time() >= self.moved + STILL:
                self.state_due = False
                self.broadcast({"type": "state", **await self.run(self.session.state)})
            try:
                frame = await self.run(self.session.advance)
            except Exception as error:
                frame = None
                cause = raised_in_render(error)  # mi.render reports a plugin's error as the cause
                self.broadcast({"type": "error", "message": f"render failed: {one_line(str(cause))}"})
            if frame is not None:
                self.last = (self.session.samples, frame)
                self.send_frame(self.last)
            elif senders:  # messages that changed nothing: their seq still gets a frame
                self.send_frame(self.last)
            if rebuild:
                self.broadcast({"type": "busy", "on": False})
            if self.saves:  # the next save, after this frame
                self.wake.set()
            if (frame is not None or self.state_due) and not self.pending:  # accumulate (and say) once still
                if self.still is not None:
                    self.still.cancel()
                self.still = loop.call_at(max(loop.time(), self.moved + STILL), self.wake.set)


class OneLine(logging.Formatter):
    """aiohttp's own log (a malformed request, a client gone) as one line on
    the terminal, without the traceback it comes with."""

    def format(self, record) -> str:
        text = f"mitsuba-phong view: {record.getMessage()}"
        if record.exc_info and record.exc_info[1] is not None:
            error = record.exc_info[1]
            detail = " ".join(str(error).split())[:160]
            text += f" ({type(error).__name__}{': ' + detail if detail else ''})"
        return text


def quiet_aiohttp() -> None:
    """Send aiohttp's log through :class:`OneLine` (once a process)."""
    log = logging.getLogger("aiohttp")
    if not any(isinstance(h.formatter, OneLine) for h in log.handlers):
        handler = logging.StreamHandler()
        handler.setFormatter(OneLine())
        log.addHandler(handler)
        log.propagate = False


async def serve(viewer: Viewer, port: int, ready) -> None:
    """Serve until cancelled; ``ready(url)`` once the socket listens."""
    quiet_aiohttp()
    runner = web.AppRunner(viewer.app(), access_log=None)
    await runner.setup()
    try:
        sockets = listen(viewer.host, port)
        viewer.gate.start(runner.server, sockets)
        viewer.port = sockets[0].getsockname()[1]
        viewer.hosts = viewer.allowed_hosts()  # once: it may look up this machine's names
        ready(viewer.url())
        while interrupts.requested() is None:  # a safe point, ten times a second
            await asyncio.sleep(0.1)
        raise KeyboardInterrupt
    finally:
        remove_opened()  # the browser's file, with the token
        await viewer.gate.stop()
        await runner.cleanup()
