"""`mitsuba-phong view`: the server over real sockets (its security checks,
the validation gate, coalescing, malformed and random messages, saving), then
the page in a real browser (Debian's chromium through Playwright; skipped
with a message where either is missing)."""

import asyncio
import contextlib
import json
import os
import pathlib
import re
import struct
import subprocess
import sys
import urllib.error
import urllib.request

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import helpers as h
from helpers import CHROMIUM, CHROMIUM_ARGS

aiohttp = pytest.importorskip("aiohttp", reason="the viewer needs aiohttp (pip install 'mitsuba-phong[view]')")

SHININESS = "sphere.bsdf.shininess"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A viewer of the default scene at 64², 4 spp; (URL, output folder)."""
    output = tmp_path_factory.mktemp("saves")
    process = subprocess.Popen([sys.executable, "-m", "mitsuba_phong", "view", "sphere", "-D", "res=64",
                                "-D", "spp=4", "--port", "0", "--no-browser", "-o", str(output)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    url = process.stdout.readline().strip()
    assert url, process.stderr.read()
    yield url, output
    process.terminate()
    process.communicate(timeout=10)


def parts(url):
    match = re.fullmatch(r"http://127\.0\.0\.1:(\d+)/\?token=([\w-]+)", url)
    assert match, url
    return int(match[1]), match[2]


def get(url, **headers):
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers), timeout=10) as response:
            return response.status, response.read()
    except urllib.error.HTTPError as error:
        return error.code, error.read()


class Tab:
    """A WebSocket client as the page is one: messages in, JSON and frames out."""

    def __init__(self, url, origin=None, token=None):
        port, own = parts(url)
        self.ws_url = f"ws://127.0.0.1:{port}/ws?token={own if token is None else token}"
        self.origin = origin or f"http://127.0.0.1:{port}"
        self.seq = 0

    async def __aenter__(self):
        self.session = aiohttp.ClientSession()
        self.ws = await self.session.ws_connect(self.ws_url, origin=self.origin)
        return self

    async def __aexit__(self, *exc):
        await self.ws.close()
        await self.session.close()

    async def send(self, **message):
        self.seq += 1
        await self.ws.send_str(json.dumps({"seq": self.seq, **message}))
        return self.seq

    async def until(self, done, timeout=30):
        """Messages (dicts; frames as {"frame": seq, "spp": n}) until ``done(message)``."""
        seen = []
        async with asyncio.timeout(timeout):
            while True:
                message = await self.ws.receive()
                if message.type == aiohttp.WSMsgType.BINARY:
                    seq, spp = struct.unpack("<II", message.data[:8])
                    item = {"frame": seq, "spp": spp, "jpeg": message.data[8:]}
                elif message.type == aiohttp.WSMsgType.TEXT:
                    item = json.loads(message.data)
                else:
                    item = {"closed": message.type.name}
                seen.append(item)
                if done(item):
                    return seen
                # a closed socket ends the wait as a failure, unless it was the aim
                assert "closed" not in item, f"the socket closed while waiting: {seen[-3:]}"


def value(state, key):
    return next(c["value"] for c in state["controls"] if c["key"] == key)


def run(coroutine):
    """The coroutine to its end, in a thread of its own: the browser tests'
    Playwright keeps an event loop running in this one."""
    import concurrent.futures

    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coroutine).result()


def test01_url_and_assets(server):
    url, _ = server
    port, _ = parts(url)
    status, body = get(url)
    assert status == 200 and b'id="frame"' in body
    assert get(f"http://127.0.0.1:{port}/static/viewer.js")[0] == 200
    # only its own files: no traversal, no other path
    for path in ("/static/../server.py", "/static/%2e%2e/server.py", "/static/index.html/..",
                 "/server.py", "/static/", "/../../etc/passwd"):
        assert get(f"http://127.0.0.1:{port}{path}")[0] == 404, path


def test02_host_token_origin(server):
    url, _ = server
    port, token = parts(url)
    # DNS rebinding: a name that resolves here, but is not this server's
    status, body = get(url, Host=f"evil.example:{port}")
    assert status == 421 and token not in body.decode()  # the refusal does not hand out the token
    assert get(f"http://127.0.0.1:{port}/")[0] == 403  # no token
    assert get(f"http://127.0.0.1:{port}/?token=wrong")[0] == 403

    async def refused(**kw):
        with pytest.raises(aiohttp.WSServerHandshakeError) as error:
            async with Tab(url, **kw):
                pass
        return error.value.status

    assert run(refused(origin="http://evil.example")) == 403
    assert run(refused(origin=f"http://evil.example:{port}")) == 403
    assert run(refused(token="wrong")) == 403


def test03_bad_value_refused_previous_kept(server):
    """A refused value: one line to the tab that sent it (not to another tab),
    and the previous value kept."""
    async def go():
        async with Tab(server[0]) as tab, Tab(server[0]) as other:
            state = (await tab.until(lambda m: m.get("type") == "state"))[-1]
            await other.until(lambda m: m.get("type") == "state")
            before = value(state, SHININESS)
            await tab.send(set={SHININESS: -1})
            seen = await tab.until(lambda m: m.get("type") == "state")
            errors = [m["message"] for m in seen if m.get("type") == "error"]
            assert errors == ["course_phong: 'shininess' must be a finite number >= 0 and <= 1e+06, got -1.0"]
            assert value(seen[-1], SHININESS) == before
            seen_by_other = await other.until(lambda m: m.get("type") == "state")
            assert not [m for m in seen_by_other if m.get("type") == "error"]
            await tab.send(set={"sphere.bsdf.nothing": 1})
            seen = await tab.until(lambda m: m.get("type") == "error")
            assert seen[-1]["message"].startswith("unknown parameter 'sphere.bsdf.nothing'; the scene's parameters: ")
            await tab.send(switch={"sphere.bsdf.lobe": "gauss"})
            seen = await tab.until(lambda m: m.get("type") == "error")
            assert seen[-1]["message"] == "switch 'sphere.bsdf.lobe' must be one of phong, blinn_phong, got 'gauss'"
    run(go())


def test04_malformed_oversized_and_fuzz(server):
    """A small derandomized fuzz: random JSON messages, each answered or
    ignored, never ending the server, which then still renders for a new tab."""
    json_values = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
                               lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=8), c, max_size=3),
                               max_leaves=6)
    messages = st.dictionaries(st.sampled_from(["seq", "set", "switch", "view", "split", "x"]), json_values,
                               max_size=3) | json_values
    url = server[0]

    @settings(max_examples=3, derandomize=True, deadline=None, suppress_health_check=list(HealthCheck))
    @given(st.lists(messages, min_size=20, max_size=20))
    def fuzz(batch):
        async def go():
            async with Tab(url) as tab:
                for message in batch:
                    await tab.ws.send_str(json.dumps(message))
                await tab.ws.send_str("{not json")
                seen = await tab.until(lambda m: "malformed" in m.get("message", ""))
                assert all("\n" not in m.get("message", "") for m in seen)
        run(go())

    fuzz()

    async def oversized():
        async with Tab(url) as tab:
            await tab.ws.send_str(json.dumps({"seq": 1, "set": {SHININESS: "x" * 100_000}}))
            await tab.until(lambda m: "closed" in m)  # that tab only

    run(oversized())

    async def unforeseen():  # a split whose switch is a list: one line, then frames as before
        async with Tab(url) as tab:
            await tab.send(split={"switch": ["a"], "choice": "x"})
            seen = await tab.until(lambda m: m.get("type") == "error")
            assert "\n" not in seen[-1]["message"]
            seq = await tab.send(set={SHININESS: 48})
            await tab.until(lambda m: m.get("frame", 0) >= seq)

    run(unforeseen())

    async def still_serving():
        async with Tab(url) as tab:
            await tab.send(set={SHININESS: 32})
            await tab.until(lambda m: m.get("frame") == 1)
    run(still_serving())


def test05_two_tabs_and_coalescing(server):
    """50 updates sent at once render far fewer frames (they coalesce), the
    last frame includes the last update, and the other tab sees its value."""
    async def go():
        async with Tab(server[0]) as a, Tab(server[0]) as b:
            await a.until(lambda m: m.get("type") == "state")
            await b.until(lambda m: m.get("type") == "state")
            for k in range(50):
                await a.send(set={SHININESS: 10.0 + k})
            seen = await a.until(lambda m: m.get("frame") == 50)
            moving = [m for m in seen if "frame" in m and m["frame"] < 50]
            assert len(moving) < 25, len(moving)
            # (until fails if b's socket closes before)
            await b.until(lambda m: m.get("type") == "state" and value(m, SHININESS) == 59.0)
    run(go())


def read_exr(path):
    import OpenEXR

    with OpenEXR.File(str(path)) as exr:
        return {name: np.array(channel.pixels) for name, channel in exr.channels().items()}


def test05b_shading_switch(server):
    """The course integrator's shading is a switch: "vertex" on the default
    scene's sphere (not a mesh) is refused in one line and the server goes on
    rendering; "flat" renders."""
    async def go():
        async with Tab(server[0]) as tab:
            state = (await tab.until(lambda m: "switches" in m))[-1]
            assert state["switches"]["integrator.shading"] == {"choices": ["pixel", "vertex", "flat"],
                                                               "value": "pixel"}
            await tab.send(switch={"integrator.shading": "vertex"})
            seen = await tab.until(lambda m: "needs triangle meshes" in m.get("message", ""))
            assert seen[-1]["message"].startswith("switch 'integrator.shading' = 'vertex': course: ")
            assert "\n" not in seen[-1]["message"]
            seq = await tab.send(switch={"integrator.shading": "flat"})
            await tab.until(lambda m: m.get("frame", 0) >= seq)
    run(go())


def test06_save_and_render_again(server, tmp_path):
    """Save writes the XML, EXR and PNG into the output folder; the XML
    rendered by the command line gives the same image bit for bit: both are
    rendering.render with seed 0 of the same scene (box filter, independent
    sampler, 4 spp: a power of two, so reproducible; see rendering.render)."""
    url, output = server

    async def go():
        async with Tab(url) as tab:
            await tab.until(lambda m: m.get("type") == "state")
            await tab.send(set={SHININESS: 77.0, "sphere.bsdf.diffuse_reflectance.value": [0.1, 0.5, 0.2]})
            await tab.send(save=True)
            return (await tab.until(lambda m: m.get("type") == "saved"))[-1]["files"]

    files = run(go())
    assert [os.path.dirname(f) for f in files] == [str(output)] * 3
    assert [os.path.splitext(f)[1] for f in files] == [".xml", ".exr", ".png"]
    assert 'name="shininess" value="77"' in open(files[0]).read()
    assert not [f for f in os.listdir(output) if f.startswith(".")]  # no temporary left
    again = tmp_path / "again.exr"
    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "render", files[0], "-o", str(again)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    saved, rendered = read_exr(files[1]), read_exr(again)
    assert saved.keys() == rendered.keys()
    for name in saved:
        assert np.array_equal(saved[name], rendered[name]), name


def test06b_stopping_says_what_was_saved(tmp_path):
    """SIGTERM ends the viewer with exit status 143 and one line naming the
    views saved (not "no output written")."""
    import signal

    process = subprocess.Popen([sys.executable, "-m", "mitsuba_phong", "view", "sphere", "-D", "res=16",
                                "-D", "spp=1", "--port", "0", "--no-browser", "-o", str(tmp_path)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    url = process.stdout.readline().strip()

    async def go():
        async with Tab(url) as tab:
            await tab.send(save=True)
            return (await tab.until(lambda m: m.get("type") == "saved"))[-1]["files"]

    files = run(go())
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 143
    assert stderr.strip().splitlines()[-1] == (f"mitsuba-phong: interrupted by SIGTERM; saved 1 view "
                                               f"({files[0]}, each with its .exr and .png)")


def test07_command_line_errors(tmp_path):
    for argv, message in [(["--port", "70000"], "--port must be from 0 (a free port) to 65535, got 70000"),
                          (["-o", "/proc/version/x"], "output folder '/proc/version/x': '/proc/version' is a file, not a folder")]:
        result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "view", "sphere", "--no-browser", *argv],
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 1 and result.stderr == f"mitsuba-phong: error: {message}\n"


# ---------------------------------------------------------------- in a real browser

@pytest.fixture(scope="module")
def page(server):
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"browser tests need {CHROMIUM} (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="browser tests need playwright (pip install playwright)")
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page()
        page.goto(server[0])
        page.wait_for_function("window.viewerStats.spp >= 4", timeout=30000)
        yield page
        browser.close()


def pixels(page):
    """The frame as shown, from a screenshot of #frame."""
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.locator("#frame").screenshot())).convert("RGB"), dtype=float)


