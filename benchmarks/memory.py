"""Memory: `mitsuba-phong render` at 3840×2160, 64 spp, peak resident memory
of the process (target: within 6 GB), against single-pass renders of growing
wavefronts to show what the pass splitting saves.

    .venv/bin/python benchmarks/memory.py [--smoke]
"""

import os
import subprocess
import sys
import tempfile
import time

import common

SCENE = str(common.HERE.parent / "scenes" / "sphere.xml")
SINGLE_PASS = """
import sys, mitsuba_phong
mi = mitsuba_phong.init()
from mitsuba_phong.rendering import render
from mitsuba_phong.memory import MAX_ELEMENTS
import drjit as dr
scene = mi.load_file(sys.argv[1], res=sys.argv[2])
dr.eval(render(scene, spp=int(sys.argv[3]), max_lanes=MAX_ELEMENTS))  # one pass, however large
"""


def peak_rss(command):
    """(seconds, peak RSS in GB) of a child process."""
    start = time.perf_counter()
    with subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) as child:
        errors = child.stderr.read().decode()  # to its end: a full pipe would stall the child
        _, status, usage = os.wait4(child.pid, 0)
        child.returncode = os.waitstatus_to_exitcode(status)  # reaped here, not by Popen
    if status != 0:
        raise RuntimeError(f"{command} failed with status {status}: {errors[-2000:]}")
    return time.perf_counter() - start, usage.ru_maxrss / 2 ** 20  # KB -> GB


def main():
    args = common.arguments(__doc__)
    import mitsuba_phong

    mitsuba_phong.init()
    width, height, spp = (320, 180, 4) if args.smoke else (3840, 2160, 64)
    with tempfile.TemporaryDirectory() as folder:
        out = os.path.join(folder, "big.exr")
        # sphere.xml at width × height (its film is square: res sets both)
        wide = os.path.join(folder, "sphere_wide.xml")
        with open(SCENE) as f, open(wide, "w") as g:
            g.write(f.read().replace('name="width" value="$res"', f'name="width" value="{width}"')
                    .replace('name="height" value="$res"', f'name="height" value="{height}"')
                    .replace("meshes/", str(common.HERE.parent / "scenes" / "meshes") + "/"))
        cli = [sys.executable, "-m", "mitsuba_phong", "render", wide, "--spp", str(spp), "-o", out]
        pixels = width * height
        seconds, gb = peak_rss(cli)
        rows = [[f"CLI, {width}×{height}, {spp} spp, passes of ≤ 2^23 lanes", f"{pixels * spp / 1e6:.0f}",
                 f"{seconds:.1f}", f"{gb:.2f}"]]
        results = {"cli": {"pixels": pixels, "spp": spp, "seconds": seconds, "peak_rss_gb": gb}}
        single = []
        for lanes_log2 in ([16, 18] if args.smoke else [22, 23, 24, 25]):
            res = int((2 ** lanes_log2 / 4) ** 0.5)
            seconds, gb = peak_rss([sys.executable, "-c", SINGLE_PASS, SCENE, str(res), "4"])
            single.append({"lanes": res * res * 4, "seconds": seconds, "peak_rss_gb": gb})
            rows.append([f"one pass, {res}², 4 spp", f"{res * res * 4 / 1e6:.1f}", f"{seconds:.1f}",
                         f"{gb:.2f}"])
        results["single_pass"] = single
    table = ("Peak resident memory of a fresh process (RSS)\n\n"
             + common.markdown_table(["render", "million lanes", "s", "peak RSS (GB)"], rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.plot([s["lanes"] / 1e6 for s in single], [s["peak_rss_gb"] for s in single], "o-",
            label="one pass")
    ax.axhline(results["cli"]["peak_rss_gb"], color="C1", ls="--",
               label=f"CLI in passes, {results['cli']['pixels'] * spp / 1e6:.0f} M lanes")
    ax.set_xlabel("million lanes in the pass")
    ax.set_ylabel("peak RSS (GB)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    common.write_results(args, "memory", results, table, fig)


if __name__ == "__main__":
    main()
