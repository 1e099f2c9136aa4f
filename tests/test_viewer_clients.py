"""The viewer under many clients (issue 24 §4): slow connections without the
token, a flood of saves with it, the browser's token file whatever ends the
process, the closing line after many saves. Bounds on counts, not on time."""

import asyncio
import json
import os
import resource
import socket
import struct
import subprocess
import sys
import textwrap
import time
import urllib.request

import pytest
from test_viewer import own_server, parts, run  # noqa: F401 (own_server: the fixture)

aiohttp = pytest.importorskip("aiohttp", reason="the viewer needs aiohttp (pip install 'mitsuba-phong[view]')")
from aiohttp import web  # noqa: E402


def wait_for(condition, bound=30.0):
    """Poll ``condition`` until it holds; False if it never did within ``bound`` s (a bound, not a measure)."""
    end = time.monotonic() + bound
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.05)
    return condition()


# ---------------------------------------------------------------- connections

async def gated_app(gate, handler=None):
    """A server of one page ("/": ok) behind ``gate``: (runner, port)."""
    async def page(request):
        return web.Response(text="ok")

    app = web.Application(middlewares=[gate.middleware])
    app.router.add_get("/", handler or page)
    runner = web.AppRunner(app, access_log=None)
    await runner.setup()
    from mitsuba_phong.viewer.gate import listen

    sockets = listen("127.0.0.1", 0)
    gate.start(runner.server, sockets)
    return runner, sockets[0].getsockname()[1]


async def closed_by_server(reader, bound=30.0):
    """True once the server ended the connection (EOF or reset)."""
    try:
        async with asyncio.timeout(bound):
            while await reader.read(1024):
                pass
        return True
    except ConnectionError:
        return True
    except TimeoutError:
        return False


