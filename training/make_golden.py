#!/usr/bin/python3
"""Writes the golden test data for the C++ engine into tests/core/nn/golden/ (NETWORK.md §5).

* random_weights.safetensors   fixed-seed weights with non-trivial BN statistics
* golden_64x256.safetensors    forward pass on a 64 x 256 crop (inputs, kNN indices, block outputs)
* golden_16x64.safetensors     forward pass on a 16 x 64 crop with every intermediate tensor
* golden_16x64_previous_x.safetensors  the same crop, temporal kNN keyed on the previous x

The two frames are ray-cast from a synthetic street scene (ground, buildings with a gap, a car,
a pole, snowflakes) with an HDL-64E-like elevation table (+2 .. -24.8 deg), the previous frame
0.35 m behind and 0.6 deg rotated, with dropouts and range noise quantised to 2 mm.

    /usr/bin/python3 training/make_golden.py [--out tests/core/nn/golden] [--seed 20221]

With --arch FILE (a network description, e.g. models/arch/4denoisenet-half.json) it writes the
small set for that network instead, random_weights.safetensors and golden_16x64.safetensors, into
tests/core/nn/golden/<description name>/ (the C++ parity test and test_model.py read both).
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Dict, Tuple

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import export  # noqa: E402
import model as model_lib  # noqa: E402
import safetensors_io  # noqa: E402

FULL_H, FULL_W = 64, 2048
CROP_64x256 = (0, 64, 896, 1152)     # rows [0, 64), columns [896, 1152): the forward view
CROP_16x64 = (30, 46, 940, 1004)     # the pole, the car's edge, ground and a wall gap
SENSOR_HEIGHT = 1.73
MAX_RANGE = 70.0

# Kept out of the 64x256 file for size; all of them are in the 16x64 files.
OMIT_64x256 = ("knn.spatial", "knn.temporal", "resBlock1.skip", "resBlock_pre.skip",
               "resBlock7.out", "upBlock6.out", "logits")
# The previous_x variant differs only in the temporal kNN selection: keep what that touches.
KEEP_PREVIOUS_X = ("input.", "knn.", "resBlock_pre.out", "attentionBlock.out", "probabilities")


def elevation_table_deg() -> np.ndarray:
    """HDL-64E-like: upper block 32 lasers at ~1/3 deg, lower block 32 at 1/2 deg."""
    upper = np.linspace(2.0, -8.33, 32)
    lower = np.linspace(-8.83, -24.83, 32)
    return np.concatenate([upper, lower])


def column_azimuth_rad(width: int = FULL_W) -> np.ndarray:
    """Azimuth atan2(y, x) of each column centre, matching projection.py's column formula."""
    c = np.arange(width) + 0.5
    return np.pi * (1.0 - 2.0 * c / width)


def _ray_box(o, d, lo, hi):
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (lo[:, None, None] - o[:, None, None]) * inv
        t2 = (hi[:, None, None] - o[:, None, None]) * inv
    tmin = np.nanmax(np.minimum(t1, t2), axis=0)
    tmax = np.nanmin(np.maximum(t1, t2), axis=0)
    hit = (tmax >= tmin) & (tmax > 0)
    return np.where(hit, np.where(tmin > 0, tmin, np.inf), np.inf)