def settle(page):
    """Wait for a frame that includes every message the page sent, of 4 or
    more samples (the state may come before or after it: once the moves stop)."""
    page.wait_for_function("window.viewerStats.seq === window.viewerStats.sent && window.viewerStats.spp >= 4",
                           timeout=30000)


def test08_browser_shininess_moves_highlight(page):
    slider = page.locator(f'input[type=range][name="{SHININESS}"]')
    slider.fill("0")  # shininess 1: a broad highlight
    settle(page)
    broad = pixels(page)
    slider.fill("1000")  # 4096: a pin-point one
    settle(page)
    sharp = pixels(page)
    assert page.locator(f'input[type=number][name="{SHININESS}"]').input_value() == "4096"
    # the broad lobe brightens much of the sphere: many pixels change by more
    # than 30 levels (JPEG noise at quality 90 is a few) and all get brighter
    changed = np.abs(broad - sharp).sum(-1) > 30
    assert changed.mean() > 0.05 and (broad - sharp)[changed].sum() > 0
    assert page.evaluate("window.viewerStats.errors") == []


def test09_browser_orbit(page):
    before = page.evaluate("window.viewerStats.state.controls.find(c => c.kind === 'camera').value")
    box = page.locator("#frame").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 40, y, steps=4)
    page.mouse.up()
    page.wait_for_function(f"window.viewerStats.state.controls.find(c => c.kind === 'camera').value[0] != {before[0]}",
                           timeout=20000)
    page.wait_for_function("window.viewerStats.seq === window.viewerStats.sent", timeout=20000)  # all applied
    after = page.evaluate("window.viewerStats.state.controls.find(c => c.kind === 'camera').value")
    # an orbit keeps the distance to the target (here the origin): the page
    # rotates in double precision, and each move's position comes back through
    # the float32 transform, rounded there (half an ulp a coordinate, 2^-24
    # relative): at most 8 moves (the 4 mouse steps, with margin), 8 ulps each
    moves, ulps = 8, 8
    assert abs(np.linalg.norm(after) - np.linalg.norm(before)) <= moves * ulps * 2.0 ** -24 * np.linalg.norm(before)
    fields = page.locator('input[type=number][name="camera.to_world"]')
    assert fields.count() == 3
    page.wait_for_function("Math.abs(Number(document.querySelector('input[name=\"camera.to_world\"]').value) - "
                           "window.viewerStats.state.controls.find(c => c.kind === 'camera').value[0]) < 1e-4",
                           timeout=20000)  # the number fields follow the server's state


