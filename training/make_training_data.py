"""Generates the simulated training and validation data with the product's own simulator.

Every sequence is one `lidar-denoise simulate` call (SemanticKITTI layout, snow = 110), so the
data is reproducible from this file alone: the list of (scene, seed, snowfall, speed, turn)
below is derived from `--seed` deterministically.

  /usr/bin/python3 training/make_training_data.py --cli build/lidar-denoise --out /tmp/ldn-data \
      --snowykitti ../shared/data/snowykitti-dev/sequences/22

writes OUT/train/NN (procedural HDL-64E streets and, with --snowykitti, dev frames 0-29 with
their snow removed and this project's snow added), OUT/val/NN (procedural, other seeds) and,
with --test-sequences, OUT/test/{light,medium,heavy}/NN (procedural, seeds of their own).
SnowyKITTI frames 30-39 are never read.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np


def run(cli: str, args: list) -> dict:
    proc = subprocess.run([cli, "simulate", *args, "--json"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"make_training_data: simulate {' '.join(args)} failed: {proc.stderr.strip()}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cli", default="build/lidar-denoise")
    p.add_argument("--out", required=True)
    p.add_argument("--sensor", default="HDL-64E")
    p.add_argument("--sequences", type=int, default=60, help="procedural training sequences")
    p.add_argument("--frames", type=int, default=8, help="frames per procedural sequence")
    p.add_argument("--val-sequences", type=int, default=3)
    p.add_argument("--test-sequences", type=int, default=0,
                   help="per snowfall level (light 0.5, medium 1.5, heavy 3.0 mm/h): procedural "
                        "test sequences of 6 frames with seeds no other split uses, in OUT/test/LEVEL/NN")
    p.add_argument("--snowykitti", default=None, help="SnowyKITTI sequence dir: frames 0-29 used as clean geometry")
    p.add_argument("--snowykitti-variants", type=int, default=4, help="snowfall draws over frames 0-29")
    p.add_argument("--snow", choices=("physics", "clustered", "both", "mixed"), default="physics",
                   help="snow model of every sequence (simulate --snow), or mixed: the training "
                        "sequences alternate physics, clustered and both, validation and test "
                        "sequences use both")
    p.add_argument("--pedestrians", type=int, default=None,
                   help="people on the sidewalks of the procedural training sequences (simulate's "
                        "default when not given)")
    p.add_argument("--first-seed", type=int, default=1000,
                   help="scene seed of the first procedural training sequence")
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    jobs = []
    for k in range(args.sequences):
        people = ["--pedestrians", str(args.pedestrians)] if args.pedestrians is not None else []
        jobs.append(("train", k, ["--scene", "procedural", "--seed", str(args.first_seed + k), *people,
                                  "--frames", str(args.frames),
                                  "--speed", f"{rng.choice([0.0, rng.uniform(0, 20)]) if k % 5 == 0 else rng.uniform(0, 20):.2f}",
                                  "--turn", f"{rng.uniform(-90, 90) if rng.random() < 0.5 else 0.0:.1f}",
                                  "--snowfall-rate", f"{rng.uniform(0.5, 3.0):.2f}",
                                  "--terminal-velocity", f"{rng.uniform(0.5, 2.0):.2f}"]))
    if args.snowykitti:
        for v in range(args.snowykitti_variants):
            jobs.append(("train", args.sequences + v, ["--scene", "dir", "--input", args.snowykitti,
                                                       "--start", "0", "--frames", "30", "--seed", str(5000 + v),
                                                       "--snowfall-rate", f"{rng.uniform(0.5, 3.0):.2f}",
                                                       "--terminal-velocity", f"{rng.uniform(0.5, 2.0):.2f}"]))
    for k in range(args.val_sequences):
        jobs.append(("val", k, ["--scene", "procedural", "--seed", str(9000 + k), "--frames", "3",
                                "--speed", f"{rng.uniform(0, 20):.2f}", "--turn", f"{rng.uniform(-60, 60):.1f}",
                                "--snowfall-rate", f"{[0.5, 1.5, 3.0][k % 3]:.2f}",
                                "--terminal-velocity", f"{rng.uniform(0.5, 2.0):.2f}"]))
    for level, rate in (("light", 0.5), ("medium", 1.5), ("heavy", 3.0)):
        for k in range(args.test_sequences):
            jobs.append((os.path.join("test", level), k, [
                "--scene", "procedural", "--seed", str(20000 + 100 * int(rate * 2) + k), "--frames", "6",
                "--speed", f"{rng.uniform(0, 20):.2f}", "--turn", f"{rng.uniform(-60, 60):.1f}",
                "--snowfall-rate", f"{rate:.2f}", "--terminal-velocity", f"{rng.uniform(0.5, 2.0):.2f}"]))
    t0 = time.time()
    manifest = []
    for n, (split, k, extra) in enumerate(jobs):
        out = os.path.join(args.out, split, f"{k:02d}")
        snow = args.snow
        if snow == "mixed":
            snow = ("physics", "clustered", "both")[k % 3] if split == "train" else "both"
        extra = [*extra, "--snow", snow]
        report = run(args.cli, ["--sensor", args.sensor, *extra, "--out", out])
        manifest.append({"split": split, "dir": out, "args": extra, "points": report["points"],
                         "snow_points": report["snow_points"]})
        done = n + 1
        bar = "#" * int(30 * done / len(jobs))
        print(f"\r[{bar:<30}] {done}/{len(jobs)} sequences, {time.time() - t0:.0f} s", end="", flush=True)
    print()
    with open(os.path.join(args.out, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=1)
    snow = sum(m["snow_points"] for m in manifest)
    pts = sum(m["points"] for m in manifest)
    print(f"{len(manifest)} sequences, {pts} points, {100.0 * snow / max(pts, 1):.2f} % snow", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
