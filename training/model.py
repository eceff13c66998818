"""Reference 4DenoiseNet in PyTorch (see NETWORK.md for the exact graph), built from the network
description the C++ engine reads too (models/arch/4denoisenet.json; other descriptions, e.g.
models/arch/4denoisenet-half.json, build the same way).

Module and parameter names match the published implementation so that its state dicts load
unchanged. Inputs to ``FourDenoiseNet.forward`` are the *normalised, masked* 4-channel images
(range, x, y, z) of the current and previous scan, ``[B, 4, H, W]`` float32 with H and W even;
build them with ``normalise``. A description whose input also lists "intensity"
(models/arch/4denoisenet-intensity.json) takes ``[B, 5, H, W]``: the fifth channel is each
pixel's intensity in the model's units (0..255, the drivers' reflectivity byte), or -1 where
the pixel has no return or its intensity is unknown (``normalise(..., intensity=...)``).
"""

from __future__ import annotations

import json
import math
import os
from typing import Dict, Optional

import torch
import torch.nn as nn
import torch.nn.functional as F
from torch.nn import init
from torch.nn.parameter import Parameter

ARCHITECTURE = "4DenoiseNet"
VERSION = "1"
CHANNELS = ("range", "x", "y", "z")
MEANS = (12.12, 10.88, 0.23, -1.04)
STDS = (12.32, 11.47, 6.91, 0.86)
CLASS_NAMES = ("empty", "non-snow", "snow")
DEFAULT_HEIGHT = 64
DEFAULT_WIDTH = 2048
FOV_UP_DEG = 3.0
FOV_DOWN_DEG = -25.0
TEMPORAL_KEYS = ("range", "previous_x")

SPATIAL_WINDOW = 5
TEMPORAL_WINDOW = 7
KNN = 9

# The intensity features (NETWORK.md §7): real falling snow returns almost always exactly 0,
# while surfaces right behind or beside it (signs, poles) return 10 and more, so the features
# resolve the dim end: a log scale and two flags.
INTENSITY_FEATURES = 4
INTENSITY_FULL_SCALE = 255.0
INTENSITY_ZERO_BELOW = 0.5
INTENSITY_DIM_BELOW = 8.0
UNKNOWN_INTENSITY = -1.0


def normalise(rng: torch.Tensor, x: torch.Tensor, y: torch.Tensor, z: torch.Tensor,
              intensity: Optional[torch.Tensor] = None) -> torch.Tensor:
    """Stacks raw (range, x, y, z) images ``[..., H, W]`` into ``[..., 4, H, W]`` network input.

    A pixel is empty when its range is <= 0 or not finite; all four channels of an empty pixel
    become exactly 0 after normalisation. The division is a true float32 division so that the
    C++ engine, doing the same, sees identical bits in the kNN comparisons.

    With ``intensity`` (raw, in the model's units; negative = unknown) the result has a fifth
    channel: the intensity, or -1 for an empty pixel or an unknown intensity.
    """
    raw = torch.stack([rng, x, y, z], dim=-3).to(torch.float32)
    mean = torch.tensor(MEANS, dtype=torch.float32).view(4, 1, 1)
    std = torch.tensor(STDS, dtype=torch.float32).view(4, 1, 1)
    valid = torch.isfinite(rng) & (rng > 0)
    valid = valid & torch.isfinite(raw).all(dim=-3)
    out = (raw - mean) / std
    out = torch.where(valid.unsqueeze(-3), out, torch.zeros_like(out))
    if intensity is None:
        return out
    i = intensity.to(torch.float32)
    known = valid & torch.isfinite(i) & (i >= 0)
    i = torch.where(known, i, torch.full_like(i, UNKNOWN_INTENSITY))
    return torch.cat([out, i.unsqueeze(-3)], dim=-3)


def intensity_features(intensity: torch.Tensor) -> torch.Tensor:
    """``[B, H, W]`` intensity channel of the input -> ``[B, 4, H, W]``: log1p(min(I, 255)) /
    log(256), I < 0.5 (zero), I < 8 (dim), 1; all four 0 where the intensity is unknown."""
    known = intensity >= 0
    i = torch.clamp(intensity, 0.0, INTENSITY_FULL_SCALE)
    one = torch.ones_like(i)
    feats = torch.stack([torch.log1p(i) / math.log1p(INTENSITY_FULL_SCALE),
                         (i < INTENSITY_ZERO_BELOW).to(i.dtype), (i < INTENSITY_DIM_BELOW).to(i.dtype), one], dim=1)
    return torch.where(known.unsqueeze(1), feats, torch.zeros_like(feats))


