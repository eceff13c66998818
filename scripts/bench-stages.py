#!/usr/bin/env python3
"""Where a frame's time goes, part by part: runs `lidar-denoise bench` on a copy of a network
description whose ops carry finer stages than the modules (each block's convolutions 1-4, its
conv5, its pooling or shuffle; the engine times at most 16 stages), and prints the stages.

    scripts/bench-stages.py [--cli build/lidar-denoise] [--arch models/arch/4denoisenet.json]
                            [--json] -- [bench options, e.g. --precision int8 --threads 2]

Without bench options it times 64 x 2048, int8, 2 threads, 5 runs after one warm-up, random
weights. --json prints bench's JSON object (its `stages` the finer ones) instead of the table.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile


def finer_stages(arch):
    """The description with each op's stage: kNN, attention and head as they are, and per block
    its convolutions with their concatenations, its last convolution, its pooling or shuffle."""
    last_conv = {}
    for op in arch["ops"]:
        if op["op"] == "conv":
            last_conv[op["name"].split(".")[0]] = op["name"]
    for op in arch["ops"]:
        block = op["name"].split(".")[0]
        kind = op["op"]
        if kind == "avg_pool":
            op["stage"] = block + ".pool"
        elif kind == "pixel_shuffle":
            op["stage"] = block + ".shuffle"
        elif kind in ("conv", "concat"):
            op["stage"] = block + (".conv-last" if op["name"] == last_conv.get(block) else ".convs")
    return arch


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cli", default="build/lidar-denoise", help="the lidar-denoise binary")
    ap.add_argument("--arch", default="models/arch/4denoisenet.json", help="network description")
    ap.add_argument("--json", action="store_true", help="print bench's JSON object")
    ap.add_argument("bench", nargs=argparse.REMAINDER, help="-- then options passed to bench")
    args = ap.parse_args()
    extra = [a for a in args.bench if a != "--"]
    if not extra:
        extra = ["--precision", "int8", "--size", "64x2048", "--threads", "2", "--runs", "5",
                 "--warmup", "1"]
    if "--model" not in extra and "--random-weights" not in extra:
        extra.append("--random-weights")
    try:
        with open(args.arch) as f:
            arch = finer_stages(json.load(f))
    except (OSError, ValueError, KeyError) as e:
        sys.exit(f"bench-stages: cannot read network description {args.arch}: {e}")
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(arch, f)
        path = f.name
    try:
        run = subprocess.run([args.cli, "bench", "--arch", path, "--json", *extra],
                             capture_output=True, text=True)
    except OSError as e:
        sys.exit(f"bench-stages: cannot run {args.cli}: {e}")
    finally:
        os.unlink(path)
    if run.returncode != 0:
        sys.exit(f"bench-stages: bench failed ({run.returncode}): {run.stderr.strip()}")
    report = json.loads(run.stdout)
    if args.json:
        print(json.dumps(report))
        return
    print(f"{report['network']}, {report['size']}, {report['precision']}, isa {report['isa']}, "
          f"{report['threads']} thread(s): {report['ms_median']:.2f} ms median of {report['runs']}")
    order = ["input"]  # network order: the input, then each op's stage where it first appears
    for op in arch["ops"]:
        if op.get("stage") and op["stage"] not in order:
            order.append(op["stage"])
    stages = report["stages"]
    for stage in sorted(stages, key=lambda k: order.index(k) if k in order else len(order)):
        print(f"  {stage:24s} {stages[stage]:8.2f} ms")


if __name__ == "__main__":
    main()
