"""The acceptance table of a shipped model: `lidar-denoise eval` over the SnowyKITTI dev frames
30-39 (validation only) with and without 1 cm range jitter, and over simulated test sets of
light / medium / heavy snowfall, for the model and the classical filters. `--precision int8`
scores an int8 model (`lidar-denoise quantize`) instead of the float one.

  /usr/bin/python3 training/evaluate.py --cli build/lidar-denoise \
      --model models/4denoisenet-hdl64.safetensors \
      --dev ../shared/data/snowykitti-dev --test /tmp/ldn-data/test --json table.json

`--test` is the OUT/test folder of `make_training_data.py --test-sequences N` (seeds no
training or validation sequence uses). Counts are pooled over the sequences of a level.
`--per-class NAME=ARGS` adds the points removed per SemanticKITTI class of a labelled set
(e.g. the clean kitti-raw-clean/01, or `@models/real-snow-eval.args`) for every filter.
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
    """`eval --json` of one filter; `dataset` empty when `extra` names it."""
    cmd = [cli, "eval", *(["--dataset", dataset] if dataset else []), "--filter", filt, "--json", *extra]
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


# eval options the per-class sets may not set (and how many values follow each): evaluate.py
# sets them for every filter.
_SET_BY_US = {"--filter": 1, "--model": 1, "--precision": 1, "--threads": 1, "--json": 0}


def per_class_arguments(text: str) -> list:
    """eval arguments of a per-class set: `text`, or the one line of the file `@FILE`, with the
    options evaluate.py sets removed (their values too)."""
    if text.startswith("@"):
        with open(text[1:]) as f:
            text = f.readline()
    words, out, skip = text.split(), [], 0
    for w in words:
        if skip:
            skip -= 1
            continue
        if w in _SET_BY_US:
            skip = _SET_BY_US[w]
            continue
        out.append(w)
    return out + ["--per-class"]


def per_class_table(results: dict) -> str:
    """Markdown: one row per filter, one column per class with removed points, the classes in
    the order of the first filter's most removed points."""
    def by_label(r, view):
        return {c["label"]: c for c in r.get("per_class", {}).get(view, [])}
    first = next(iter(results.values()))
    labels = sorted(by_label(first, "all"), key=lambda lab: -max(
        by_label(r, "all").get(lab, {}).get("removed", 0) for r in results.values()))
    names = {lab: c["name"] for lab, c in by_label(first, "all").items()}
    head = "| filter | snow IoU | non-snow removed % | " + " | ".join(names[lab] for lab in labels) + " |"
    lines = [head, "|" + "---|" * (3 + len(labels))]
    for filt, r in results.items():
        dec, all_ = by_label(r, "decided"), by_label(r, "all")
        cells = []
        for lab in labels:
            d = dec.get(lab, {}).get("removed_pct")
            a = all_.get(lab, {}).get("removed_pct")
            cells.append("—" if a is None else (f"{d:.2f} / {a:.2f}" if d is not None else f"— / {a:.2f}"))
        lines.append(f"| {filt} | {r['snow_iou']:.3f} | {r['nonsnow_removed']:.3f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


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
    p.add_argument("--per-class", action="append", default=[], metavar="NAME=EVAL-ARGS",
                   help="a labelled set scored per SemanticKITTI class (eval --per-class) for "
                        "every filter: NAME, then eval's own arguments for it, without --filter, "
                        "--model, --precision and --threads (repeatable), e.g. "
                        "'clean=--dataset ../shared/data/kitti-raw-clean/sequences/01 --snow-label 110'; "
                        "@FILE reads the arguments from FILE (models/real-snow-eval.args: its "
                        "filter, model and precision are replaced)")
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
    for spec in args.per_class:
        name, _, eval_args = spec.partition("=")
        words = per_class_arguments(eval_args)
        print(f"## {name}: points removed per class, decided (won their pixel) / all (%)\n")
        results = {filt: run_eval(args.cli, "", filt, args.model, words) for filt in filters}
        table.setdefault("per_class", {})[name] = results
        print(per_class_table(results))
        print()
    print(f"({time.time() - t0:.0f} s)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(table, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
