"""The live viewer's update latency in a real browser: headless Debian
chromium driven by Playwright moves the shininess slider of the default
scene N times, one move every 50 ms (a drag), and the page records, for each
move, the time from the input event to its frame's message arriving and to
that frame drawn into the #frame canvas (the server echoes each message's
sequence number in its frame). Beside it, the floor of the same path with
a server that answers each move with its first frame at once (no update,
render or encoding: the socket, the JPEG decode and the drawing, on the same
2 cores), and the server's work a move in one process: the update through
the validation gate, the 1-spp frozen render, the display transform
(Mitsuba's sRGB conversion, which the PNG previews use) and the JPEG.
Target (issue 28): median <= 16 ms at 512² on 2 cores (60 frames a second).
Optional: it needs

    apt-get install chromium
    .venv/bin/pip install playwright aiohttp

and says "skipped" without them.

    .venv/bin/python benchmarks/viewer_latency.py [--smoke]
"""

import statistics
import tempfile
import time

import common

import mitsuba_phong

#: The median latency the viewer should reach, in ms (issue 28: 60 frames a second).
TARGET = 16


def server_work(mi, res, moves):
    """Median ms of each step of the server's work a move, in this process."""
    import drjit as dr

    from mitsuba_phong import bundled, display
    from mitsuba_phong.scene import SceneFile
    from mitsuba_phong.viewer.session import JPEG_QUALITY, Session

    with tempfile.TemporaryDirectory() as folder:
        session = Session(SceneFile(bundled.scene_path("sphere"), {"res": str(res)}), display.named("srgb"), folder)
        key = next(k for k in session.controls() if k.endswith("shininess"))
        steps = {"update (gate, params.update)": [], "1-spp frozen render": [], "display transform (sRGB)": [],
                 "JPEG": []}
        for k in range(moves + 5):
            start = time.perf_counter()
            session.set({key: 300.0 + 5 * (k % 100)})
            updated = time.perf_counter()
            image = session.render_pass(session.scene, 1, 0)
            bitmap = mi.Bitmap(image)  # waits for the render's kernels
            rendered = time.perf_counter()
            encoded = session.display.encode(bitmap)
            transformed = time.perf_counter()
            encoded.write(mi.MemoryStream(), mi.Bitmap.FileFormat.JPEG, JPEG_QUALITY)
            written = time.perf_counter()
            dr.sync_thread()
            if k >= 5:  # after the recording and a warm-up
                for name, (a, b) in zip(steps, [(start, updated), (updated, rendered), (rendered, transformed),
                                                (transformed, written)]):
                    steps[name].append((b - a) * 1e3)
    return {name: statistics.median(values) for name, values in steps.items()}


def summary(latencies):
    ordered = sorted(l["ms"] for l in latencies)
    return {"median_ms": statistics.median(ordered), "p90_ms": ordered[int(0.9 * (len(ordered) - 1))],
            "max_ms": ordered[-1], "received_median_ms": statistics.median(l["received"] for l in latencies)}


def main():
    args = common.arguments(__doc__.splitlines()[0])
    mi = mitsuba_phong.init()
    res, moves = (128, 10) if args.smoke else (512, 100)
    latencies = common.viewer_latencies("sphere", "sphere", res, moves, args.out)
    if latencies is None:
        return
    floor = common.viewer_latencies("sphere", "sphere", res, moves, args.out, frames_only=True)
    viewer, bound = summary(latencies), summary(floor)
    work = server_work(mi, res, moves)
    rows = [[label, f"{res}²", len(data), f"{s['received_median_ms']:.1f}", f"{s['median_ms']:.1f}",
             f"{s['p90_ms']:.1f}", f"{s['max_ms']:.1f}"]
            for label, data, s in [("the viewer", latencies, viewer),
                                   ("floor: each move answered with a ready frame", floor, bound)]]
    table = (common.markdown_table(["server", "resolution", "moves", "frame received, median (ms)",
                                    "frame drawn, median (ms)", "p90 (ms)", "max (ms)"], rows)
             + f"\n\nTarget median {TARGET:g} ms: {'met' if viewer['median_ms'] <= TARGET else 'not met'}. "
             f"The server's work a move, in one process (medians of {moves}, ms):\n\n"
             + common.markdown_table(["step", "ms"], [[name, f"{ms:.2f}"] for name, ms in work.items()]
                                     + [["sum", f"{sum(work.values()):.2f}"]]))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.hist([l["ms"] for l in latencies], bins=30, label="the viewer")
    ax.hist([l["ms"] for l in floor], bins=30, alpha=0.6, label="ready frames (floor)")
    ax.axvline(TARGET, color="red", label="target median")
    ax.set_xlabel("input to frame drawn (ms)")
    ax.set_ylabel("moves")
    ax.legend(fontsize=8)
    fig.tight_layout()
    common.write_results(args, "viewer_latency", {"resolution": res, "latencies": latencies, "floor": floor,
                                                  **viewer, "floor_summary": bound, "server_work_ms": work},
                         table, fig)


if __name__ == "__main__":
    main()
