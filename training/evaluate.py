"""The acceptance table of a shipped model: `lidar-denoise eval` over the SnowyKITTI dev frames
30-39 (validation only) with and without 1 cm range jitter, and over simulated test sets of
light / medium / heavy snowfall, for the model and the classical filters. `--precision int8`
scores an int8 model (`lidar-denoise quantize`) instead of the float one.

  /usr/bin/python3 training/evaluate.py --cli build/lidar-denoise \
      --model models/4denoisenet-hdl64.safetensors \
      --dev ../shared/data/snowykitti-dev --test /tmp/ldn-data/test --json table.json

`--test` is the OUT/test folder of `make_training_data.py --test-sequences N` (seeds no
training or validation sequence uses). Counts are pooled over the sequences of a level.
Prints markdown tables; `--json` also writes every number.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

FILTERS = ("4dn", "dror", "dsor", "lior", "freespace", "freespace+dror")


PRECISION = "fp32"  # of the 4dn runs (--precision)


def run_eval(cli: str, dataset: str, filt: str, model: str, extra: list) -> dict:
    cmd = [cli, "eval", "--dataset", dataset, "--filter", filt, "--json", *extra]
    if filt == "4dn":
        cmd += ["--model", model, "--threads", "2", "--precision", PRECISION]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"evaluate: {' '.join(cmd)} failed: {proc.stderr.strip()}")
    return json.loads(proc.stdout)


def pooled(results: list) -> dict:
    tp = sum(r["tp"] for r in results)
    fp = sum(r["fp"] for r in results)
    fn = sum(r["fn"] for r in results)
    tn = sum(r["tn"] for r in results)
    return {"snow_iou": tp / max(tp + fp + fn, 1), "precision": tp / max(tp + fp, 1),
            "recall": tp / max(tp + fn, 1), "nonsnow_removed": 100.0 * fp / max(fp + tn, 1),
            "scans": sum(r["scans"] for r in results),
            "ms_per_scan": sum(r["ms_per_scan"] * r["scans"] for r in results) / max(sum(r["scans"] for r in results), 1)}


def row(name: str, r: dict) -> str:
    return (f"| {name} | {r['snow_iou']:.3f} | {r['precision']:.3f} | {r['recall']:.3f} | "
            f"{r['nonsnow_removed']:.2f} | {r['ms_per_scan']:.0f} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cli", default="build/lidar-denoise")
    p.add_argument("--model", required=True)
    p.add_argument("--dev", default=None, help="SnowyKITTI dev dataset (frames 30-39 are scored)")
    p.add_argument("--test", default=None, help="OUT/test of make_training_data.py")
    p.add_argument("--filters", default=",".join(FILTERS))
    p.add_argument("--precision", default="fp32", choices=("fp32", "int8"),
                   help="of the 4dn runs; int8 needs a model made by `lidar-denoise quantize`")
    p.add_argument("--rings", default=None,
                   help="projection of the test sets: eval's --rings (a Velodyne model name, a "
                        "calibration or metadata file, auto); default: eval's uniform 64 x 2048")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    global PRECISION
    PRECISION = args.precision
    filters = args.filters.split(",")
    table = {"model": args.model, "precision": args.precision, "dev": {}, "test": {}}
    t0 = time.time()
    if args.dev:
        print("## SnowyKITTI dev frames 30-39 (validation only)\n")
        print("| filter | snow IoU | precision | recall | non-snow removed % | ms/scan |")
        print("|---|---|---|---|---|---|")
        for filt in filters:
            for jitter in (0.0, 0.01):
                r = run_eval(args.cli, args.dev, filt, args.model, ["--frames", "30-39", "--jitter", str(jitter)])
                table["dev"][f"{filt}@{jitter}"] = r
                print(row(f"{filt}, jitter {jitter * 100:.0f} cm", r), flush=True)
            # The collision rule matters only where a flake and the surface behind it share a
            # pixel; report the plain rule too.
            r = run_eval(args.cli, args.dev, filt, args.model,
                         ["--frames", "30-39", "--jitter", "0.01", "--collisions", "pixel"])
            table["dev"][f"{filt}@0.01/pixel"] = r
            print(row(f"{filt}, jitter 1 cm, collisions: own pixel", r), flush=True)
        print()
    if args.test:
        rings = ["--rings", args.rings] if args.rings else []
        print(f"## Simulated test set (procedural, seeds never trained on; projection: {args.rings or 'uniform 64 x 2048'})\n")
        print("| snowfall | filter | snow IoU | precision | recall | non-snow removed % | ms/scan |")
        print("|---|---|---|---|---|---|---|")
        every_level = {}
        for level in ("light", "medium", "heavy"):
            level_dir = os.path.join(args.test, level)
            seqs = sorted(os.path.join(level_dir, d) for d in os.listdir(level_dir))
            for filt in ("4dn", "dror", "dsor", "freespace+dror"):
                if filt not in filters:
                    continue
                results = [run_eval(args.cli, s, filt, args.model, ["--snow-label", "110", *rings]) for s in seqs]
                every_level.setdefault(filt, []).extend(results)
                r = pooled(results)
                table["test"][f"{level}/{filt}"] = r
                print(row(f"{level} | {filt}", r), flush=True)
        for filt, results in every_level.items():
            r = pooled(results)
            table["test"][f"all/{filt}"] = r
            print(row(f"all | {filt}", r), flush=True)
        print()
    print(f"({time.time() - t0:.0f} s)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(table, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
