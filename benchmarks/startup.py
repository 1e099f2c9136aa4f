"""Start-up: `mitsuba-phong render scenes/sphere.xml` in a fresh process, with
an empty drjit kernel cache (HOME pointed at an empty folder) and with a warm
one. Targets from the issue: <= 1.0 s cold, <= 0.6 s warm.

    .venv/bin/python benchmarks/startup.py [--smoke]
"""

import os
import subprocess
import sys
import tempfile
import time

import common

SCENE = str(common.HERE.parent / "scenes" / "sphere.xml")


def run_once(home, out, res):
    env = dict(os.environ, HOME=home)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "mitsuba_phong", "render", SCENE, "-D", f"res={res}",
                    "-o", out], env=env, check=True, capture_output=True)
    return time.perf_counter() - start


def main():
    args = common.arguments(__doc__)
    import mitsuba_phong

    mitsuba_phong.init()  # for the machine description
    res = 32 if args.smoke else 512
    with tempfile.TemporaryDirectory() as folder:
        out = os.path.join(folder, "sphere.exr")
        cold, warm = [], []
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as home:
                cold.append(run_once(home, out, res))   # empty kernel cache
                warm.append(run_once(home, out, res))   # the cache the first run filled
        imports = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            subprocess.run([sys.executable, "-c", "import mitsuba_phong; mitsuba_phong.init()"],
                           check=True, capture_output=True)
            imports.append(time.perf_counter() - start)

    def summary(runs):
        runs = sorted(runs)
        return {"median": runs[len(runs) // 2], "min": runs[0], "max": runs[-1], "runs": runs}

    results = {"cold cache": summary(cold), "warm cache": summary(warm),
               "python + import + init only": summary(imports)}
    rows = [[name, f"{r['median']:.3f}", f"{r['min']:.3f}–{r['max']:.3f}"] for name, r in results.items()]
    table = (f"`mitsuba-phong render scenes/sphere.xml` ({res}², 16 spp) in a fresh process, "
             f"seconds, median of {args.repeats}\n\n" + common.markdown_table(["case", "s", "spread"], rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(6, 2.5))
    ax.barh(list(results), [r["median"] for r in results.values()])
    ax.axvline(1.0, color="k", ls=":", lw=0.8)
    ax.axvline(0.6, color="k", ls=":", lw=0.8)
    ax.set_xlabel("seconds")
    fig.tight_layout()
    common.write_results(args, "startup", {"resolution": res, "results": results}, table, fig)


if __name__ == "__main__":
    main()