def test10_browser_term_view_split_and_switch(page):
    page.locator('input[name="view"][value="normal"]').check()
    page.wait_for_function("window.viewerStats.state.view === 'normal'", timeout=20000)
    settle(page)
    normal = pixels(page)
    h, w, _ = normal.shape
    # the normal view shows 0.5·(N + 1): the sphere's centre faces the camera (blue-ish)
    assert normal[h // 2, w // 2, 2] > normal[h // 2, w // 2, 0] + 30
    page.locator('input[name="view"][value="colour"]').check()
    page.locator("#split").select_option(label="sphere.bsdf.specular_mode = metal")
    page.wait_for_function("window.viewerStats.state.split !== null", timeout=20000)
    settle(page)
    split = pixels(page)
    # the white dividing line (765 summed; JPEG blurs it a little), brighter
    # than anything else in the frame (the sky sums to ~500)
    assert np.all(split[:, split.shape[1] // 2 - 1:split.shape[1] // 2 + 2].sum(-1).max(axis=1) > 650)
    page.locator("#split").select_option(value="")
    page.locator('select[name="sphere.bsdf.lobe"]').select_option("blinn_phong")
    page.wait_for_function("window.viewerStats.state.switches['sphere.bsdf.lobe'].value === 'blinn_phong'",
                           timeout=20000)
    assert page.locator("#busy").is_hidden()
    assert page.evaluate("window.viewerStats.errors") == []


def test11_browser_save(page, server, tmp_path):
    page.locator("#save").click()
    page.wait_for_function("window.viewerStats.saved !== null", timeout=30000)
    files = page.evaluate("window.viewerStats.saved")
    assert all(os.path.dirname(f) == str(server[1]) and os.path.isfile(f) for f in files)
    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "render", files[0],
                             "-o", str(tmp_path / "again.exr")], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert np.array_equal(read_exr(files[1])["RGB"], read_exr(tmp_path / "again.exr")["RGB"])


def test12_listening_everywhere_answers_to_this_machine_only():
    """--host 0.0.0.0: the loopback names and this machine's own name and
    addresses are accepted Hosts (a browser on another machine uses one of
    them); any other name is still refused (DNS rebinding)."""
    import socket

    from mitsuba_phong.viewer.server import Viewer

    viewer = Viewer(session=None, host="0.0.0.0")
    viewer.port = 8123
    hosts = viewer.allowed_hosts()
    assert {"127.0.0.1:8123", "localhost:8123", f"{socket.gethostname()}:8123"} <= hosts
    assert "evil.example:8123" not in hosts and "127.0.0.1:8124" not in hosts
    assert Viewer(session=None).allowed_hosts() == {"127.0.0.1", "localhost", "[::1]"}  # not bound yet: no port


def test13_a_term_view_of_the_split_uses_the_split_integrator(mi, tmp_path):
    """Split by an integrator option (falloff): in a term view the right half
    is the split scene's integrator with that term, not the view's."""
    from mitsuba_phong.display import SRGB
    from mitsuba_phong.scene import SceneFile
    from mitsuba_phong.viewer.session import Session

    session = Session(SceneFile("sphere", {"res": "16", "spp": "1"}), SRGB, str(tmp_path))
    session.set_split({"switch": "integrator.falloff", "choice": "inverse_square"})
    session.set_view("diffuse")
    left = np.array(session.render_pass(session.scene, 1, 0))
    right = np.array(session.render_pass(session.split_scene, 1, 0))
    # the same diffuse term, divided by π·d² (d ≈ 6 from the light): clearly apart
    assert np.abs(left - right).max() > 0.1


# ---------------------------------------------------------------- no client can stall or kill it

@pytest.fixture
def own_server(tmp_path, request):
    """A viewer of the default scene (4 spp, 64² or the test's ``res`` mark)
    whose stderr the test reads: (URL, process)."""
    res = request.node.get_closest_marker("res").args[0] if request.node.get_closest_marker("res") else 64
    process = subprocess.Popen([sys.executable, "-m", "mitsuba_phong", "view", "sphere", "-D", f"res={res}",
                                "-D", "spp=4", "--port", "0", "--no-browser", "-o", str(tmp_path)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    url = process.stdout.readline().strip()
    assert url, process.stderr.read()
    yield url, process
    if process.poll() is None:
        process.terminate()
        process.communicate(timeout=30)


def stalled_tab(url):
    """A WebSocket client that completes its handshake and then never reads
    (a stopped browser): a small receive buffer, so that it fills soon."""
    import base64
    import socket

    port, token = parts(url)
    client = socket.socket()
    client.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    client.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    client.sendall((f"GET /ws?token={token} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                    f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                    f"Origin: http://127.0.0.1:{port}\r\n\r\n").encode())
    assert client.recv(12) == b"HTTP/1.1 101", "no WebSocket handshake"
    return client


@pytest.mark.slow  # 14 s: in CI's slow run (.ci/run)
@pytest.mark.res(512)
def test14_a_stalled_tab_slows_no_other_and_is_dropped(own_server):
    """While one tab stops reading, another moves a slider for 8 s and gets
    the frame of every move (before: the render loop waited on the stalled
    tab's send, and every tab froze for good once the stalled connection's
    buffers were full: frames of 512² fill them within a second or two);
    the stalled tab is dropped (its connection aborted) once a send to it
    has waited STALLED seconds, long before the server's 30 s heartbeat."""
    import time

    from mitsuba_phong.viewer.tabs import STALLED

    url, _ = own_server
    stalled = stalled_tab(url)

    async def go():
        async with Tab(url) as tab:
            await tab.until(lambda m: m.get("type") == "state")
            start, moves = time.monotonic(), 0
            while time.monotonic() - start < STALLED + 3:
                seq = await tab.send(set={SHININESS: 2.0 + moves % 500})
                await tab.until(lambda m: m.get("frame", 0) >= seq, timeout=20)
                moves += 1
            return moves
    assert run(go()) > 50
    time.sleep(STALLED + 1)  # the send to the stalled tab that the moves left waiting times out
    stalled.settimeout(15)  # under the heartbeat's 30 s: a tab still connected times out here
    received = 0
    try:
        with contextlib.suppress(ConnectionResetError):  # an aborted connection may reset
            while chunk := stalled.recv(1 << 16):  # what was buffered, then the end
                received += len(chunk)
    except TimeoutError:
        pytest.fail(f"the stalled tab was not dropped (it had been sent {received} bytes)")
    finally:
        stalled.close()
    assert received > 0


def test15_hostile_messages_and_requests_are_one_line(own_server):
    """A message nested too deeply for the JSON parser, huge numbers and
    wrong types get one line each and the tab keeps working; malformed HTTP
    requests are answered 400 and the terminal shows no traceback."""
    import socket

    url, process = own_server
    port, _ = parts(url)

    async def go():
        async with Tab(url) as tab:
            await tab.until(lambda m: m.get("type") == "state")
            await tab.ws.send_str("[" * 30000 + "]" * 30000)
            seen = await tab.until(lambda m: m.get("type") == "error")
            assert seen[-1]["message"] == "malformed message (nested too deeply)"
            for message in ({"seq": 1, "set": {SHININESS: 10 ** 400}}, {"seq": 2, "view": {"a": [1]}},
                            {"seq": 3, "split": {"switch": {}, "choice": 1}}, {"seq": 4, "switch": {"x": None}}):
                await tab.ws.send_str(json.dumps(message))
                seen = await tab.until(lambda m: m.get("type") == "error")
                assert "\n" not in seen[-1]["message"]
            seq = await tab.send(set={SHININESS: 48})
            await tab.until(lambda m: m.get("frame", 0) >= seq)
    run(go())
    for payload in (b"GARBAGE\r\n\r\n", f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Length: -5\r\n\r\n".encode(),
                    b"GET /" + b"a" * 10000 + b" HTTP/1.1\r\n\r\n"):
        with socket.create_connection(("127.0.0.1", port)) as client:
            client.sendall(payload)
            assert client.recv(64).startswith((b"HTTP/1.0 400", b"HTTP/1.1 400"))
    process.terminate()
    _, stderr = process.communicate(timeout=30)
    assert "Traceback" not in stderr, stderr
    assert all(line.startswith("mitsuba-phong") for line in stderr.splitlines() if line.strip()), stderr


def test16_save_checks_pixels_and_switches_leave_nothing_half_done(mi, tmp_path):
    """Save runs the finite-pixel check of `render` (Mitsuba's diffuse at NaN:
    no EXR at the save's name, the pair for inspection); a switch that the
    split view cannot follow is refused whole (before: the switch stayed,
    and Save wrote it)."""
    from mitsuba_phong import io
    from mitsuba_phong.display import SRGB
    from mitsuba_phong.scene import SceneFile
    from mitsuba_phong.viewer.session import Session

    nan = tmp_path / "nan.xml"
    nan.write_text((pathlib.Path(mitsuba_phong_scenes()) / "sphere.xml").read_text().replace(
        '<bsdf type="course_phong">', '<bsdf type="diffuse"><rgb name="reflectance" value="nan, 0, 0"/></bsdf>'
        '<!--').replace('</bsdf>\n    </shape>', '-->\n    </shape>'))
    session = Session(SceneFile(str(nan), {"res": "8", "spp": "1"}), SRGB, str(tmp_path / "saves"))
    with pytest.raises(io.BadPixels, match="pixels are not finite"):
        session.save()
    assert sorted(os.listdir(tmp_path / "saves")) == ["nan_view1.nonfinite.exr", "nan_view1.nonfinite.png"]

    model = tmp_path / "model.xml"
    model.write_text((pathlib.Path(mitsuba_phong_scenes()) / "sphere.xml").read_text().replace(
        '<bsdf type="course_phong">', '<bsdf type="shading_model"><string name="model" value="course_phong"/>'))
    session = Session(SceneFile(str(model), {"res": "8", "spp": "1"}), SRGB, str(tmp_path))
    session.set_split({"switch": "sphere.bsdf.specular_mode", "choice": "metal"})
    with pytest.raises(ValueError, match="switch 'sphere.bsdf.model' = 'toon': unknown switch 'sphere.bsdf.specular_mode'"):
        session.switch("sphere.bsdf.model", "toon")
    assert session.switches()["sphere.bsdf.model"]["value"] == "course_phong"
    assert session.split == {"switch": "sphere.bsdf.specular_mode", "choice": "metal"}
    assert 'value="course_phong"' in io_text(session)


def mitsuba_phong_scenes():
    from mitsuba_phong import bundled

    return bundled.SCENES


def io_text(session):
    return session.saved_file().xml()


def test17_addresses_for_every_family_and_port(monkeypatch):
    """IPv6 addresses in brackets, port 80 without a port (as browsers send
    Host and Origin there); an empty --host is refused; the browser is
    handed a file only this user can read, not the token on its command line."""
    from mitsuba_phong.viewer import server

    viewer = server.Viewer(session=None, host="::1", token="t0ken")
    viewer.port = 8123
    assert viewer.url() == "http://[::1]:8123/?token=t0ken" and "[::1]:8123" in viewer.allowed_hosts()
    viewer = server.Viewer(session=None, host="127.0.0.1", token="t0ken")
    viewer.port = 80
    assert viewer.url() == "http://127.0.0.1/?token=t0ken" and {"127.0.0.1", "127.0.0.1:80"} <= viewer.allowed_hosts()
    opened = []
    monkeypatch.setattr("webbrowser.open", opened.append)
    path = server.open_browser(viewer.url())
    assert len(opened) == 1 and "t0ken" not in opened[0] and opened[0] == pathlib.Path(path).as_uri()
    assert os.stat(path).st_mode & 0o077 == 0 and "t0ken" in pathlib.Path(path).read_text()
    server.remove_opened()  # as the viewer's end does (or the reaper, however the process ends)
    assert not os.path.exists(os.path.dirname(path))
    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "view", "sphere", "--no-browser", "--host", ""],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and "--host must be an address or a name" in result.stderr


def test18_a_models_error_in_a_frame_is_one_line_naming_it(tmp_path):
    """A model whose code fails while the frame's kernel is traced (inside
    the course integrator's branch over packets, which drjit wraps in an
    error of its own): the tab gets one line that names the model's error,
    not drjit's "(see above)", and the server keeps serving."""
    script = h.model_file(tmp_path, "broken", "return {}['k']")
    process = subprocess.Popen([sys.executable, "-m", "mitsuba_phong", "view", "sphere", "-D", "res=16",
                                "--models", str(script), "--model", "broken", "--port", "0", "--no-browser",
                                "-o", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = process.stdout.readline().strip()
        assert url, process.stderr.read()

        async def errors():
            async with Tab(url) as tab:
                return [m for m in await tab.until(lambda m: m.get("type") == "error") if m.get("type") == "error"]

        message = run(errors())[-1]["message"]
        assert message.startswith("render failed: ") and "KeyError: 'k'" in message and "see above" not in message
        assert process.poll() is None
    finally:
        process.terminate()
        process.communicate(timeout=30)
