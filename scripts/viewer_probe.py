"""The viewer under many clients: the figures behind docs/reliability.md's
viewer rows. Starts ``mitsuba-phong view`` (descriptor table 1,024, as a
default shell's) and measures

- slowloris: N connections without the token that each send one header
  line a second for T seconds: stderr lines and tracebacks (per 1,000
  connections), and whether the page (with the token) loads meanwhile;
- saves: one tab sends S ``{"save": true}`` at once while another moves a
  slider: the healthy tab's longest gap between frames, the saves written,
  and their bytes.

    .venv/bin/python scripts/viewer_probe.py [--connections 1100] [--seconds 20] [--saves 150] [--res 128]
"""

import argparse
import asyncio
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
import urllib.request


def start(output: str, res: int) -> tuple[subprocess.Popen, str]:
    def limit():
        resource.setrlimit(resource.RLIMIT_NOFILE, (1024, 1024))

    process = subprocess.Popen([sys.executable, "-m", "mitsuba_phong", "view", "sphere", "-D", f"res={res}",
                                "-D", "spp=4", "--port", "0", "--no-browser", "-o", output],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=limit)
    url = process.stdout.readline().decode().strip()
    if not url:
        sys.exit(f"the viewer did not start: {process.stderr.read().decode()[-2000:]}")
    return process, url


def stop(process) -> bytes:
    process.terminate()
    try:
        return process.communicate(timeout=60)[1]
    except subprocess.TimeoutExpired:
        process.kill()
        return process.communicate()[1]


def page_loads(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=3) as response:
            return response.status == 200 and b"<" in response.read()
    except OSError:
        return False


async def slowloris(url: str, connections: int, seconds: float) -> tuple[int, int]:
    """(page loads that worked, tries) while the slow connections trickle."""
    port = int(re.match(r"http://[^:]+:(\d+)/", url)[1])
    stop_at = time.monotonic() + seconds

    async def slow():
        try:
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
            writer.write(f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n".encode())
            while time.monotonic() < stop_at:
                await asyncio.sleep(1)
                writer.write(b"X-Slow: 1\r\n")
                await writer.drain()
            writer.close()
        except OSError:
            pass

    tasks = [asyncio.create_task(slow()) for _ in range(connections)]
    loads = tries = 0
    await asyncio.sleep(2)
    while time.monotonic() < stop_at - 1:
        tries += 1
        loads += await asyncio.to_thread(page_loads, url)
        await asyncio.sleep(1)
    await asyncio.gather(*tasks)
    return loads, tries


async def save_flood(url: str, saves: int) -> tuple[float, int]:
    """(the healthy tab's longest gap between frames in seconds, frames) while
    another tab's saves are pending."""
    import aiohttp

    port, token = re.match(r"http://[^:]+:(\d+)/\?token=(.+)", url).groups()
    ws_url, origin = f"ws://127.0.0.1:{port}/ws?token={token}", f"http://127.0.0.1:{port}"
    async with aiohttp.ClientSession() as session:
        flood = await session.ws_connect(ws_url, origin=origin)
        healthy = await session.ws_connect(ws_url, origin=origin)
        await flood.receive()  # its state
        for seq in range(1, saves + 1):
            await flood.send_str(json.dumps({"seq": seq, "save": True}))
        last, gap, frames, seq = time.monotonic(), 0.0, 0, 0
        end = time.monotonic() + 15  # then the move in flight waits for its frame, however long
        while time.monotonic() < end:
            seq += 1
            await healthy.send_str(json.dumps({"seq": seq, "set": {"sphere.bsdf.shininess": 2.0 + seq % 100}}))
            while True:  # until this move's frame
                message = await healthy.receive(timeout=300)
                if message.type == aiohttp.WSMsgType.BINARY:
                    now = time.monotonic()
                    gap, last, frames = max(gap, now - last), now, frames + 1
                    if int.from_bytes(message.data[:4], "little") >= seq:
                        break
        return gap, frames


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--connections", type=int, default=1100)
    parser.add_argument("--seconds", type=float, default=20)
    parser.add_argument("--saves", type=int, default=150)
    parser.add_argument("--res", type=int, default=128)
    parser.add_argument("--only", choices=("slowloris", "saves"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as output:
        if args.only != "saves":
            process, url = start(output, args.res)
            loads, tries = asyncio.run(slowloris(url, args.connections, args.seconds))
            stderr = stop(process).decode(errors="replace")
            lines = len(stderr.splitlines())
            print(f"slowloris: {args.connections} connections, {args.seconds:g} s: {lines} stderr lines "
                  f"({lines * 1000 / args.connections:.0f} per 1,000 connections), "
                  f"{stderr.count('Traceback')} tracebacks, {len(stderr.encode()) / 1e6:.1f} MB; "
                  f"the page loaded {loads} of {tries} tries")
        if args.only != "slowloris":
            process, url = start(output, args.res)
            gap, frames = asyncio.run(save_flood(url, args.saves))
            stop(process)
            files = [os.path.join(output, f) for f in os.listdir(output)]
            print(f"saves: {args.saves} at once: the healthy tab's longest frame gap {gap:.2f} s ({frames} frames); "
                  f"{len([f for f in files if f.endswith('.xml')])} views saved, "
                  f"{sum(os.path.getsize(f) for f in files) / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
