#!/usr/bin/python3
"""Times the PyTorch reference 4DenoiseNet forward pass on the CPU (eval, no_grad).

The input is a realistic synthetic pair of scans (the ray-cast street scene of
training/make_golden.py, 64 x 2048 by default, cropped or tiled for --size). Run it with
Debian's torch and, when libgoogle-perftools4 is installed, with tcmalloc preloaded:

    LD_PRELOAD=/usr/lib/x86_64-linux-gnu/libtcmalloc.so.4 \\
        /usr/bin/python3 bench/torch_reference.py --variants fp32,fx-int8 --threads 1,2 --json

Variants (--variants, comma-separated, default fp32), all timed on the same inputs and the
same randomly initialised weights (torch.manual_seed(0)):

  fp32     the float32 eager network.
  fx-int8  FX graph-mode post-training static int8 quantization on the oneDNN quantized
           engine (torch.backends.quantized.engine = "onednn", qconfig mapping
           get_default_qconfig_mapping("onednn"): per-channel symmetric int8 weights,
           histogram-observed per-tensor quint8 activations). torch.fx cannot trace the
           whole network (forward_logits branches on the input shapes) nor KNNBlock (it
           unpacks cur.shape). attentionBlock would trace with extras fixed to None but is
           kept float, with the other gating and probability stages, so that what runs in
           int8 is exactly the four convolution blocks. So each of resBlock1,
           resBlock_pre, resBlock7 and upBlock6 is traced and quantized on its own with
           prepare_fx/convert_fx; inside them the convolutions, leaky ReLUs, batch norms
           (which follow the activation and so cannot be folded), concatenations, the
           residual add and the average pool run as quantized kernels, while upBlock6's
           pixel_shuffle and resBlock7's (eval, identity) dropout stay float. Every block
           quantizes its float input on entry and dequantizes its outputs. KNNBlock,
           attentionBlock, the logits convolution and the softmax stay float32. Observers are
           calibrated by running the whole network on --calibration synthetic pairs
           (synthetic_inputs seeds 100, 101, ..., never the timed seed 7). The timed call is
           the full forward(current, previous), exactly as for fp32.

--json prints one object. Its top level is unchanged from the fp32-only version: "results"
holds the fp32 timings and is present whenever fp32 is among the variants. "variants" maps
each requested variant, in the order given, to {"results": [...]} (same per-thread-count
records as the top-level list); "fx-int8" also carries "quantized_engine",
"quantized_modules", "float_modules", "calibration_inputs", "calibration_s" and "vs_fp32"
(on the timed input pair: argmax agreement with the fp32 network over all pixels and over
non-empty input pixels, the largest absolute difference of the class probabilities, the L2
norm of that difference relative to the fp32 probabilities' variation over pixels
"prob_rel_err", and both networks' predicted-class counts; with random weights the decision is
often one class everywhere, so agreement alone says little).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import platform
import statistics
import sys
import time

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "training"))

import make_golden  # noqa: E402
import model as model_lib  # noqa: E402

VARIANTS = ("fp32", "fx-int8")
QUANTIZED_ENGINE = "onednn"
QUANTIZED_MODULES = ("resBlock1", "resBlock_pre", "resBlock7", "upBlock6")
FLOAT_MODULES = ("KNNBlock", "attentionBlock", "logits")
CALIBRATION_SEED = 100
TIMED_SEED = 7


def parse_size(text: str):
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must look like 64x2048, got {text!r}") from None
    if h <= 0 or w <= 0 or h % 2 or w % 2:
        raise argparse.ArgumentTypeError(f"--size needs positive even H and W, got {text!r}")
    return h, w


def parse_variants(text: str):
    names = []
    for v in (s.strip() for s in text.split(",")):
        if not v:
            continue
        if v not in VARIANTS:
            raise argparse.ArgumentTypeError(f"unknown variant {v!r}; choose from {', '.join(VARIANTS)}")
        if v not in names:
            names.append(v)
    if not names:
        raise argparse.ArgumentTypeError("--variants needs at least one variant")
    return names


def synthetic_inputs(h: int, w: int, seed: int = TIMED_SEED):
    rng = np.random.default_rng(seed)
    frames = [make_golden.render(np.array([0.0, 0.0, 0.0]), 0.0, rng),
              make_golden.render(np.array([-0.35, 0.02, 0.0]), np.deg2rad(-0.6), rng)]
    out = []
    for f in frames:
        reps = (-(-h // f["range"].shape[0]), -(-w // f["range"].shape[1]))
        arrs = [torch.from_numpy(np.tile(f[k], reps)[:h, :w].copy()) for k in ("range", "x", "y", "z")]
        out.append(model_lib.normalise(*arrs).unsqueeze(0).contiguous())
    return out[0], out[1]


def block_example_inputs(net, cur, pre):
    """The positional inputs each block in QUANTIZED_MODULES receives, for FX tracing."""
    seen, hooks = {}, []
    for name in QUANTIZED_MODULES:
        def hook(_mod, args, name=name):
            seen.setdefault(name, tuple(a.detach().clone() for a in args))
        hooks.append(getattr(net, name).register_forward_pre_hook(hook))
    try:
        with torch.no_grad():
            net(cur, pre)
    finally:
        for hk in hooks:
            hk.remove()
    return seen


def quantize_fx_int8(net, calibration):
    """A copy of `net` with QUANTIZED_MODULES replaced by FX int8 modules (see the docstring)."""
    from torch.ao.quantization import get_default_qconfig_mapping
    from torch.ao.quantization.quantize_fx import convert_fx, prepare_fx

    if QUANTIZED_ENGINE not in torch.backends.quantized.supported_engines:
        raise RuntimeError(f"this torch has no {QUANTIZED_ENGINE!r} quantized engine "
                           f"(supported: {torch.backends.quantized.supported_engines})")
    torch.backends.quantized.engine = QUANTIZED_ENGINE
    qnet = copy.deepcopy(net).eval()
    qconfig_mapping = get_default_qconfig_mapping(QUANTIZED_ENGINE)
    examples = block_example_inputs(qnet, *calibration[0])
    for name in QUANTIZED_MODULES:
        setattr(qnet, name, prepare_fx(getattr(qnet, name), qconfig_mapping, examples[name]))
    with torch.no_grad():
        for cur, pre in calibration:
            qnet(cur, pre)
    for name in QUANTIZED_MODULES:
        setattr(qnet, name, convert_fx(getattr(qnet, name)))
    return qnet.eval()


def compare(reference, candidate, cur):
    """Agreement of the class decisions; a pixel is non-empty when any input channel is non-zero."""
    ref_cls, cand_cls = reference.argmax(dim=1), candidate.argmax(dim=1)
    agree = ref_cls == cand_cls
    valid = (cur != 0).any(dim=1)
    n_valid = int(valid.sum())
    return {"argmax_agreement": float(agree.float().mean()),
            "argmax_agreement_valid": float(agree[valid].float().mean()) if n_valid else None,
            "valid_pixels": n_valid,
            "pixels": int(agree.numel()),
            "max_abs_prob_diff": float((reference - candidate).abs().max()),
            # Random weights give nearly pixel-independent outputs (often one class everywhere),
            # so the error is also measured against how much the fp32 output varies over pixels.
            "prob_rel_err": float((candidate - reference).norm()
                                  / (reference - reference.mean(dim=(2, 3), keepdim=True)).norm()),
            "fp32_class_counts": torch.bincount(ref_cls.flatten(), minlength=reference.shape[1]).tolist(),
            "int8_class_counts": torch.bincount(cand_cls.flatten(), minlength=reference.shape[1]).tolist()}


def time_forward(net, cur, pre, threads: int, warmup: int, runs: int):
    torch.set_num_threads(threads)
    with torch.no_grad():
        for _ in range(warmup):
            net(cur, pre)
        samples = []
        for _ in range(runs):
            t0 = time.perf_counter()
            net(cur, pre)
            samples.append((time.perf_counter() - t0) * 1e3)
    return {"threads": threads, "runs": runs, "median_ms": statistics.median(samples),
            "min_ms": min(samples), "max_ms": max(samples), "samples_ms": samples}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=parse_size, default=(64, 2048), help="HxW, even (default 64x2048)")
    ap.add_argument("--threads", default="1,2", help="comma-separated thread counts (default 1,2)")
    ap.add_argument("--variants", type=parse_variants, default=["fp32"],
                    help=f"comma-separated variants to time, from {', '.join(VARIANTS)} (default fp32)")
    ap.add_argument("--runs", type=int, default=10, help="timed runs per variant and thread count (>= 10)")
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--calibration", type=int, default=4,
                    help="synthetic input pairs that calibrate fx-int8 (default 4)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    if args.runs < 10:
        ap.error("--runs must be at least 10")
    if args.calibration < 1:
        ap.error("--calibration must be at least 1")
    try:
        threads = [int(t) for t in args.threads.split(",") if t]
    except ValueError:
        ap.error(f"--threads must be comma-separated integers, got {args.threads!r}")
    if not threads or min(threads) < 1:
        ap.error("--threads needs at least one positive count")

    torch.manual_seed(0)
    net = model_lib.FourDenoiseNet().eval()
    h, w = args.size
    cur, pre = synthetic_inputs(h, w)
    variants = {}
    for name in args.variants:
        if name == "fp32":
            variants[name] = {"results": [time_forward(net, cur, pre, t, args.warmup, args.runs)
                                          for t in threads]}
        elif name == "fx-int8":
            calibration = [synthetic_inputs(h, w, CALIBRATION_SEED + i) for i in range(args.calibration)]
            torch.set_num_threads(max(threads))
            t0 = time.perf_counter()
            qnet = quantize_fx_int8(net, calibration)
            calibration_s = time.perf_counter() - t0
            with torch.no_grad():
                vs_fp32 = compare(net(cur, pre), qnet(cur, pre), cur)
            variants[name] = {
                "results": [time_forward(qnet, cur, pre, t, args.warmup, args.runs) for t in threads],
                "quantized_engine": torch.backends.quantized.engine,
                "quantized_modules": list(QUANTIZED_MODULES),
                "float_modules": list(FLOAT_MODULES),
                "calibration_inputs": args.calibration,
                "calibration_s": calibration_s,
                "vs_fp32": vs_fp32,
            }
    preload = os.environ.get("LD_PRELOAD", "")
    report = {
        "benchmark": "torch_reference_forward",
        "size": f"{h}x{w}",
        "torch": torch.__version__,
        "python": platform.python_version(),
        "cpu": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "tcmalloc": "tcmalloc" in preload,
        "ld_preload": preload,
    }
    if "fp32" in variants:
        report["results"] = variants["fp32"]["results"]
    report["variants"] = variants
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"4DenoiseNet torch {torch.__version__} forward {h}x{w}, tcmalloc={'yes' if report['tcmalloc'] else 'no'}")
        for name, v in variants.items():
            extra = ""
            if "vs_fp32" in v:
                c = v["vs_fp32"]
                extra = (f" [{v['quantized_engine']}; argmax agreement {c['argmax_agreement']:.4f}, "
                         f"non-empty {c['argmax_agreement_valid']}, max |dp| {c['max_abs_prob_diff']:.3g}, "
                         f"rel err {c['prob_rel_err']:.3g}]")
            print(f"  {name}{extra}")
            for r in v["results"]:
                print(f"    threads={r['threads']}: median {r['median_ms']:.1f} ms, min {r['min_ms']:.1f}, "
                      f"max {r['max_ms']:.1f} ({r['runs']} runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