def test01_over_the_bound_the_longest_waiting_goes_and_the_page_loads():
    """30 connections that never finish their headers, over a bound of 8:
    the server never holds more than 8, the oldest slow ones are closed, and
    a whole request is still answered (before: every slow connection kept
    its descriptor until the table was full)."""
    from mitsuba_phong.viewer.gate import Gate

    async def go():
        gate = Gate(limit=8, deadline=600)
        runner, port = await gated_app(gate)
        try:
            slow = []
            for _ in range(30):
                reader, writer = await asyncio.open_connection("127.0.0.1", port)
                writer.write(b"GET / HTTP/1.1\r\nHost: x\r\n")
                slow.append((reader, writer))
                await asyncio.sleep(0)
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
            writer.write(b"GET / HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
            answer = await asyncio.wait_for(reader.read(), 30)
            assert answer.startswith(b"HTTP/1.1 200") and answer.endswith(b"ok"), answer[:80]
            assert len(gate.open) <= 8
            closed = [await closed_by_server(r, bound=5) for r, _ in slow[:20]]
            assert all(closed), closed
            for _, w in slow:
                w.close()
        finally:
            await gate.stop()
            await runner.cleanup()
    run(go())


def test02_a_request_must_come_whole_within_the_deadline_one_being_answered_stays():
    """A connection trickling one header line at a time is closed at its
    deadline; a request whose answer takes longer than the deadline is not cut."""
    from mitsuba_phong.viewer.gate import Gate

    async def slow_page(request):
        await asyncio.sleep(1.5)
        return web.Response(text="late")

    async def go():
        gate = Gate(limit=100, deadline=0.5)
        runner, port = await gated_app(gate, slow_page)
        try:
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
            writer.write(b"GET / HTTP/1.1\r\nHost: x\r\n")

            async def trickle():
                for _ in range(300):
                    await asyncio.sleep(0.1)
                    writer.write(b"X-Slow: 1\r\n")

            trickling = asyncio.create_task(trickle())
            assert await closed_by_server(reader), "a trickling connection was never closed"
            trickling.cancel()
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
            writer.write(b"GET / HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
            assert (await asyncio.wait_for(reader.read(), 30)).endswith(b"late")
        finally:
            await gate.stop()
            await runner.cleanup()
    run(go())


ACCEPTOR = textwrap.dedent("""
    import asyncio, resource, sys
    from aiohttp import web
    from mitsuba_phong.viewer import gate

    resource.setrlimit(resource.RLIMIT_NOFILE, (64, resource.getrlimit(resource.RLIMIT_NOFILE)[1]))

    async def main():
        g = gate.Gate(limit=100000)  # no bound: the descriptor table fills
        app = web.Application(middlewares=[g.middleware])
        app.router.add_get("/", lambda request: web.Response(text="ok"))
        runner = web.AppRunner(app, access_log=None)
        await runner.setup()
        sockets = gate.listen("127.0.0.1", 0)
        g.start(runner.server, sockets)
        print(sockets[0].getsockname()[1], flush=True)
        await asyncio.sleep(3600)

    asyncio.run(main())
""")


def test03_a_full_descriptor_table_is_one_line_a_while_and_passes():
    """150 connections to a server whose descriptor table holds 64: accept()
    fails for seconds, which stderr shows as one line (before: asyncio's
    traceback for every try); once they go, the page is served again."""
    process = subprocess.Popen([sys.executable, "-c", ACCEPTOR], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        port = int(process.stdout.readline())
        clients = [socket.create_connection(("127.0.0.1", port)) for _ in range(150)]
        time.sleep(3)  # an observation window: six retries
        for client in clients:
            client.close()
        assert wait_for(lambda: b"ok" in fetch(f"http://127.0.0.1:{port}/"), bound=60), "not served again"
    finally:
        process.terminate()
        _, stderr = process.communicate(timeout=30)
    lines = stderr.splitlines()
    assert "Traceback" not in stderr and 1 <= len(lines) <= 2, stderr[-3000:]
    assert lines[0].startswith("mitsuba-phong view: cannot accept a connection: Too many open files"), lines[0]


def fetch(url):
    try:
        with urllib.request.urlopen(url, timeout=5) as response:
            return response.read()
    except OSError:
        return b""


def low_descriptor_table():
    resource.setrlimit(resource.RLIMIT_NOFILE, (1024, resource.getrlimit(resource.RLIMIT_NOFILE)[1]))


@pytest.mark.slow  # 1,100 connections for seconds; test01-03 hold the gate's rules in the default run
def test04_the_page_loads_during_a_slowloris_and_stderr_stays_quiet(tmp_path):
    """1,100 connections without the token that each send a header line a
    second, against the viewer with a descriptor table of 1,024: the page
    still loads and stderr has no traceback (before: the page never loaded
    and accept() wrote a traceback each try)."""
    process = subprocess.Popen([sys.executable, "-m", "mitsuba_phong", "view", "sphere", "-D", "res=16",
                                "-D", "spp=1", "--port", "0", "--no-browser", "-o", str(tmp_path)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=low_descriptor_table)
    url = process.stdout.readline().strip()
    port, _ = parts(url)
    clients = []
    try:
        for _ in range(1100):
            client = socket.create_connection(("127.0.0.1", port))
            client.setblocking(False)
            with_suppressed(client.send, f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n".encode())
            clients.append(client)
        for _ in range(3):  # a line a second from each
            time.sleep(1)
            for client in clients:
                with_suppressed(client.send, b"X-Slow: 1\r\n")
            assert b"<" in fetch(url), "the page did not load during the slowloris"
    finally:
        for client in clients:
            client.close()
        process.terminate()
        _, stderr = process.communicate(timeout=60)
    assert "Traceback" not in stderr and len(stderr.splitlines()) <= 5, stderr[-3000:]


def with_suppressed(send, data):
    try:
        send(data)
    except OSError:  # the server closed it: a slow connection over the bound
        pass


# ---------------------------------------------------------------- saves

def raw_tab(url):
    """A WebSocket client on a plain socket, so that many messages go in one write."""
    import base64

    port, token = parts(url)
    client = socket.create_connection(("127.0.0.1", port), timeout=120)
    key = base64.b64encode(os.urandom(16)).decode()
    client.sendall((f"GET /ws?token={token} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                    f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                    f"Origin: http://127.0.0.1:{port}\r\n\r\n").encode())
    reply = b""
    while b"\r\n\r\n" not in reply:
        reply += client.recv(1)
    assert reply.startswith(b"HTTP/1.1 101"), reply
    return client


def frame(message: dict) -> bytes:
    """A client's text frame (masked with a zero key: the payload as it is)."""
    payload = json.dumps(message).encode()
    assert len(payload) < 126
    return bytes([0x81, 0x80 | len(payload)]) + bytes(4) + payload


def receive(client):
    """The server's next message: a dict, or ("frame", seq) for a frame."""
    def exactly(n):
        data = b""
        while len(data) < n:
            chunk = client.recv(n - len(data))
            assert chunk, "the server closed the socket"
            data += chunk
        return data

    first, length = exactly(2)
    length &= 0x7F
    if length >= 126:
        length = int.from_bytes(exactly(2 if length == 126 else 8), "big")
    payload = exactly(length)
    if first & 0x0F == 0x2:
        return ("frame", struct.unpack("<I", payload[:4])[0])
    return json.loads(payload) if first & 0x0F == 0x1 else {}


def test05_a_save_flood_is_at_most_two_saves(own_server):  # noqa: F811 (the fixture)
    """150 saves at once (one write) from one tab render and write at most
    two views (one running, one pending; before: 150 renders queued, one
    after the other); a move sent after them is answered with its frame."""
    url, _ = own_server
    client = raw_tab(url)
    try:
        client.sendall(b"".join(frame({"seq": seq, "save": True}) for seq in range(1, 151)))
        saved = []
        while not saved:
            message = receive(client)
            saved += [message] if isinstance(message, dict) and message.get("type") == "saved" else []
        client.sendall(frame({"seq": 151, "set": {"sphere.bsdf.shininess": 12.0}}))
        while (message := receive(client)) != ("frame", 151) and not (
                isinstance(message, tuple) and message[1] > 151):
            saved += [message] if isinstance(message, dict) and message.get("type") == "saved" else []
    finally:
        client.close()
    output = os.path.dirname(saved[0]["files"][0])
    assert 1 <= len(saved) <= 2, len(saved)
    assert len([f for f in os.listdir(output) if f.endswith(".xml")]) == len(saved)


class FakeSocket:
    """A tab's socket as the server's Tab sends on it."""

    def __init__(self):
        self.closed, self.frames, self.messages = False, [], []

    async def send_json(self, message):
        self.messages.append(message)

    async def send_bytes(self, data):
        self.frames.append((struct.unpack("<II", data[:8])[0], int(data[8:])))


class FakeSession:
    """Frames that say how many saves ran before them; saves that count themselves."""

    samples = 1

    def __init__(self):
        self.saves = 0

    def state(self):
        return {"controls": []}

    def set(self, values):
        return []

    def advance(self):
        return str(self.saves).encode()

    def save(self):
        self.saves += 1
        return [f"view{self.saves}.xml"]


def test06_a_healthy_tab_gets_a_frame_while_saves_are_pending():
    """Five tabs each ask 30 saves while a sixth moves a slider, all before
    the render loop takes them: the sixth tab's frame comes after at most
    one save (before: after all of them), and each tab's 30 are one save."""
    from mitsuba_phong.viewer.server import Viewer
    from mitsuba_phong.viewer.tabs import Tab as Outbox

    async def go():
        viewer = Viewer(FakeSession())
        flood = [FakeSocket() for _ in range(5)]
        healthy = FakeSocket()
        for ws in (*flood, healthy):
            viewer.tabs[ws] = Outbox(ws, None)
        for ws in flood:
            for seq in range(1, 31):
                assert viewer.receive(ws, json.dumps({"seq": seq, "save": True})) is None
        assert viewer.receive(healthy, json.dumps({"seq": 7, "set": {"k": 1}})) is None
        loop = asyncio.create_task(viewer.render_loop())
        try:
            for _ in range(3000):
                if healthy.frames and viewer.session.saves == 5 and all(
                        any(m.get("type") == "saved" for m in ws.messages) for ws in flood):
                    break
                await asyncio.sleep(0.01)
        finally:
            loop.cancel()
            viewer.worker.shutdown(wait=True)
        first = next(saves for seq, saves in healthy.frames if seq >= 7)
        assert first <= 1, f"the healthy tab's frame came after {first} saves"
        assert viewer.session.saves == 5
        assert [sum(m.get("type") == "saved" for m in ws.messages) for ws in flood] == [1] * 5
    run(go())


# ---------------------------------------------------------------- the token file, the closing line

OPENER = textwrap.dedent("""
    import os, signal, sys, webbrowser
    webbrowser.open = lambda url: True
    from mitsuba_phong.viewer.server import open_browser
    print(open_browser("http://127.0.0.1:9/?token=t0ken"), flush=True)
    sys.stdin.read()
    if sys.argv[1] == "os._exit":  # as the command line's watchdog ends it
        os._exit(1)
    if sys.argv[1] == "SIGKILL":
        os.kill(os.getpid(), signal.SIGKILL)
""")


@pytest.mark.parametrize("end", ["os._exit", "SIGKILL", "return"])
def test07_the_browsers_token_file_goes_with_the_process(tmp_path, end):
    """The 0600 file the browser opens (it carries the token) and its folder
    are gone once the process ends, by os._exit (the watchdog), SIGKILL or
    returning without the viewer's cleanup (before: they stayed)."""
    process = subprocess.Popen([sys.executable, "-c", OPENER, end], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               text=True, env={**os.environ, "TMPDIR": str(tmp_path)})
    path = process.stdout.readline().strip()
    assert os.path.dirname(os.path.dirname(path)) == str(tmp_path) and "t0ken" in open(path).read()
    assert os.stat(path).st_mode & 0o077 == 0
    process.communicate("", timeout=30)
    assert wait_for(lambda: not os.listdir(tmp_path)), os.listdir(tmp_path)


def test08_the_closing_line_after_many_saves_is_bounded(mi):
    """205 saves: the closing line says how many and where, and the first and
    last names (before: every path); one or two are listed as they were."""
    from mitsuba_phong.viewer.session import Session

    session = Session.__new__(Session)
    session.saved = [f"/out/cube_view{n}.xml" for n in range(1, 206)]
    assert session.summary() == ("saved 205 views into /out (cube_view1.xml … cube_view205.xml, "
                                 "each with its .exr and .png)")
    session.saved = session.saved[:1]
    assert session.summary() == "saved 1 view (/out/cube_view1.xml, each with its .exr and .png)"
