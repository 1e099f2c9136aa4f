"""What a 40k-triangle mesh costs: the bundled `jerry` (Keenan Crane's Jerry
the Ogre, 39,856 triangles, textured) against the bundled `sphere` (Mitsuba's
analytic sphere), side by side in one run, at 512²; and Jerry in the
gallery's gold without the colour map, to tell the mesh's cost from the
texture's:

- mesh load: Mitsuba's PLY loader on scenes/meshes/jerry.ply, and its OBJ
  loader on the lecture's bs_rest.obj where ../shared/data/jerry/ has it;
- scene load: `mitsuba_phong.load` (parse, check, Mitsuba's loaders, the
  loaded scene's checks; for Jerry also the 1024² JPEG colour map);
- first render: a fresh process's first 16-spp render (trace, kernel cache
  lookup, BVH, run; the kernel cache warm), and its second (the same kernel);
- frozen sweep frame: a shininess sweep of 32 frames at 1 spp through one
  `dr.freeze` recording (`mitsuba_phong.sweep`), ms per frame and wall / Σ kernel;
- viewer latency: headless chromium moves the shininess slider 100 times
  (as benchmarks/viewer_latency.py does), from input to frame shown; skipped
  without chromium and playwright (and for the gold Jerry, not a bundled scene).

Each scene is measured with no other scene alive (a live scene inflates
another's kernel), the scenes in turn within each round (the viewers one
after the other). The load average is printed with the table: other users
of the machine slow every figure, the ratios less.

    .venv/bin/python benchmarks/jerry.py [--smoke]
"""

import gc
import json
import statistics
import subprocess
import sys
import time

import common
import drjit as dr

import mitsuba_phong

OBJ = common.HERE.parent.parent / "shared" / "data" / "jerry" / "bs_rest.obj"
#: label -> (the bundled scene, and the shape whose shininess the viewer
#: moves; None: not in the viewer). "jerry, gold" is Jerry without his colour
#: map (the gallery's gold), to tell the mesh's cost from the texture's.
SCENES = {"sphere": ("sphere", "sphere"), "jerry": ("jerry", "jerry"), "jerry, gold": ("jerry", None)}
FIRST_RENDER = """
import json, sys, time
t0 = time.perf_counter()
import drjit as dr, mitsuba_phong
mi = mitsuba_phong.init()
sys.path.insert(0, sys.argv[3])
from jerry import load  # this file
t1 = time.perf_counter()
scene = load(sys.argv[1], int(sys.argv[2]))
t2 = time.perf_counter()
times = []
for _ in range(2):
    start = time.perf_counter()
    dr.eval(mi.render(scene, spp=16))
    dr.sync_thread()
    times.append(time.perf_counter() - start)
print(json.dumps({"startup": t1 - t0, "load": t2 - t1, "first": times[0], "second": times[1]}))
"""


def load(label, res, spp=None):
    """The scene of ``label`` (:data:`SCENES`) at res², through the lab's loader."""
    from mitsuba_phong.gallery import GOLD, jerry_scene

    defines = {"res": res} if spp is None else {"res": res, "spp": spp}
    if label == "jerry, gold":
        return jerry_scene(colour=GOLD, **defines)
    return mitsuba_phong.load(SCENES[label][0], **defines)


def first_render(label, res):
    """FIRST_RENDER's times (s) of one fresh process."""
    out = subprocess.run([sys.executable, "-c", FIRST_RENDER, label, str(res), str(common.HERE)],
                         capture_output=True, text=True, check=True, timeout=300).stdout
    return json.loads(out.strip().splitlines()[-1])


def scene_load(label, res):
    """Seconds of one load through the lab's loader (the scene then dropped)."""
    start = time.perf_counter()
    load(label, res)
    seconds = time.perf_counter() - start
    gc.collect()
    return seconds


def sweep_frame(label, res, frames):
    """(ms per frame, wall / Σ kernel) of one whole shininess sweep of the
    scene alone in the process, after an untimed one (which records)."""
    from mitsuba_phong.sweep import sweep

    scene = load(label, res, spp=1)
    values = [2.0 ** (10 * i / frames) for i in range(frames)]
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    for _ in ("recording", "timed"):
        dr.kernel_history()
        start = time.perf_counter()
        for _, image in sweep(scene, "shininess", values):
            dr.eval(image)
        wall = time.perf_counter() - start
    kernels = common.kernel_seconds()
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    del scene
    gc.collect()
    return wall / frames * 1e3, wall / kernels