def render(origin: np.ndarray, yaw_rad: float, rng: np.random.Generator) -> Dict[str, np.ndarray]:
    """Ray-casts the scene from a sensor at `origin` (world, m) rotated by `yaw_rad`.
    Returns float32 [64, 2048] range, x, y, z in the sensor frame, 0 for empty pixels."""
    el = np.deg2rad(elevation_table_deg())[:, None]
    az = column_azimuth_rad()[None, :] + rng.normal(0.0, 2e-4, size=(FULL_H, 1))
    ds = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el) * np.ones_like(az)])
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    dw = np.stack([cy * ds[0] - sy * ds[1], sy * ds[0] + cy * ds[1], ds[2]])
    o = origin
    t = np.full((FULL_H, FULL_W), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        tg = np.where(dw[2] < 0, (-SENSOR_HEIGHT - o[2]) / dw[2], np.inf)      # ground
        t = np.minimum(t, tg)
        tw = np.where(dw[0] > 0, (30.0 - o[0]) / dw[0], np.inf)                # facade ahead
        hy = o[1] + tw * dw[1]
        hz = o[2] + tw * dw[2]
        tw = np.where((np.abs(hy) > 4.0) & (hz < 5.0), tw, np.inf)             # street gap |y|<4
        t = np.minimum(t, tw)
        for side, y0 in ((1.0, 9.0), (-1.0, -8.0)):                            # side buildings
            ts = np.where(side * dw[1] > 0, (y0 - o[1]) / dw[1], np.inf)
            hx = o[0] + ts * dw[0]
            hz = o[2] + ts * dw[2]
            t = np.minimum(t, np.where((hx > 4.0) & (hx < 29.0) & (hz < 4.0), ts, np.inf))
    t = np.minimum(t, _ray_box(o, dw, np.array([8.0, -3.4, -SENSOR_HEIGHT]),
                               np.array([12.4, -1.6, -0.25])))                 # parked car
    px, py, pr = 7.0, 1.5, 0.15                                               # pole
    ox, oy = o[0] - px, o[1] - py
    a = dw[0] ** 2 + dw[1] ** 2
    b = 2 * (ox * dw[0] + oy * dw[1])
    c = ox ** 2 + oy ** 2 - pr ** 2
    disc = b * b - 4 * a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        tp = (-b - np.sqrt(disc)) / (2 * a)
    tp = np.where((disc > 0) & (tp > 0) & (o[2] + tp * dw[2] < 3.5), tp, np.inf)
    t = np.minimum(t, tp)

    snow = rng.random((FULL_H, FULL_W)) < 0.03                                 # snowflakes
    t = np.where(snow, np.minimum(t, rng.uniform(1.0, 7.0, size=t.shape)), t)
    t = t + rng.normal(0.0, 0.01, size=t.shape)
    t = np.where((t > MAX_RANGE) | ~np.isfinite(t) | (t < 0.5), 0.0, t)
    t = np.where(rng.random(t.shape) < 0.03, 0.0, t)                           # dropouts
    t = np.round(t / 0.002) * 0.002                                            # 2 mm units
    out = {"range": t.astype(np.float32)}
    for i, k in enumerate("xyz"):
        out[k] = np.where(t > 0, t * ds[i], 0.0).astype(np.float32)
    return out


def randomise_weights(net: model_lib.FourDenoiseNet, gen: torch.Generator) -> None:
    """He-normal weights and noticeable biases, so every block's output varies at O(1) and a
    wrong index or a swapped tensor in the C++ engine shows up in the golden comparison (the
    default init leaves the softmax almost uniform)."""
    with torch.no_grad():
        for name, p in net.named_parameters():
            if ".bn" in name:
                continue
            if name.endswith("bias"):
                p.copy_(0.1 * torch.randn(p.shape, generator=gen))
                continue
            fan_in = p[0].numel() if p.dim() > 1 else 1
            if name.startswith("KNNBlock."):
                fan_in = p.numel() // p.shape[1]
            gain = 0.3 if name.startswith("logits") else 1.0
            p.copy_(gain * np.sqrt(2.0 / fan_in) * torch.randn(p.shape, generator=gen))
        model_lib.randomise_batchnorm(net, gen)


def crop(frame: Dict[str, np.ndarray], box: Tuple[int, int, int, int]) -> Dict[str, np.ndarray]:
    r0, r1, c0, c1 = box
    return {k: np.ascontiguousarray(v[r0:r1, c0:c1]) for k, v in frame.items()}


def rounding_sensitive(cur: torch.Tensor, pre: torch.Tensor, temporal_key: str) -> Tuple[int, int]:
    """Pixels whose kNN index list (set or order) changes when |a - c| is evaluated in float64
    instead of float32 from the same float32 normalised inputs. Quantised ranges make many
    distances equal up to one rounding; an engine that computes the float32 subtraction and
    division exactly like IEEE float32 (no fast-math) reproduces the golden indices anyway."""
    counts = []
    for d32, d64 in zip(_distances(cur, pre, temporal_key, 5, 7),
                        _distances(cur.double(), pre.double(), temporal_key, 5, 7)):
        i32 = torch.sort(d32, dim=1, stable=True)[1][:, :model_lib.KNN]
        i64 = torch.sort(d64, dim=1, stable=True)[1][:, :model_lib.KNN]
        counts.append(int((i32 != i64).any(dim=1).sum()))
    return counts[0], counts[1]


def _distances(cur, pre, temporal_key, k5, k7):
    import torch.nn.functional as F
    w = F.unfold(cur[:, 0:1], k5, padding=k5 // 2)
    centre = w[:, (k5 * k5) // 2:(k5 * k5) // 2 + 1]
    d = torch.abs(w - centre)
    d[:, (k5 * k5) // 2] = -1
    ch = 0 if temporal_key == "range" else 1
    p = F.unfold(pre[:, ch:ch + 1], k7, padding=k7 // 2)
    return d, torch.abs(p - centre)


def add_intensity(frame: Dict[str, np.ndarray], rng: np.random.Generator) -> None:
    """Gives a rendered frame an intensity per return (0 where empty): a fifth exactly 0, the
    rest whole bytes 1..120 with every tenth a half step (the engine's non-integer path)."""
    valid = frame["range"] > 0
    i = rng.integers(1, 121, size=valid.shape).astype(np.float32)
    i = np.where(rng.random(valid.shape) < 0.1, i + 0.5, i)
    i = np.where(rng.random(valid.shape) < 0.2, 0.0, i)
    frame["intensity"] = np.where(valid, i, 0.0).astype(np.float32)


def run_golden(net: model_lib.FourDenoiseNet, cur_raw, pre_raw, omit=()) -> Tuple[Dict[str, np.ndarray], Dict[str, str]]:
    reads_intensity = net.input_channels == 5

    def to_t(f):
        intensity = torch.from_numpy(f["intensity"]) if reads_intensity else None
        return model_lib.normalise(*(torch.from_numpy(f[k]) for k in ("range", "x", "y", "z")),
                                   intensity=intensity).unsqueeze(0)

    cur, pre = to_t(cur_raw), to_t(pre_raw)
    extras: Dict[str, torch.Tensor] = {}
    with torch.no_grad():
        net(cur, pre, extras)
    # float64 replay with the same kNN selection, to measure float32 rounding per tensor
    net64 = model_lib.FourDenoiseNet(temporal_key=net.temporal_key, arch=net.arch)
    net64.load_state_dict(net.state_dict())
    for m64, m in zip(net64.modules(), net.modules()):
        if isinstance(m, torch.nn.BatchNorm2d):
            m64.eps = m.eps
    net64 = net64.double().eval()
    sidx = extras["knn.spatial.index"].flatten(2)
    tidx = extras["knn.temporal.index"].flatten(2)
    net64.KNNBlock.select = lambda c, p: (sidx, tidx)
    ex64: Dict[str, torch.Tensor] = {}
    with torch.no_grad():
        net64(cur.double(), pre.double(), ex64)

    tensors: Dict[str, np.ndarray] = {}
    meta: Dict[str, str] = {}
    for side, raw in (("current", cur_raw), ("previous", pre_raw)):
        for k in ("range", "x", "y", "z") + (("intensity",) if reads_intensity else ()):
            tensors[f"input.{side}.{k}"] = raw[k].astype(np.float32)
    for name, value in extras.items():
        if name in omit:
            continue
        v = value[0]
        if name.endswith(".index"):
            tensors[name] = v.to(torch.uint8).numpy()
        else:
            tensors[name] = v.float().contiguous().numpy()
            if name in ex64:
                err = (ex64[name][0] - v.double()).abs().max().item()
                meta[f"tolerance.{name}"] = f"{err:.3e}"
    st, tt = rounding_sensitive(cur, pre, net.temporal_key)
    meta["rounding_sensitive.spatial"] = str(st)
    meta["rounding_sensitive.temporal"] = str(tt)
    meta["omitted"] = ",".join(omit)
    return tensors, meta


def main(argv=None) -> int:
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", help="default tests/core/nn/golden (/<description name> with --arch)")
    ap.add_argument("--seed", type=int, default=20221)
    ap.add_argument("--arch", help="network description (.json); default the built-in 4DenoiseNet")
    args = ap.parse_args(argv)
    arch = model_lib.load_arch(args.arch)
    if args.out is None:
        args.out = os.path.join(here, "..", "tests", "core", "nn", "golden")
        if args.arch:
            args.out = os.path.join(args.out, arch["name"].lower())
    os.makedirs(args.out, exist_ok=True)
    torch.set_num_threads(1)

    torch.manual_seed(args.seed)
    gen = torch.Generator().manual_seed(args.seed + 1)
    net = model_lib.FourDenoiseNet(temporal_key="range", arch=arch)
    randomise_weights(net, gen)
    weights_path = os.path.join(args.out, "random_weights.safetensors")
    export.export_model(net, weights_path,
                        training_data=f"none: random He-normal weights, torch.manual_seed({args.seed}), "
                                      "randomised BatchNorm statistics (test data only)")
    net = export.load_model(weights_path)   # the golden uses exactly the file's weights

    rng = np.random.default_rng(args.seed)
    cur_full = render(np.array([0.0, 0.0, 0.0]), 0.0, rng)
    pre_full = render(np.array([-0.35, 0.02, 0.0]), np.deg2rad(-0.6), rng)
    if net.input_channels == 5:  # its own stream: the other golden files stay as they are
        intensity_rng = np.random.default_rng(args.seed + 7)
        add_intensity(cur_full, intensity_rng)
        add_intensity(pre_full, intensity_rng)

    jobs = (("golden_64x256.safetensors", CROP_64x256, "range", OMIT_64x256),
            ("golden_16x64.safetensors", CROP_16x64, "range", ()),
            ("golden_16x64_previous_x.safetensors", CROP_16x64, "previous_x", ()))
    if args.arch:  # another network: the small grid only, to keep the committed files small
        jobs = jobs[1:2]
    for fname, box, key, omit in jobs:
        net.KNNBlock.temporal_key = key
        cur, pre = crop(cur_full, box), crop(pre_full, box)
        tensors, meta = run_golden(net, cur, pre, omit)
        if key == "previous_x":
            dropped = [k for k in tensors if not k.startswith(KEEP_PREVIOUS_X)]
            tensors = {k: v for k, v in tensors.items() if k not in dropped}
            meta = {k: v for k, v in meta.items()
                    if not (k.startswith("tolerance.") and k[len("tolerance."):] in dropped)}
            meta["omitted"] = ",".join(dropped)
        h, w = box[1] - box[0], box[3] - box[2]
        meta.update({
            "weights": "random_weights.safetensors",
            "height": str(h), "width": str(w), "seed": str(args.seed),
            "temporal_knn_key": key,
            "crop": f"rows {box[0]}..{box[1]}, columns {box[2]}..{box[3]} of a 64x2048 scan",
            "network": arch["name"],
            "description": f"{arch['name']} forward pass of random_weights.safetensors on two "
                           "synthetic HDL-64E-like frames (previous: 0.35 m back, 0.6 deg yaw)"
                           + ("" if key == "range" else "; temporal_knn_key overridden"),
        })
        path = os.path.join(args.out, fname)
        safetensors_io.save(path, tensors, meta, add_checksum=True)
        empty = int((cur["range"] == 0).sum())
        print(f"{fname}: {os.path.getsize(path) / 1e6:.2f} MB, {len(tensors)} tensors, "
              f"{empty}/{h * w} empty current pixels, rounding-sensitive kNN pixels "
              f"{meta['rounding_sensitive.spatial']}/{meta['rounding_sensitive.temporal']}, p(snow) mean {tensors['probabilities'][2].mean():.3f}")
    print(f"random_weights.safetensors: {os.path.getsize(weights_path) / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
