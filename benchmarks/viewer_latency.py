"""The live viewer's update latency in a real browser: headless Debian
chromium driven by Playwright moves the shininess slider of the default
scene N times, one move every 50 ms (a drag), and the page records, for each
move, the time from the input event to the frame that includes it being
loaded into #frame (the server echoes each message's sequence number in its
frame). Target (issue 28): median <= 16 ms at 512² on 2 cores (60 frames a
second). Optional:
it needs

    apt-get install chromium
    .venv/bin/pip install playwright aiohttp

and says "skipped" without them.

    .venv/bin/python benchmarks/viewer_latency.py [--smoke]
"""

import statistics

import common

import mitsuba_phong

#: The median latency the viewer should reach, in ms (issue 28: 60 frames a second).
TARGET = 16



def main():
    args = common.arguments(__doc__.splitlines()[0])
    mitsuba_phong.init()
    res, moves = (128, 10) if args.smoke else (512, 100)
    latencies = common.viewer_latencies("sphere", "sphere", res, moves, args.out)
    if latencies is None:
        return
    ordered = sorted(latencies)
    median, p90 = statistics.median(ordered), ordered[int(0.9 * (len(ordered) - 1))]
    table = common.markdown_table(
        ["resolution", "moves", "median (ms)", "p90 (ms)", "max (ms)", "target median (ms)", "met"],
        [[f"{res}²", len(ordered), f"{median:.1f}", f"{p90:.1f}", f"{ordered[-1]:.1f}", f"{TARGET:g}",
          "yes" if median <= TARGET else "no"]])
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.hist(ordered, bins=30)
    ax.axvline(TARGET, color="red", label="target median")
    ax.set_xlabel("input to frame shown (ms)")
    ax.set_ylabel("moves")
    ax.legend()
    fig.tight_layout()
    common.write_results(args, "viewer_latency", {"resolution": res, "latencies_ms": latencies,
                                                  "median_ms": median, "p90_ms": p90}, table, fig)


if __name__ == "__main__":
    main()