def rounds(measure, repeats):
    """label -> the median of each of ``measure(label)``'s values over
    ``repeats`` rounds, after a warm-up round; each round measures every
    scene once, in turn, so that a change in the machine's load falls on all
    of them alike."""
    runs = {label: [] for label in SCENES}
    for k in range(repeats + 1):
        for label in SCENES:
            value = measure(label)
            if k:
                runs[label].append(value)
    return {label: (statistics.median(v) if not isinstance(v[0], (tuple, dict)) else
                    {key: statistics.median(run[key] for run in v) for key in v[0]} if isinstance(v[0], dict)
                    else tuple(statistics.median(column) for column in zip(*v)))
            for label, v in runs.items()}


def main():
    args = common.arguments(__doc__.splitlines()[0])
    mi = mitsuba_phong.init()
    res, frames, moves = (64, 8, 10) if args.smoke else (512, 32, 100)
    results = {label: {} for label in SCENES}

    mesh = {"PLY (bundled)": {"type": "ply", "filename": str(common.HERE.parent / "scenes" / "meshes" / "jerry.ply")}}
    if OBJ.is_file():
        mesh["OBJ (the lecture's)"] = {"type": "obj", "filename": str(OBJ)}
    mesh_load = {label: common.timed(lambda d=d: mi.load_dict(d), args.repeats)["median"] for label, d in mesh.items()}
    gc.collect()

    loads = rounds(lambda label: scene_load(label, res), args.repeats)
    processes = rounds(lambda label: first_render(label, res), args.repeats)
    sweeps = rounds(lambda label: sweep_frame(label, res, frames), args.repeats)
    for label, (name, shape) in SCENES.items():
        r = results[label]
        r["scene_load_ms"], r["process"] = loads[label] * 1e3, processes[label]
        r["sweep_ms_per_frame"], r["sweep_wall_per_kernel"] = sweeps[label]
        r["triangles"] = sum(s.face_count() for s in load(label, 8).shapes() if s.is_mesh())
        gc.collect()
        # one viewer (a server and a browser) at a time: not in rounds
        latencies = common.viewer_latencies(name, shape, res, moves, args.out) if shape else None
        r["viewer_ms"] = sorted(l["ms"] for l in latencies) if latencies else None

    def ms(x):
        return f"{x:.1f}"

    def row(label, key):
        """label, each scene's value, and each Jerry's / the sphere's."""
        values = [key(r) for r in results.values()]
        cells = [ms(v) if v is not None else "–" for v in values]
        ratios = [f"{v / values[0]:.2f}" if v is not None else "–" for v in values[1:]]
        return [label, *cells, *ratios]

    def viewer(pick):
        return lambda r: pick(r["viewer_ms"]) if r["viewer_ms"] else None

    rows = [row("scene load (`mitsuba_phong.load`), ms", lambda r: r["scene_load_ms"]),
            row("fresh process: first 16-spp render, ms", lambda r: r["process"]["first"] * 1e3),
            row("fresh process: second 16-spp render, ms", lambda r: r["process"]["second"] * 1e3),
            row(f"frozen sweep, ms per frame (1 spp, {frames} frames)", lambda r: r["sweep_ms_per_frame"]),
            ["frozen sweep, wall / Σ kernel", *(f"{r['sweep_wall_per_kernel']:.3f}" for r in results.values()),
             "", ""]]
    if results["sphere"]["viewer_ms"]:
        for label, pick in (("median", statistics.median), ("p90", lambda v: v[int(0.9 * (len(v) - 1))])):
            rows.append(row(f"viewer, input to frame shown, {label} ms ({moves} moves)", viewer(pick)))
    mesh_rows = [[f"mesh load: {label}", "", ms(seconds * 1e3), "", "", ""] for label, seconds in mesh_load.items()]
    table = (f"The bundled sphere (analytic) against Jerry ({results['jerry']['triangles']:,} triangles) "
             f"with his colour map and in gold at {res}², medians of {args.repeats} after a warm-up\n\n"
             + common.markdown_table(["", *SCENES, "jerry / sphere", "jerry, gold / sphere"], mesh_rows + rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(6, 3))
    ratios = [r for r in rows if r[4] not in ("", "–")]
    y = range(len(ratios))
    ax.barh([k + 0.2 for k in y], [float(r[4]) for r in ratios], height=0.4, label="jerry")
    gold = [float(r[5]) if r[5] != "–" else 0.0 for r in ratios]
    ax.barh([k - 0.2 for k in y], gold, height=0.4, label="jerry, gold")
    ax.set_yticks(list(y), [r[0].split(",")[0] for r in ratios], fontsize=7)
    ax.axvline(1.0, color="k", ls=":", lw=0.8)
    ax.legend(fontsize=7)
    ax.set_xlabel("jerry / sphere")
    fig.tight_layout()
    common.write_results(args, "jerry", {"resolution": res, "frames": frames, "mesh_load_s": mesh_load,
                                         "results": results},
                         table, fig)


if __name__ == "__main__":
    main()
