#!/usr/bin/python3
"""Writes 4DenoiseNet weights as a safetensors file for the C++ engine (format: NETWORK.md §4).

BatchNorm layers are folded into per-channel `<bn>.scale` / `<bn>.shift`; every other tensor
keeps its state-dict name. Library use:

    export.export_model(model, "weights.safetensors", training_data="...")
    model = export.load_model("weights.safetensors")

CLI (a fresh, untrained model; real weights come from training or convert_reference.py):

    /usr/bin/python3 training/export.py --out weights.safetensors --seed 1
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from typing import Dict, Mapping, Optional

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import model as model_lib  # noqa: E402
import safetensors_io  # noqa: E402

BN_EPS_DEFAULT = 1e-5
_BN_SUFFIXES = ("weight", "bias", "running_mean", "running_var", "num_batches_tracked")


def source_commit() -> str:
    """`git rev-parse HEAD` of the repository holding this script, or "unknown"."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=os.path.dirname(os.path.abspath(__file__)),
                             capture_output=True, text=True, timeout=10)
        commit = out.stdout.strip()
        return commit if out.returncode == 0 and commit else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _bn_prefixes(state_dict: Mapping[str, torch.Tensor]):
    return sorted({k[: -len(".running_var")] for k in state_dict if k.endswith(".running_var")})


def fold_state_dict(state_dict: Mapping[str, torch.Tensor], eps: float = BN_EPS_DEFAULT) -> Dict[str, np.ndarray]:
    """State dict -> {name: float32 array} with every BN replaced by scale/shift (folded in
    float64, rounded once to float32)."""
    bns = set(_bn_prefixes(state_dict))
    out: Dict[str, np.ndarray] = {}
    for name, value in state_dict.items():
        prefix, _, suffix = name.rpartition(".")
        if prefix in bns and suffix in _BN_SUFFIXES:
            if suffix != "running_var":
                continue
            gamma = state_dict[prefix + ".weight"].double()
            beta = state_dict[prefix + ".bias"].double()
            mean = state_dict[prefix + ".running_mean"].double()
            var = state_dict[prefix + ".running_var"].double()
            scale = gamma / torch.sqrt(var + eps)
            out[prefix + ".scale"] = scale.float().numpy()
            out[prefix + ".shift"] = (beta - mean * scale).float().numpy()
            continue
        out[name] = value.detach().cpu().float().contiguous().numpy()
    return out


def expected_names() -> list:
    """Tensor names a valid weight file holds, in file order."""
    return list(fold_state_dict(model_lib.FourDenoiseNet().state_dict()).keys())


def make_metadata(temporal_key: str = "range", training_data: str = "untrained",
                  height: int = model_lib.DEFAULT_HEIGHT, width: int = model_lib.DEFAULT_WIDTH,
                  fov_up: float = model_lib.FOV_UP_DEG, fov_down: float = model_lib.FOV_DOWN_DEG,
                  extra: Optional[Mapping[str, str]] = None, arch=None) -> Dict[str, str]:
    if temporal_key not in model_lib.TEMPORAL_KEYS:
        raise ValueError(f"temporal_knn_key must be one of {model_lib.TEMPORAL_KEYS}, got {temporal_key!r}")
    meta = {
        "format": "ldn-4denoisenet",
        "architecture": model_lib.ARCHITECTURE,
        "version": model_lib.VERSION,
        "input_size": f"{height}x{width}",
        "input_height": str(height),
        "input_width": str(width),
        "fov_up_deg": repr(float(fov_up)),
        "fov_down_deg": repr(float(fov_down)),
        "normalisation": json.dumps({"channels": list(model_lib.CHANNELS), "mean": list(model_lib.MEANS),
                                     "std": list(model_lib.STDS), "empty_value": 0.0}),
        "class_names": json.dumps(list(model_lib.CLASS_NAMES)),
        "temporal_knn_key": temporal_key,
        "network": model_lib.arch_text(arch),
        "batchnorm": "folded: <bn>.scale, <bn>.shift",
        "training_data": training_data,
        "source_commit": source_commit(),
    }
    if extra:
        meta.update({str(k): str(v) for k, v in extra.items()})
    return meta


