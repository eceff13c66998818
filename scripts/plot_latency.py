#!/usr/bin/python3
"""Per-stage latency of `lidar-denoise run --json` / `replay --json` as a PNG bar chart.

    scripts/plot_latency.py RUN.json [RUN2.json ...] -o latency.png

Each file holds the JSON summary those commands print at the end (its last line that parses
as JSON is used, so a whole captured stdout works). The summary gives, per stage (receive,
assemble, filter, publish, end_to_end), the sample count and the p50, p99 and max of its latency
histogram; the chart shows the three for each stage, one group of bars per file (labelled with
the file name), on a log scale. Needs Debian's python3-matplotlib; not used by the tests.
"""
import argparse
import json
import os
import sys

STAGES = ["receive", "assemble", "filter", "publish", "end_to_end"]
STATISTICS = [("p50_ms", "p50"), ("p99_ms", "p99"), ("max_ms", "max")]


def load_summary(path):
    try:
        with open(path, encoding="utf-8") as f:
            lines = f.read().splitlines()
    except OSError as e:
        raise SystemExit(f"plot_latency: {path}: {e.strerror}")
    for line in reversed(lines):
        try:
            summary = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(summary, dict) and isinstance(summary.get("latency"), dict):
            return summary
    raise SystemExit(f"plot_latency: {path}: no run/replay --json summary with a latency section")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("summaries", nargs="+", help="run/replay --json output files")
    parser.add_argument("-o", "--out", required=True, help="PNG file to write")
    parser.add_argument("--title", default="lidar-denoise pipeline latency per stage")
    args = parser.parse_args()
    summaries = [(os.path.basename(p), load_summary(p)) for p in args.summaries]
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise SystemExit("plot_latency: needs matplotlib (Debian: apt-get install python3-matplotlib)")

    bars = len(summaries) * len(STATISTICS)
    width = 0.8 / bars
    fig, ax = plt.subplots(figsize=(10, 5), dpi=100)
    for s, (name, summary) in enumerate(summaries):
        for k, (key, label) in enumerate(STATISTICS):
            offset = (s * len(STATISTICS) + k - (bars - 1) / 2) * width
            values = [max(summary["latency"].get(stage, {}).get(key, 0.0), 1e-3) for stage in STAGES]
            tag = f"{label}" if len(summaries) == 1 else f"{name} {label}"
            ax.bar([i + offset for i in range(len(STAGES))], values, width, label=tag,
                   alpha=1.0 - 0.25 * k, color=f"C{s}")
    ax.set_xticks(range(len(STAGES)))
    ax.set_xticklabels(
        [f"{stage}\n({summaries[0][1]['latency'].get(stage, {}).get('samples', 0)} samples)"
         for stage in STAGES])
    ax.set_yscale("log")
    ax.set_ylabel("latency, ms (log scale)")
    frames = ", ".join(f"{n}: {s.get('frames_published', 0)} frames published, "
                       f"{s.get('deadline_misses', 0)} deadline misses" for n, s in summaries)
    ax.set_title(f"{args.title}\n{frames}", fontsize=10)
    ax.grid(axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    try:
        fig.savefig(args.out)
    except OSError as e:
        raise SystemExit(f"plot_latency: {args.out}: {e.strerror}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
