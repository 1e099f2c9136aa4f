"""The live viewer's update latency in a real browser: headless Debian
chromium driven by Playwright moves the shininess slider of the default
scene N times, one move every 50 ms (a drag), and the page records, for each
move, the time from the input event to the frame that includes it being
loaded into #frame (the server echoes each message's sequence number in its
frame). Target from the issue: median <= 30 ms at 512² on 2 cores. Optional:
it needs

    apt-get install chromium
    .venv/bin/pip install playwright aiohttp

and says "skipped" without them.

    .venv/bin/python benchmarks/viewer_latency.py [--smoke]
"""

import os
import statistics
import subprocess
import sys
import time

import common

import mitsuba_phong

from helpers import CHROMIUM, CHROMIUM_ARGS  # tests/ is on the path (common)


def main():
    args = common.arguments(__doc__.splitlines()[0])
    try:
        import aiohttp  # noqa: F401
        from playwright.sync_api import sync_playwright
        if not os.path.exists(CHROMIUM):
            raise FileNotFoundError(f"{CHROMIUM} (apt-get install chromium)")
    except (ImportError, FileNotFoundError) as error:
        print(f"skipped: {type(error).__name__}: {error}")
        return
    mitsuba_phong.init()
    res, moves = (128, 10) if args.smoke else (512, 100)
    server = subprocess.Popen([sys.executable, "-m", "mitsuba_phong", "view", "sphere", "-D", f"res={res}",
                               "--port", "0", "--no-browser", "-o", args.out],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        url = server.stdout.readline().strip()
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page()
            page.goto(url)
            page.wait_for_function("window.viewerStats.spp >= 16", timeout=60000)  # converged: still
            slider = page.locator('input[type=range][name="sphere.bsdf.shininess"]')
            for k in range(moves):
                slider.fill(str(300 + 5 * (k % 100)))
                time.sleep(0.05)
            page.wait_for_function(f"window.viewerStats.latencies.length >= {moves}", timeout=30000)
            latencies = page.evaluate("window.viewerStats.latencies.map(l => l.ms)")
            browser.close()
    finally:
        server.terminate()
        server.communicate()
    ordered = sorted(latencies)
    median, p90 = statistics.median(ordered), ordered[int(0.9 * (len(ordered) - 1))]
    table = common.markdown_table(
        ["resolution", "moves", "median (ms)", "p90 (ms)", "max (ms)", "target median (ms)", "met"],
        [[f"{res}²", len(ordered), f"{median:.1f}", f"{p90:.1f}", f"{ordered[-1]:.1f}", "30",
          "yes" if median <= 30 else "no"]])
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.hist(ordered, bins=30)
    ax.axvline(30, color="red", label="target median")
    ax.set_xlabel("input to frame shown (ms)")
    ax.set_ylabel("moves")
    ax.legend()
    fig.tight_layout()
    common.write_results(args, "viewer_latency", {"resolution": res, "latencies_ms": latencies,
                                                  "median_ms": median, "p90_ms": p90}, table, fig)


if __name__ == "__main__":
    main()