def export_state_dict(state_dict: Mapping[str, torch.Tensor], path: str, temporal_key: str = "range",
                      training_data: str = "untrained", arch=None, **meta_kwargs) -> Dict[str, str]:
    """Validates the state dict against the network description `arch` (default 4DenoiseNet),
    folds BN and writes `path` with the description in its metadata (`network`).
    Returns the metadata written (including the checksum)."""
    reference = model_lib.FourDenoiseNet(arch=arch).state_dict()
    missing = [k for k in reference if k not in state_dict]
    unexpected = [k for k in state_dict if k not in reference]
    if missing or unexpected:
        raise ValueError(f"state dict does not match 4DenoiseNet: missing {missing[:5]}, "
                         f"unexpected {unexpected[:5]}")
    for k, v in reference.items():
        if tuple(state_dict[k].shape) != tuple(v.shape):
            raise ValueError(f"state dict tensor {k} has shape {tuple(state_dict[k].shape)}, "
                             f"expected {tuple(v.shape)}")
    tensors = fold_state_dict(state_dict)
    meta = make_metadata(temporal_key, training_data, arch=arch, **meta_kwargs)
    safetensors_io.save(path, tensors, meta, add_checksum=True)
    return safetensors_io.load(path)[1]


def export_model(model: model_lib.FourDenoiseNet, path: str, training_data: str = "untrained",
                 **meta_kwargs) -> Dict[str, str]:
    return export_state_dict(model.state_dict(), path, model.temporal_key, training_data,
                             arch=model.arch, **meta_kwargs)


def load_model(path: str, arch=None) -> model_lib.FourDenoiseNet:
    """Rebuilds an eval-mode model from a weight file (BN as identity-statistics affine), of
    the network its metadata describes (`network`; files without it are 4DenoiseNet).

    `arch` builds another description from the file's weights instead: one whose
    convolutions read more input channels than the file's (4denoisenet-intensity.json from a
    4denoisenet.json file) gets zero weights for the added trailing input channels, so the
    widened network computes exactly what the file's does until it is trained."""
    tensors, meta = safetensors_io.load(path)
    if meta.get("architecture") != model_lib.ARCHITECTURE or meta.get("version") != model_lib.VERSION:
        raise ValueError(f"{path}: not a {model_lib.ARCHITECTURE} v{model_lib.VERSION} weight file")
    net = model_lib.FourDenoiseNet(temporal_key=meta.get("temporal_knn_key", "range"),
                                   arch=arch if arch is not None else meta.get("network"))
    if arch is not None:
        tensors = dict(tensors)
        for name, value in net.state_dict().items():
            t = tensors.get(name)
            if t is None or t.shape == tuple(value.shape):
                continue
            widened = t.ndim == 4 and t.shape[0] == value.shape[0] and t.shape[2:] == tuple(value.shape[2:]) \
                and t.shape[1] < value.shape[1]
            if not widened:
                raise ValueError(f"{path}: tensor {name} {t.shape} does not fit {tuple(value.shape)}")
            padded = np.zeros(tuple(value.shape), dtype=np.float32)
            padded[:, :t.shape[1]] = t
            tensors[name] = padded
    sd = net.state_dict()
    new_sd = {}
    bns = set(_bn_prefixes(sd))
    for name, value in sd.items():
        prefix, _, suffix = name.rpartition(".")
        if prefix in bns:
            if suffix == "weight":
                new_sd[name] = torch.from_numpy(tensors[prefix + ".scale"])
            elif suffix == "bias":
                new_sd[name] = torch.from_numpy(tensors[prefix + ".shift"])
            elif suffix == "running_mean":
                new_sd[name] = torch.zeros_like(value)
            elif suffix == "running_var":
                new_sd[name] = torch.ones_like(value)
            else:
                new_sd[name] = value
            continue
        if name not in tensors:
            raise ValueError(f"{path}: tensor {name} is missing")
        new_sd[name] = torch.from_numpy(tensors[name])
    net.load_state_dict(new_sd)
    for m in net.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.eps = 0.0
    return net.eval()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--temporal-knn-key", choices=model_lib.TEMPORAL_KEYS, default="range")
    args = ap.parse_args(argv)
    torch.manual_seed(args.seed)
    net = model_lib.FourDenoiseNet(temporal_key=args.temporal_knn_key)
    meta = export_model(net, args.out, training_data=f"untrained (torch.manual_seed({args.seed}))")
    print(f"wrote {args.out}: sha256 {meta['checksum']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
