"""Shared by the benchmark scripts: timing, the machine, writing results.

Every script prints a markdown table and writes NAME.json, NAME.md and
NAME.png under benchmarks/results/ (or --out). --smoke runs tiny sizes (the
test suite does, so the scripts cannot rot)."""

import argparse
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import time

HERE = pathlib.Path(__file__).parent
#: The load average when the benchmark started (written beside its table).
LOAD_AT_START = os.getloadavg()
sys.path.insert(0, str(HERE.parent / "tests"))  # the float64 reference lives with the tests


def arguments(description):
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--smoke", action="store_true", help="tiny sizes, to check the script runs")
    p.add_argument("--out", default=str(HERE / "results"), help="results folder")
    p.add_argument("--repeats", type=int, default=5, help="timed runs after a warm-up")
    args = p.parse_args()
    if args.smoke:
        args.repeats = 2
    return args


def timed(fn, repeats, warmup=1):
    """Median and spread (min, max) of ``repeats`` timed calls after ``warmup``
    untimed ones, in seconds; ``fn`` must finish its work (evaluate) itself."""
    for _ in range(warmup):
        fn()
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - start)
    return {"median": statistics.median(runs), "min": min(runs), "max": max(runs), "runs": runs}


def kernel_seconds() -> float:
    """Σ execution time, in seconds, of the kernels drjit ran since its kernel
    history was last read (reading clears it; ``JitFlag.KernelHistory`` on)."""
    import drjit as dr

    return sum(k.get("execution_time", 0.0) for k in dr.kernel_history()) * 1e-3


def render_alone(mi, scene_dict, spp, integrator_dict=None):
    """One timed render of a scene that has the process to itself: loaded,
    rendered once untimed (compiles the first time, else hits the kernel
    cache), timed once, dropped. A virtual call (shape, BSDF) is traced for
    every live instance of its type, so another scene alive would add its
    shapes and BSDFs to the kernel (`direct` + `diffuse` beside a
    `course_phong` scene: 766 operations instead of 488, 15% slower,
    measured once). Returns {"seconds" (wall), "operations" and
    "kernel_ms" (execution) of the largest kernel, "image" (numpy)}."""
    import drjit as dr
    import numpy as np

    scene = mi.load_dict(scene_dict)
    integrator = mi.load_dict(integrator_dict) if integrator_dict else None
    dr.eval(mi.render(scene, integrator=integrator, spp=spp))
    dr.sync_thread()
    history = dr.flag(dr.JitFlag.KernelHistory)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()  # clear
        start = time.perf_counter()
        image = mi.render(scene, integrator=integrator, spp=spp)
        dr.eval(image)
        dr.sync_thread()
        seconds = time.perf_counter() - start
        kernel = max(dr.kernel_history(), key=lambda k: k.get("operation_count", 0) or 0)
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, history)
    return {"seconds": seconds, "operations": kernel["operation_count"],
            "kernel_ms": kernel["execution_time"], "image": np.array(image)}


def machine():
    import drjit as dr
    import mitsuba as mi

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "variant": mi.variant(),
            "mitsuba": mi.__version__, "drjit": dr.__version__, "python": platform.python_version()}


def sensor(mi, res, fov=35):
    """The benchmarks' camera: the default scene's view, a res² film with a box
    filter, an independent sampler."""
    return {"type": "perspective", "fov": fov,
            "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0.6, 4.5], target=[0, 0, 0], up=[0, 1, 0]),
            "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
            "sampler": {"type": "independent"}}


def markdown_table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def write_results(args, name, data, table, fig=None):
    """Write NAME.json (data + machine), NAME.md (table + machine, and the load
    average when the script started and now: load compresses ratios towards
    1) and NAME.png (fig) under args.out, each atomically, and print the
    markdown."""
    from mitsuba_phong.io import write_report

    info = machine()
    end = os.getloadavg()
    info["load_average"] = {"start": list(LOAD_AT_START), "end": list(end)}
    shown = ", ".join(f"{v:.2f}" for v in LOAD_AT_START), ", ".join(f"{v:.2f}" for v in end)
    text = (f"{table}\n\nMachine: {info['cpu']}, {info['cores']} cores; mitsuba {info['mitsuba']}, "
            f"drjit {info['drjit']}, {info['variant']}. Load average (1, 5, 15 min): {shown[0]} at the "
            f"start, {shown[1]} at the end.\n")
    write_report(args.out, name, text, {"machine": info, "smoke": args.smoke, **data}, fig)
    print(text)


def log_axes(ax, xlabel, ylabel, xbase=10):
    """Log-log axes with labels and a legend."""
    ax.set_xscale("log", base=xbase)
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: A viewer whose every move is answered with the frame it showed first, at
#: once (no update, no render, no encoding): what the socket, the JPEG decode
#: and the drawing cost in the browser on the same cores.
FRAMES_ONLY = """
import sys
import mitsuba_phong
mitsuba_phong.init()
from mitsuba_phong.viewer import session
advance, first = session.Session.advance, []
def answer(self):
    if not first:
        first.append(advance(self))
        return first[0]
    if self.samples >= self.target_spp:
        return None
    self.samples = self.target_spp if self.samples else 1
    return first[0]
session.Session.advance, session.Session.set = answer, lambda self, values: []
from mitsuba_phong.cli import run
sys.argv[0] = "mitsuba-phong"
run()
"""


def viewer_latencies(scene, shape, res, moves, out, frames_only=False):
    """The viewer's input-to-frame latencies of ``moves`` slider moves of
    ``shape``'s shininess, one every 50 ms, on ``scene`` at ``res`` in
    headless chromium (Playwright): a list of {"ms": to the frame drawn,
    "received": to its message}, or None without chromium, playwright or
    aiohttp (said why). ``frames_only``: the server answers each move with
    its first frame (:data:`FRAMES_ONLY`)."""
    from helpers import CHROMIUM, CHROMIUM_ARGS  # tests/ is on the path (above)

    try:
        import aiohttp  # noqa: F401
        from playwright.sync_api import sync_playwright
        if not os.path.exists(CHROMIUM):
            raise FileNotFoundError(f"{CHROMIUM} (apt-get install chromium)")
    except (ImportError, FileNotFoundError) as error:
        print(f"skipped: viewer latency: {type(error).__name__}: {error}")
        return None
    command = ["-c", FRAMES_ONLY] if frames_only else ["-m", "mitsuba_phong"]
    server = subprocess.Popen([sys.executable, *command, "view", scene, "-D", f"res={res}",
                               "--port", "0", "--no-browser", "-o", out],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        url = server.stdout.readline().strip()
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page()
            page.goto(url)
            page.wait_for_function("window.viewerStats.spp >= 16", timeout=120000)  # converged: still
            slider = page.locator(f'input[type=range][name="{shape}.bsdf.shininess"]')
            for k in range(moves):
                slider.fill(str(300 + 5 * (k % 100)))
                time.sleep(0.05)
            page.wait_for_function(f"window.viewerStats.latencies.length >= {moves}", timeout=60000)
            latencies = page.evaluate("window.viewerStats.latencies.map(l => ({ms: l.ms, received: l.received}))")
            browser.close()
    finally:
        server.terminate()
        server.communicate()
    return latencies
