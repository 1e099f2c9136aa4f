"""One connected tab of the viewer and what waits to be sent to it, so that
no tab can slow another: the render loop posts, each tab's own task sends.

- Messages (errors, busy, saved) are sent in order; a tab that lets more
  than MAX_QUEUED of them pile up is dropped.
- Frames and states (what the page draws: each replaces the one before) are
  not queued: a tab gets the latest when it can take it.
- A send that does not finish within STALLED seconds (a stopped browser, a
  suspended tab) drops the tab: its connection is aborted, and the others
  never waited for it. An idle one that answers nothing is closed by the
  server's heartbeat."""

from __future__ import annotations

import asyncio
import collections
import contextlib
import socket
import struct

#: Messages that may wait for a tab before it is dropped.
MAX_QUEUED = 256
#: Bytes the kernel may hold for one tab's connection: frames a tab has not
#: read wait here, so a small buffer keeps what a slow tab gets recent and
#: lets a stalled one be found after a few frames, whatever the load (the
#: kernel's own tuning grew it to some 2.5 MB: 60 frames of 512²).
SEND_BUFFER = 256 * 1024
#: Seconds one send may take before its tab counts as stalled and is dropped
#: (a frame of 512² is some 40 kB: on this machine's loopback, well under a
#: millisecond).
STALLED = 5.0


class Tab:
    """A tab's socket ``ws`` (aiohttp's), its connection's ``transport``,
    the last ``seq`` of its messages applied, and its outbox."""

    def __init__(self, ws, transport):
        self.ws, self.transport = ws, transport
        sock = transport.get_extra_info("socket") if transport is not None else None
        if sock is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER)
        self.seq = 0
        self.messages: collections.deque = collections.deque()
        self.frame: bytes | None = None
        self.state: dict | None = None
        self.dropped = False
        self.wake = asyncio.Event()
        self.task = asyncio.get_running_loop().create_task(self._send())

    def post(self, message: dict) -> None:
        """Send ``message`` (JSON) after those posted before; a state replaces
        the state not yet sent."""
        if self.dropped:
            return
        if message.get("type") == "state":
            self.state = message
            self.wake.set()
            return
        if len(self.messages) >= MAX_QUEUED:
            self.drop()
            return
        self.messages.append(message)
        self.wake.set()

    def post_frame(self, spp: int, jpeg: bytes) -> None:
        """The latest frame, for the next send (a frame not yet sent is
        replaced); its header says the last seq of this tab's it includes."""
        if not self.dropped:
            self.frame = struct.pack("<II", self.seq, spp) + jpeg
            self.wake.set()

    async def _send(self) -> None:
        try:
            while not self.dropped:
                await self.wake.wait()
                self.wake.clear()
                while self.messages and not self.dropped:
                    await asyncio.wait_for(self.ws.send_json(self.messages.popleft()), STALLED)
                if self.frame is not None and not self.dropped:
                    frame, self.frame = self.frame, None
                    await asyncio.wait_for(self.ws.send_bytes(frame), STALLED)
                if self.state is not None and not self.dropped:
                    state, self.state = self.state, None
                    await asyncio.wait_for(self.ws.send_json(state), STALLED)
        except (asyncio.TimeoutError, ConnectionError, RuntimeError):  # stalled, or gone
            self.drop()

    def drop(self) -> None:
        """End this tab at once: its connection aborted (no closing handshake,
        which a stalled tab would never answer)."""
        self.dropped = True
        self.messages.clear()
        self.frame = self.state = None
        self.wake.set()
        if self.transport is not None:
            self.transport.abort()

    async def close(self) -> None:
        """Stop sending (the tab went away)."""
        self.dropped = True
        self.wake.set()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await asyncio.wait_for(self.task, STALLED)