def _stable_smallest(dist: torch.Tensor, k: int) -> torch.Tensor:
    """Indices of the k smallest entries along dim 1, ascending, ties -> lower index first."""
    return torch.sort(dist, dim=1, stable=True)[1][:, :k]


class KNNConvBlock(nn.Module):
    """kNN 'convolution' over the current (5x5) and previous (7x7) scan; ReLU on both."""

    def __init__(self, in_chans: int = 4, stem_size: int = 32, temporal_key: str = "range",
                 temporal_size: Optional[int] = None):
        super().__init__()
        temporal_size = stem_size if temporal_size is None else temporal_size
        if temporal_key not in TEMPORAL_KEYS:
            raise ValueError(f"temporal_key must be one of {TEMPORAL_KEYS}, got {temporal_key!r}")
        self.temporal_key = temporal_key
        self.search = SPATIAL_WINDOW
        self.pre_search = TEMPORAL_WINDOW
        self.knn_nr = KNN
        self.out_channels = stem_size
        self.temporal_channels = temporal_size
        self.range_weight = Parameter(torch.empty(in_chans, stem_size, 3, 3))
        self.pre_range_weight = Parameter(torch.empty(in_chans - 1, temporal_size, 3, 3))
        init.kaiming_uniform_(self.range_weight, a=math.sqrt(5))
        init.kaiming_uniform_(self.pre_range_weight, a=math.sqrt(5))

    def select(self, cur: torch.Tensor, pre: torch.Tensor):
        """Returns (spatial_idx [B,9,L], temporal_idx [B,9,L]) window indices, L = H*W."""
        k5, k7 = self.search, self.pre_search
        win_range = F.unfold(cur[:, 0:1], kernel_size=k5, padding=k5 // 2)
        centre = win_range[:, (k5 * k5) // 2:(k5 * k5) // 2 + 1]
        dist = torch.abs(win_range - centre)
        dist[:, (k5 * k5) // 2] = -1.0
        key_channel = 0 if self.temporal_key == "range" else 1
        pre_key = F.unfold(pre[:, key_channel:key_channel + 1], kernel_size=k7, padding=k7 // 2)
        tdist = torch.abs(pre_key - centre)
        return _stable_smallest(dist, self.knn_nr), _stable_smallest(tdist, self.knn_nr)

    @staticmethod
    def spherical(d: torch.Tensor) -> torch.Tensor:
        """d: [B, 3, K, L] offsets -> [B, 3, K, L] (rho, theta, phi) with the reference's
        aliasing: phi = atan2(theta^2, rho^2)."""
        dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
        xy = dx * dx + dy * dy
        rho = torch.sqrt(xy + dz * dz)
        theta = torch.atan2(torch.sqrt(xy), dz * dz)
        phi = torch.atan2(theta * theta, rho * rho)
        return torch.stack([rho, theta, phi], dim=1)

    def forward(self, cur: torch.Tensor, pre: torch.Tensor, extras: Optional[Dict] = None):
        B, _, H, W = cur.shape
        k5, k7, K = self.search, self.pre_search, self.knn_nr
        sidx, tidx = self.select(cur, pre)
        if extras is not None:
            extras["knn.spatial.index"] = sidx.view(B, K, H, W)
            extras["knn.temporal.index"] = tidx.view(B, K, H, W)

        win = F.unfold(cur, kernel_size=k5, padding=k5 // 2).view(B, 4, k5 * k5, H * W)
        gathered = torch.gather(win, 2, sidx.unsqueeze(1).expand(B, 4, K, H * W))
        spatial = torch.matmul(self.range_weight.reshape(self.out_channels, -1),
                               gathered.reshape(B, 4 * K, H * W))

        pwin = F.unfold(pre[:, 1:4], kernel_size=k7, padding=k7 // 2).view(B, 3, k7 * k7, H * W)
        pts = torch.gather(pwin, 2, tidx.unsqueeze(1).expand(B, 3, K, H * W))
        anchors = cur[:, 1:4].reshape(B, 3, 1, H * W)
        sph = self.spherical(pts - anchors)
        temporal = torch.matmul(self.pre_range_weight.reshape(self.temporal_channels, -1),
                                sph.reshape(B, 3 * K, H * W))
        return (F.relu(spatial).view(B, self.out_channels, H, W),
                F.relu(temporal).view(B, self.temporal_channels, H, W))


class MGABlock(nn.Module):
    """Motion-guided attention: the previous scan's features gate the current ones."""

    def __init__(self, in_size: int = 64, out_size: int = 64):
        super().__init__()
        self.conv1 = nn.Conv2d(in_size, out_size, 1, bias=True)
        self.conv2 = nn.Conv2d(in_size, 1, 1, bias=True)

    def forward(self, x, pre_x, extras: Optional[Dict] = None):
        a = torch.sigmoid(self.conv2(pre_x))
        s = a * x
        v = torch.softmax(self.conv1(F.adaptive_avg_pool2d(s, 1)), dim=1) * s.shape[1]
        if extras is not None:
            extras["attentionBlock.spatial"] = a
            extras["attentionBlock.channel"] = v.flatten(1)
        return s * v + x


ARCH_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "models", "arch")
DEFAULT_ARCH_PATH = os.path.join(ARCH_DIR, "4denoisenet.json")
LEAKY_SLOPE = 0.01


def load_arch(arch=None) -> dict:
    """A network description (models/arch/*.json, read by the C++ engine too): None for the
    default 4DenoiseNet, a path, a JSON text or an already parsed dict."""
    if arch is None:
        arch = DEFAULT_ARCH_PATH
    if isinstance(arch, dict):
        return arch
    if arch.lstrip().startswith("{"):
        return json.loads(arch)
    with open(arch) as f:
        return json.load(f)


def arch_text(arch=None) -> str:
    """The description as the compact JSON text a weight file's `network` metadata carries."""
    return json.dumps(load_arch(arch), separators=(",", ":"))


# Ops without parameters of their own.
PARAMETERLESS = ("concat", "avg_pool", "pixel_shuffle", "intensity")


def _inputs(op: dict):
    return op.get("inputs", [op["input"]] if "input" in op else [])


def _module_of(op: dict) -> str:
    name = op.get("weight") if op["op"].startswith("knn_") else op.get("param", op["name"])
    return name.split(".")[0]


class FourDenoiseNet(nn.Module):
    """The network of a description (``arch``: see ``load_arch``; default 4DenoiseNet).
    ``forward(current, previous)`` -> class probabilities [B, 3, H, W].

    Modules sit under the description's parameter names (``resBlock1.conv2``,
    ``attentionBlock``, ``KNNBlock``), registered module by module in the description's
    ``modules`` order, so state dicts of the published implementation load unchanged and a
    seeded initialisation draws the same values. Pass ``extras={}`` to collect every named
    intermediate (kNN, pooling, attention and head outputs, aliases) under its NETWORK.md name.
    """

    def __init__(self, nclasses: int = 3, temporal_key: str = "range", arch=None):
        super().__init__()
        self.arch = load_arch(arch)
        self.nclasses = nclasses
        self.ops = self.arch["ops"]
        channels = list(self.arch.get("input", {}).get("channels", CHANNELS))
        if channels not in (list(CHANNELS), list(CHANNELS) + ["intensity"]):
            raise ValueError(f"input channels must be {list(CHANNELS)}, optionally + ['intensity'], got {channels}")
        self.input_channels = len(channels)
        self._channels: Dict[str, int] = {"input.current": 4, "input.previous": 4}
        for op in self.ops:
            self._channels[op["name"]] = self._out_channels(op)
        modules = list(self.arch.get("modules", []))
        for op in self.ops:
            if op["op"] not in PARAMETERLESS and _module_of(op) not in modules:
                modules.append(_module_of(op))
        for module in modules:
            self._build_module(module, temporal_key)
        self._knn = tuple(next(op["name"] for op in self.ops if op["op"] == k)
                          for k in ("knn_spatial", "knn_temporal"))
        self.dropouts = nn.ModuleDict({op["name"].replace(".", "_"): nn.Dropout2d(p=op["dropout"])
                                       for op in self.ops if op.get("dropout")})

    def _out_channels(self, op: dict) -> int:
        kind = op["op"]
        ins = [self._channels[i] for i in _inputs(op)]
        if kind in ("knn_spatial", "knn_temporal", "conv"):
            return op["out"]
        if kind == "intensity":
            if op.get("out") != INTENSITY_FEATURES or _inputs(op) != ["input.current"]:
                raise ValueError(f"op {op['name']}: 'intensity' reads ['input.current'] and has out {INTENSITY_FEATURES}")
            if self.input_channels != 5:
                raise ValueError(f"op {op['name']}: the input must list 'intensity'")
            return INTENSITY_FEATURES
        if kind == "concat":
            return sum(ins)
        if kind == "pixel_shuffle":
            return ins[0] // 4
        if kind == "head":
            return op["classes"]
        return ins[0]

    def _build_module(self, module: str, temporal_key: str) -> None:
        ops = [op for op in self.ops if op["op"] not in PARAMETERLESS and _module_of(op) == module]
        if ops[0]["op"].startswith("knn_"):
            by_kind = {op["op"]: op for op in ops}
            self.add_module(module, KNNConvBlock(4, by_kind["knn_spatial"]["out"], temporal_key,
                                                 by_kind["knn_temporal"]["out"]))
            return
        if ops[0]["op"] == "attention":
            self.add_module(module, MGABlock(self._channels[_inputs(ops[0])[0]],
                                             self._channels[_inputs(ops[0])[0]]))
            return
        if ops[0]["op"] == "head":
            self.add_module(module, nn.Conv2d(self._channels[ops[0]["input"]], ops[0]["classes"], 1))
            return
        container = nn.Module()
        self.add_module(module, container)
        for op in ops:
            k, d = op.get("kernel", 1), op.get("dilation", 1)
            conv = nn.Conv2d(self._channels[op["input"]], op["out"], k, dilation=d, padding=op.get("pad", 0))
            container.add_module(op["name"].split(".", 1)[1], conv)
            if op.get("bn"):
                container.add_module(op["bn"].split(".", 1)[1], nn.BatchNorm2d(op["out"]))

    def _submodule(self, dotted: str) -> nn.Module:
        m = self
        for part in dotted.split("."):
            m = getattr(m, part)
        return m

    @property
    def temporal_key(self) -> str:
        return self.KNNBlock.temporal_key

    def forward(self, current: torch.Tensor, previous: torch.Tensor,
                extras: Optional[Dict[str, torch.Tensor]] = None) -> torch.Tensor:
        probs = torch.softmax(self.forward_logits(current, previous, extras), dim=1)
        if extras is not None:
            extras["probabilities"] = probs
        return probs

    def forward_logits(self, current: torch.Tensor, previous: torch.Tensor,
                       extras: Optional[Dict[str, torch.Tensor]] = None) -> torch.Tensor:
        """The graph up to the logits (training takes the softmax inside its losses)."""
        c = self.input_channels
        if current.shape != previous.shape or current.dim() != 4 or current.shape[1] != c:
            raise ValueError(f"expected two [B, {c}, H, W] inputs, got {tuple(current.shape)} "
                             f"and {tuple(previous.shape)}")
        intensity = current[:, 4] if c == 5 else None
        current, previous = current[:, :4], previous[:, :4]
        if current.shape[2] % 2 or current.shape[3] % 2:
            raise ValueError(f"H and W must be even, got {tuple(current.shape[2:])}")
        t: Dict[str, torch.Tensor] = {"input.current": current, "input.previous": previous}
        named: Dict[str, torch.Tensor] = {}
        for op in self.ops:
            kind, name = op["op"], op["name"]
            x = [t[i] for i in _inputs(op)]
            if kind in ("knn_spatial", "knn_temporal"):
                if name not in t:  # one kNN pass computes both
                    t[self._knn[0]], t[self._knn[1]] = self.KNNBlock(current, previous, extras)
                out = t[name]
            elif kind == "conv":
                out = F.leaky_relu(self._submodule(name)(x[0]), LEAKY_SLOPE)
                if op.get("bn"):
                    out = self._submodule(op["bn"])(out)
                if op.get("residual"):
                    out = t[op["residual"]] + out
            elif kind == "intensity":
                out = intensity_features(intensity)
            elif kind == "concat":
                out = torch.cat(x, dim=1)
            elif kind == "avg_pool":
                out = F.avg_pool2d(x[0], kernel_size=3, stride=2, padding=1)
            elif kind == "pixel_shuffle":
                out = F.pixel_shuffle(x[0], 2)
            elif kind == "attention":
                out = self._submodule(op.get("param", name))(x[0], x[1], extras)
            elif kind == "head":
                out = self._submodule(op.get("param", name))(x[0])
            else:
                raise ValueError(f"unknown op {kind!r} in network {self.arch.get('name')!r}")
            if op.get("dropout"):
                out = self.dropouts[name.replace(".", "_")](out)
            t[name] = out
            if kind not in ("conv", "concat", "pixel_shuffle"):
                named[name] = out
            if op.get("alias"):
                named[op["alias"]] = out
        if extras is not None:
            extras["input.current.normalised"] = current
            extras["input.previous.normalised"] = previous
            extras.update(named)
        return t[self.ops[-1]["name"]]


# The published code calls the top-level module NN.
NN = FourDenoiseNet


def randomise_batchnorm(model: nn.Module, generator: torch.Generator) -> None:
    """Gives every BN non-trivial affine parameters and running statistics (tests only)."""
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, nn.BatchNorm2d):
                c = m.num_features
                m.weight.copy_(0.5 + torch.rand(c, generator=generator))
                m.bias.copy_(0.2 * torch.randn(c, generator=generator))
                m.running_mean.copy_(0.3 * torch.randn(c, generator=generator))
                m.running_var.copy_(0.25 + torch.rand(c, generator=generator) * 1.5)
                m.num_batches_tracked.fill_(1000)
