"""Shared by the benchmark scripts: timing, the machine, writing results.

Every script prints a markdown table and writes NAME.json, NAME.md and
NAME.png under benchmarks/results/ (or --out). --smoke runs tiny sizes (the
test suite does, so the scripts cannot rot)."""

import argparse
import io
import json
import os
import pathlib
import platform
import statistics
import sys
import time

HERE = pathlib.Path(__file__).parent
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
    """Write NAME.json (data + machine), NAME.md (table) and NAME.png, atomically."""
    from mitsuba_phong.rendering import atomic_write

    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    info = machine()
    text = (f"{table}\n\nMachine: {info['cpu']}, {info['cores']} cores; mitsuba {info['mitsuba']}, "
            f"drjit {info['drjit']}, {info['variant']}.\n")
    atomic_write(str(out / f"{name}.json"), lambda t: pathlib.Path(t).write_text(
        json.dumps({"machine": info, "smoke": args.smoke, **data}, indent=1)))
    atomic_write(str(out / f"{name}.md"), lambda t: pathlib.Path(t).write_text(text))
    if fig is not None:
        png = io.BytesIO()
        fig.savefig(png, dpi=80)
        atomic_write(str(out / f"{name}.png"), lambda t: pathlib.Path(t).write_bytes(png.getvalue()))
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
