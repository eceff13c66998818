"""Trains 4DenoiseNet on CPU from labelled scans written by the C++ simulator.

Data flow (one projection code path): `lidar-denoise simulate` writes point lists with labels
(SemanticKITTI layout, snow = 110); this script re-projects them with `projection.project`,
the same spherical projection the C++ engine runs (`SphericalProjector`; parity is checked by
the golden tests), so training sees exactly the images the deployed engine sees.

Recipe (the reference trainer's, adapted to two CPU cores):
- loss: class-weighted cross-entropy + Lovasz-Softmax over non-empty pixels; class weights are
  the square root of the reference's 1 / (frequency + 0.001), frequencies measured on the
  training data: the full inverse frequency (snow ~46x non-snow) pushes the deployed
  probability-0.5 decision towards removing non-snow points;
- optimiser: Adam (lr 1e-3, weight decay 1e-4) with linear warm-up and cosine decay, the
  default because it converges in the few thousand steps two cores allow; `--optimizer sgd`
  gives the reference's SGD (lr 0.01, momentum 0.9, weight decay 1e-4, same schedule);
- augmentations, each with p = 0.5: random point drop before projection, translation,
  rotation about z, flip about the y axis (x -> -x); static sequences additionally get a random
  ego motion between the two scans (p = 0.5) so the temporal branch never learns that the
  world stands still;
- azimuth crops (default 512 of 2048 columns) of the same columns in both scans;
- SnowyKITTI frames (`--snowykitti`) always get uniform range jitter of +-5 cm: their snow
  sits on a 0.1 m range grid, and with a 10 cm jitter window the range modulo 0.1 m carries no
  information left;
- checkpoints (model, optimiser, step, RNG state) every `--checkpoint-minutes` and at the end:
  rerunning the same command resumes; `--time-budget-min` stops cleanly when time is up;
- validation IoU on held-out simulated sequences (`--val`, `--val-source`) and, for
  monitoring only, on held-out SnowyKITTI dev frames (`--monitor`, frames 25-29 by default;
  never the validation frames 30-39) with and without +-1 cm jitter. Nothing is selected or
  tuned on the monitor frames: the last checkpoint is the result;
- networks that read intensity (`--arch models/arch/4denoisenet-intensity.json`, NETWORK.md
  §7): every source's intensity in the model's 0..255 (`intensity=auto` scales 0..1
  reflectance by 255; SnowyKITTI's artefact intensity is unknown), `--intensity-dropout` of
  the pairs given with unknown intensity, and `--dark-returns`, a share of non-snow points set
  to 0 (real surfaces read 0 far more often than simulated ones). With `--init`, the file's
  weights are widened to the description with zero weights for the new inputs.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import export as export_lib  # noqa: E402
import model as model_lib  # noqa: E402
import projection  # noqa: E402

EMPTY, NON_SNOW, SNOW = 0, 1, 2


# ---- data --------------------------------------------------------------------------------

# SemanticKITTI classes whose loss a thin-structure weight multiplies: a few points wide,
# alone against the sky, exactly what a filter that learned "sparse = snow" deletes.
THIN_CLASSES = (11, 15, 30, 31, 32, 80, 81, 252, 253, 254, 255, 256, 257, 258, 259)


@dataclass
class Projection:
    """The spherical projection of one source: rows, columns and vertical field of view."""
    height: int = model_lib.DEFAULT_HEIGHT
    width: int = model_lib.DEFAULT_WIDTH
    fov_up_deg: float = model_lib.FOV_UP_DEG
    fov_down_deg: float = model_lib.FOV_DOWN_DEG
    ring_elevations_deg: Optional[Tuple[float, ...]] = None  # one row per ring (descending)
    ring_origin_height_m: float = 0.0


@dataclass
class Scan:
    points: np.ndarray  # [N, 3] float32
    snow: np.ndarray    # [N] bool
    thin: Optional[np.ndarray] = None  # [N] bool: non-snow point of a thin-structure class
    intensity: Optional[np.ndarray] = None  # [N] float32 in the model's units (0..255); None: unknown


@dataclass
class Sequence_:
    name: str
    scans: List[Scan]
    static: bool        # recorded almost standing still: add ego motion between the scans
    range_jitter_m: float
    projection: Projection = None
    # Real snow pasted into this sequence's scans with probability `paste_share`: pairs of the
    # snow points of two consecutive scans of a real snowy drive (see SnowBank).
    paste_bank: Optional["SnowBank"] = None
    paste_share: float = 0.0
    paste_dz_m: float = 0.0  # added to the pasted snow's z: the sensors' mounting heights differ

    def __post_init__(self):
        if self.projection is None:
            self.projection = Projection()


def _frame_files(seq_dir: str, layout: str) -> List[Tuple[int, str, str]]:
    pts_dir, lbl_dir = ("velodyne", "labels") if layout == "semantickitti" else ("snow_velodyne", "snow_labels")
    names = sorted(f for f in os.listdir(os.path.join(seq_dir, pts_dir)) if f.endswith(".bin"))
    out = []
    for f in names:
        stem = f[:-4]
        out.append((int(stem), os.path.join(seq_dir, pts_dir, f), os.path.join(seq_dir, lbl_dir, stem + ".label")))
    return out


def find_sequences(root: str) -> List[str]:
    """Every directory at or below `root` that holds velodyne/ or snow_velodyne/, sorted."""
    seqs = sorted(d for d, subdirs, _ in os.walk(root) if "velodyne" in subdirs or "snow_velodyne" in subdirs)
    if not seqs:
        raise SystemExit(f"train.py: no labelled sequences under {root}")
    return seqs


def intensity_scale_of(raw_intensity: np.ndarray, setting: str) -> Optional[float]:
    """The factor that takes a scan's stored intensity to the model's units (0..255, the
    drivers' reflectivity byte): `setting` is a number, "none" (unknown) or "auto" (x 255 for
    0..1 reflectance as KITTI stores it, else 1)."""
    if setting == "none":
        return None
    if setting == "auto":
        return 255.0 if raw_intensity.size and float(np.max(raw_intensity)) <= 1.0 else 1.0
    return float(setting)


def load_sequence(seq_dir: str, frames: Optional[Tuple[int, int]] = None, static: bool = False,
                  range_jitter_m: float = 0.0, projection_: Optional[Projection] = None,
                  snow_label: Optional[int] = None, intensity: str = "auto") -> Sequence_:
    """A labelled sequence. `intensity` (see intensity_scale_of) is ignored for the SnowyKITTI
    layout: its intensities are a simulation artefact (snow bright, 81 % of other points 0) and
    count as unknown."""
    layout = "semantickitti" if os.path.isdir(os.path.join(seq_dir, "velodyne")) else "snowykitti"
    if snow_label is None:
        snow_label = 110 if layout == "semantickitti" else 1
    scans = []
    for index, bin_path, label_path in _frame_files(seq_dir, layout):
        if frames is not None and not (frames[0] <= index <= frames[1]):
            continue
        raw = np.fromfile(bin_path, dtype="<f4")
        if raw.size % 4:
            raise SystemExit(f"train.py: {bin_path}: not a whole number of points")
        raw = raw.reshape(-1, 4)
        labels = np.fromfile(label_path, dtype="<u4")
        if labels.size != raw.shape[0]:
            raise SystemExit(f"train.py: {label_path}: {labels.size} labels for {raw.shape[0]} points")
        keep = ~np.all(raw == -1.0, axis=1) & np.isfinite(raw[:, :3]).all(axis=1)
        keep &= np.linalg.norm(raw[:, :3], axis=1) > 0
        cls = labels[keep] & 0xFFFF
        snow = cls == snow_label
        thin = np.isin(cls, THIN_CLASSES) & ~snow if layout == "semantickitti" else None
        scale = intensity_scale_of(raw[keep, 3], intensity) if layout == "semantickitti" else None
        scan_intensity = None if scale is None else (raw[keep, 3] * scale).astype(np.float32)
        scans.append(Scan(raw[keep, :3].copy(), snow, thin, scan_intensity))
    if len(scans) < 2:
        raise SystemExit(f"train.py: {seq_dir}: need at least two consecutive frames, found {len(scans)}")
    return Sequence_(seq_dir, scans, static, range_jitter_m, projection_)


@dataclass
class SnowBank:
    """The falling snow of consecutive real scans, in their sensor frame: (previous, current)
    pairs. Pasted into clean or lightly snowed scans it puts real, clustered, moving snow
    around poles, signs and people, and makes heavier snowfall than the drive it came from."""
    pairs: List[Tuple[np.ndarray, np.ndarray]]  # [N, 4]: x, y, z, intensity (-1: unknown)

    @staticmethod
    def from_sequences(sequences: List[Sequence_]) -> "SnowBank":
        def snow_of(scan: Scan) -> np.ndarray:
            i = scan.intensity if scan.intensity is not None else np.full(len(scan.points), -1.0, np.float32)
            return np.concatenate([scan.points, i[:, None]], axis=1)[scan.snow]
        pairs = [(snow_of(s.scans[i - 1]), snow_of(s.scans[i])) for s in sequences for i in range(1, len(s.scans))]
        pairs = [p for p in pairs if len(p[0]) and len(p[1])]
        if not pairs:
            raise SystemExit("train.py: --snow-bank: no consecutive scans with snow")
        return SnowBank(pairs)

    def draw(self, rng: np.random.Generator) -> Tuple[np.ndarray, np.ndarray]:
        """One pair, mirrored left-right half of the time (the wake stays behind the vehicle)."""
        pre, cur = self.pairs[rng.integers(len(self.pairs))]
        if rng.random() < 0.5:
            mirror = np.array([1.0, -1.0, 1.0, 1.0], dtype=np.float32)
            pre, cur = pre * mirror, cur * mirror
        return pre, cur


def paste_snow(points: np.ndarray, snow: np.ndarray, thin: Optional[np.ndarray],
               intensity: Optional[np.ndarray], extra: np.ndarray):
    """The scan with `extra` snow points ([N, 4] with intensity) added. Projection keeps the
    nearest point of a pixel, so pasted snow occludes what lies behind it and is itself hidden
    behind nearer surfaces."""
    points = np.concatenate([points, extra[:, :3].astype(np.float32)])
    snow = np.concatenate([snow, np.ones(len(extra), dtype=bool)])
    if thin is not None:
        thin = np.concatenate([thin, np.zeros(len(extra), dtype=bool)])
    if intensity is not None:
        intensity = np.concatenate([intensity, extra[:, 3].astype(np.float32)])
    return points, snow, thin, intensity


def jitter_range(points: np.ndarray, jitter_m: float, rng: np.random.Generator) -> np.ndarray:
    if jitter_m <= 0:
        return points
    r = np.linalg.norm(points, axis=1, keepdims=True)
    r_new = np.maximum(r + rng.uniform(-jitter_m, jitter_m, size=r.shape), 1e-3)
    return (points * (r_new / r)).astype(np.float32)


def rigid(points: np.ndarray, yaw: float, t: Sequence[float], flip_x: bool) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=np.float32)
    out = points @ rot.T + np.asarray(t, dtype=np.float32)
    if flip_x:
        out[:, 0] = -out[:, 0]
    return out.astype(np.float32)


def to_image(points: np.ndarray, snow: np.ndarray, geometry: Projection, thin: Optional[np.ndarray] = None,
             intensity: Optional[np.ndarray] = None, intensity_input: bool = False):
    """Network input [4, H, W] ([5, H, W] with `intensity_input`: the intensity of the point
    that won each pixel, -1 where `intensity` is None), per-pixel class [H, W] (label of the
    point that won the pixel) and per-pixel thin-structure mask [H, W] (bool)."""
    height, width = geometry.height, geometry.width
    if intensity_input:
        known = intensity if intensity is not None else np.full(len(points), -1.0, np.float32)
        points = np.concatenate([points, known[:, None].astype(np.float32)], axis=1)
    proj = projection.project(points, height, width, geometry.fov_up_deg, geometry.fov_down_deg,
                              geometry.ring_elevations_deg, geometry.ring_origin_height_m)
    target = np.zeros((height, width), dtype=np.int64)
    target[proj["mask"]] = NON_SNOW
    # The nearest point wins a pixel; its label must be the one scored.
    rows, cols = proj["row"], proj["col"]
    ok = rows >= 0
    r_o, c_o = rows[ok], cols[ok]
    d = np.linalg.norm(points[ok, :3], axis=1)
    won = np.abs(proj["range"][r_o, c_o] - d) < 1e-6
    snow_pix = won & snow[ok]
    target[r_o[snow_pix], c_o[snow_pix]] = SNOW
    thin_map = np.zeros((height, width), dtype=bool)
    if thin is not None:
        thin_pix = won & thin[ok]
        thin_map[r_o[thin_pix], c_o[thin_pix]] = True
    x = model_lib.normalise(*(torch.from_numpy(proj[k]) for k in ("range", "x", "y", "z")),
                            intensity=torch.from_numpy(proj["intensity"]) if intensity_input else None)
    return x, torch.from_numpy(target), torch.from_numpy(thin_map)


def make_pair(seq: Sequence_, i: int, rng: np.random.Generator, augment: bool, intensity_input: bool = False,
              intensity_dropout: float = 0.0, dark_returns: float = 0.0):
    """(current input, previous input, current per-pixel class, current thin-structure mask).
    With `intensity_input` the inputs carry the intensity channel; `intensity_dropout` is the
    share of training pairs whose intensity is given as unknown (the model must still work
    where a sensor's intensity cannot be used). `dark_returns` sets the intensity of a random
    share of the non-snow points (uniform in [0, 2 x dark_returns] per pair) to 0: 3-9 % of
    real non-snow returns read 0 (and 24-28 % of KITTI's poles and signs), 0.1 % of the
    simulation's, and a model must not learn that 0 alone means snow."""
    cur, pre = seq.scans[i], seq.scans[i - 1]
    cur_pts, pre_pts = cur.points, pre.points
    cur_snow, pre_snow = cur.snow, pre.snow
    cur_thin = cur.thin
    cur_int = cur.intensity if intensity_input else None
    if augment and intensity_dropout > 0 and rng.random() < intensity_dropout:
        cur_int = None
    if augment and cur_int is not None and dark_returns > 0:
        dark = ~cur_snow & (rng.random(len(cur_int)) < rng.uniform(0.0, 2.0 * dark_returns))
        cur_int = np.where(dark, np.float32(0.0), cur_int)
    if augment and seq.paste_bank is not None and rng.random() < seq.paste_share:
        extra_pre, extra_cur = seq.paste_bank.draw(rng)
        lift = np.array([0.0, 0.0, seq.paste_dz_m, 0.0], dtype=np.float32)
        extra_pre, extra_cur = extra_pre + lift, extra_cur + lift
        cur_pts, cur_snow, cur_thin, cur_int = paste_snow(cur_pts, cur_snow, cur_thin, cur_int, extra_cur)
        pre_pts, pre_snow, _, _ = paste_snow(pre_pts, pre_snow, None, None, extra_pre)
    if seq.range_jitter_m > 0:
        cur_pts = jitter_range(cur_pts, seq.range_jitter_m, rng)
        pre_pts = jitter_range(pre_pts, seq.range_jitter_m, rng)
    if augment:
        if rng.random() < 0.5:  # random point drop before projection
            frac = rng.uniform(0.0, 0.1)
            k1 = rng.random(len(cur_pts)) >= frac
            k0 = rng.random(len(pre_pts)) >= frac
            cur_pts, cur_snow, pre_pts, pre_snow = cur_pts[k1], cur_snow[k1], pre_pts[k0], pre_snow[k0]
            cur_thin = cur_thin[k1] if cur_thin is not None else None
            cur_int = cur_int[k1] if cur_int is not None else None
        yaw = rng.uniform(-math.pi, math.pi) if rng.random() < 0.5 else 0.0
        t = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-0.2, 0.2)) if rng.random() < 0.5 else (0, 0, 0)
        if seq.projection.ring_elevations_deg is not None:
            # A shifted point no longer lies on its ring's cone; rotation and flip keep it there.
            t = (0, 0, 0)
        flip = rng.random() < 0.5
        cur_pts = rigid(cur_pts, yaw, t, flip)
        pre_pts = rigid(pre_pts, yaw, t, flip)
        if seq.static and rng.random() < 0.5:
            # The previous scan seen from where the vehicle was one frame earlier.
            step = rng.uniform(0.0, 2.0)
            dyaw = math.radians(rng.uniform(-3.0, 3.0))
            pre_pts = rigid(pre_pts, dyaw, (step, 0.0, 0.0), False)
    x_cur, y_cur, thin_cur = to_image(cur_pts, cur_snow, seq.projection, cur_thin, cur_int, intensity_input)
    # The network reads the previous scan's geometry only.
    x_pre, _, _ = to_image(pre_pts, pre_snow, seq.projection, intensity_input=intensity_input)
    return x_cur, x_pre, y_cur, thin_cur


# ---- losses ------------------------------------------------------------------------------

def lovasz_grad(gt_sorted: torch.Tensor) -> torch.Tensor:
    gts = gt_sorted.sum()
    intersection = gts - gt_sorted.cumsum(0)
    union = gts + (1.0 - gt_sorted).cumsum(0)
    jaccard = 1.0 - intersection / union
    if gt_sorted.numel() > 1:
        jaccard[1:] = jaccard[1:] - jaccard[:-1]
    return jaccard


def lovasz_softmax(probs: torch.Tensor, labels: torch.Tensor, classes: Sequence[int]) -> torch.Tensor:
    """Lovasz-Softmax (Berman et al. 2018) over flat probabilities [P, C] and labels [P]; classes
    absent from the batch are skipped, as in the reference."""
    losses = []
    for c in classes:
        fg = (labels == c).float()
        if fg.sum() == 0:
            continue
        errors = (fg - probs[:, c]).abs()
        errors_sorted, perm = torch.sort(errors, descending=True)
        losses.append(torch.dot(errors_sorted, lovasz_grad(fg[perm])))
    if not losses:
        return probs.sum() * 0.0
    return torch.stack(losses).mean()


def loss_fn(logits: torch.Tensor, target: torch.Tensor, class_weights: torch.Tensor,
            thin: Optional[torch.Tensor] = None, thin_weight: float = 1.0) -> torch.Tensor:
    """Class-weighted cross-entropy (thin-structure pixels weigh `thin_weight` times their
    class) + Lovasz-Softmax."""
    pixel_w = class_weights[target]
    if thin is not None and thin_weight != 1.0:
        pixel_w = torch.where(thin, pixel_w * thin_weight, pixel_w)
    ce_all = F.cross_entropy(logits, target, reduction="none")
    ce = (ce_all * pixel_w).sum() / pixel_w.sum().clamp_min(1e-12)
    probs = torch.softmax(logits, dim=1).permute(0, 2, 3, 1).reshape(-1, logits.shape[1])
    flat = target.reshape(-1)
    valid = flat != EMPTY
    return ce + lovasz_softmax(probs[valid], flat[valid], (NON_SNOW, SNOW))


# ---- evaluation --------------------------------------------------------------------------

def snow_iou(model, pairs, threshold: float = 0.5) -> Dict[str, float]:
    """Snow IoU and share of non-snow removed over full frames (pixels, after projection)."""
    tp = fp = fn = nonsnow = thin_removed = thin_total = 0
    model.eval()
    with torch.no_grad():
        for x_cur, x_pre, y, thin in pairs:
            probs = model(x_cur[None], x_pre[None])[0]
            pred = probs[SNOW] > threshold
            valid = y != EMPTY
            truth = y == SNOW
            tp += int((pred & truth).sum())
            fp += int((pred & valid & ~truth).sum())
            fn += int((~pred & truth).sum())
            nonsnow += int((valid & ~truth).sum())
            if thin is not None:
                thin_removed += int((pred & thin).sum())
                thin_total += int(thin.sum())
    out = {"snow_iou": tp / max(tp + fp + fn, 1), "nonsnow_removed": fp / max(nonsnow, 1)}
    if thin_total:
        # Poles, signs, people and moving objects removed: the mistakes that cost the most.
        out["thin_removed"] = thin_removed / thin_total
    return out


# ---- training ----------------------------------------------------------------------------

def crop_start(thin: torch.Tensor, crop: int, rng: np.random.Generator, thin_share: float) -> int:
    """First column (even) of a training crop of an image whose thin-structure mask is `thin`
    [H, W]. With probability `thin_share`, and when the image has thin-structure pixels, the
    crop holds one of them, picked at random, somewhere in its middle half (hard-example
    sampling: a pole is a few pixels of a 64 x 2048 scan, so uniform crops rarely show one
    next to snow); otherwise it is uniform over the scan."""
    width = thin.shape[1]
    if thin_share > 0 and rng.random() < thin_share:
        columns = torch.nonzero(thin.any(dim=0)).flatten()
        if len(columns):
            centre = int(columns[int(rng.integers(len(columns)))])
            c0 = centre - crop // 2 + int(rng.integers(-(crop // 4), crop // 4 + 1))
            return min(max(c0, 0), width - crop) // 2 * 2
    return int(rng.integers(0, width - crop + 1)) // 2 * 2


def lr_at(step: int, total: int, warmup: int, base: float, time_fraction: float = 0.0) -> float:
    """Linear warm-up, then cosine decay to 1 % over whichever runs out first: the steps or the
    time budget (so a run cut short by the budget still ends with a decayed learning rate)."""
    if step < warmup:
        return base * (step + 1) / warmup
    p = min(1.0, max((step - warmup) / max(1, total - warmup), time_fraction))
    return base * (0.01 + 0.99 * 0.5 * (1.0 + math.cos(math.pi * p)))


def class_weights(sequences: List[Sequence_]) -> torch.Tensor:
    counts = np.zeros(3)
    for seq in sequences:
        for scan in seq.scans[:: max(1, len(seq.scans) // 3)]:
            _, y, _ = to_image(scan.points, scan.snow, seq.projection)
            counts += np.bincount(y.numpy().ravel(), minlength=3)
    freq = counts / counts.sum()
    return torch.tensor(np.sqrt(1.0 / (freq + 0.001)), dtype=torch.float32), freq


def save_checkpoint(path: str, model, optimiser, step: int, rng: np.random.Generator, elapsed: float, log):
    tmp = path + ".tmp"
    torch.save({"model": model.state_dict(), "optimiser": optimiser.state_dict(), "step": step,
                "rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
                "elapsed_s": elapsed, "log": log}, tmp)
    os.replace(tmp, path)  # an interrupted write never corrupts the last good checkpoint


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--train", action="append", default=[], help="simulated dataset root or sequence (repeatable)")
    p.add_argument("--snowykitti", default=None, help="SnowyKITTI sequence directory (frames --snowykitti-frames)")
    p.add_argument("--snowykitti-frames", default="0-24", help="training frame range of --snowykitti")
    p.add_argument("--val", action="append", default=[], help="held-out simulated dataset (repeatable)")
    p.add_argument("--monitor", default=None, help="SnowyKITTI sequence for monitoring IoU (frames --monitor-frames)")
    p.add_argument("--monitor-frames", default="25-29",
                   help="held-out frames of --monitor; they may not overlap --snowykitti-frames when both "
                        "name the same sequence (SnowyKITTI dev frames 30-39 are validation only: never "
                        "monitor on them)")
    p.add_argument("--out", required=True, help="output directory (checkpoint.pt, log.jsonl, model)")
    p.add_argument("--steps", type=int, default=4000)
    p.add_argument("--batch", type=int, default=1)
    p.add_argument("--crop", type=int, default=512, help="azimuth crop width (columns, even)")
    p.add_argument("--height", type=int, default=model_lib.DEFAULT_HEIGHT)
    p.add_argument("--width", type=int, default=model_lib.DEFAULT_WIDTH)
    p.add_argument("--optimizer", choices=("adam", "sgd"), default="adam")
    p.add_argument("--lr", type=float, default=None, help="base learning rate (adam 1e-3, sgd 1e-2)")
    p.add_argument("--warmup", type=int, default=200)
    p.add_argument("--snowykitti-share", type=float, default=0.3,
                   help="fraction of samples drawn from --snowykitti (the rest: simulated)")
    p.add_argument("--eval-every", type=int, default=500)
    p.add_argument("--checkpoint-minutes", type=float, default=5.0)
    p.add_argument("--time-budget-min", type=float, default=150.0)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--source", action="append", default=[], metavar="SPEC",
                   help="a labelled source with its own projection and sampling share: "
                        "path=DIR[,share=S][,frames=A-B][,height=H][,width=W][,fov_up=U][,fov_down=D][,rings=EVAL.json]"
                        "[,jitter=M][,static=0|1][,snow_label=L][,paste=P][,paste_dz=M][,intensity=auto|none|S] "
                        "(repeatable; SemanticKITTI "
                        "or SnowyKITTI layout; paste=P adds the real snow of --snow-bank to a share P of its samples, "
                        "raised by M metres for a sensor mounted at another height)")
    p.add_argument("--snow-bank", default=None, metavar="SPEC",
                   help="real falling snow to paste into sources with paste=P: path=DIR[,frames=A-B] "
                        "[,snow_label=L], SemanticKITTI layout; only training frames (never validation data)")
    p.add_argument("--val-source", action="append", default=[], metavar="SPEC",
                   help="held-out source, same syntax as --source (share ignored); logged as val:<name>")
    p.add_argument("--init", default=None, help="weight file to start from (fine-tuning)")
    p.add_argument("--arch", default=None,
                   help="network description to train (models/arch/*.json); with --init, the file's "
                        "weights widened to it (export.load_model), e.g. 4denoisenet-intensity.json")
    p.add_argument("--intensity-dropout", type=float, default=0.1,
                   help="share of training pairs given with unknown intensity (intensity models only)")
    p.add_argument("--dark-returns", type=float, default=0.06,
                   help="mean share of non-snow points whose intensity is set to 0 (intensity models only)")
    p.add_argument("--freeze-bn", action="store_true",
                   help="keep batch norm as folded in --init (statistics frozen, affine still trained)")
    p.add_argument("--thin-weight", type=float, default=1.0,
                   help="loss weight multiplier for non-snow points of thin classes (poles, signs, people, "
                        "riders, moving objects) in SemanticKITTI-labelled sources")
    p.add_argument("--thin-crop-share", type=float, default=0.0,
                   help="share of training crops placed around a thin-structure pixel (poles, signs, "
                        "people, moving objects) where the scan has one; the rest are uniform")
    p.add_argument("--model-name", default="4denoisenet-hdl64.safetensors")
    p.add_argument("--training-data", default=None, help="description stored in the weight file")
    return p.parse_args(argv)


def frame_range(text: str) -> Tuple[int, int]:
    a, b = text.split("-")
    return int(a), int(b)


@dataclass
class Source:
    name: str
    sequences: List[Sequence_]
    share: float


def ring_projection(path: str, width: Optional[int]) -> Projection:
    """The ring table `lidar-denoise eval --rings ... --json` used (its `projection` object, or
    the whole output): one row per ring, the sensor's columns unless `width` is given. An odd
    ring count gets one empty row below the last ring (the network pools rows in pairs)."""
    try:
        with open(path) as f:
            data = json.load(f)
    except (OSError, ValueError) as e:
        raise SystemExit(f"train.py: rings={path}: {e}")
    data = data.get("projection", data)
    rings = data.get("ring_elevations_deg")
    if not rings or "cols" not in data:
        raise SystemExit(f"train.py: rings={path}: no ring_elevations_deg and cols "
                         "(write it with `lidar-denoise eval --rings ... --json`)")
    return Projection(len(rings) + len(rings) % 2, width or int(data["cols"]),
                      ring_elevations_deg=tuple(float(e) for e in rings),
                      ring_origin_height_m=float(data.get("ring_origin_height_m", 0.0)))


def parse_source(spec: str) -> Source:
    """`path=DIR,share=0.4,height=128,fov_up=15.5,...` -> the sequences under DIR."""
    fields = {}
    for part in spec.split(","):
        key, sep, value = part.partition("=")
        if not sep or not value:
            raise SystemExit(f"train.py: --source {spec!r}: '{part}' is not key=value")
        fields[key.strip()] = value.strip()
    known = {"path", "share", "frames", "height", "width", "fov_up", "fov_down", "rings", "jitter", "static",
             "snow_label", "name", "paste", "paste_dz", "intensity"}
    unknown = set(fields) - known
    if unknown or "path" not in fields:
        raise SystemExit(f"train.py: --source {spec!r}: needs path=, unknown keys {sorted(unknown)}")
    geometry = Projection(int(fields.get("height", model_lib.DEFAULT_HEIGHT)),
                          int(fields.get("width", model_lib.DEFAULT_WIDTH)),
                          float(fields.get("fov_up", model_lib.FOV_UP_DEG)),
                          float(fields.get("fov_down", model_lib.FOV_DOWN_DEG)))
    if "rings" in fields:
        geometry = ring_projection(fields["rings"], int(fields["width"]) if "width" in fields else None)
    if geometry.height % 2 or geometry.width % 2 or geometry.fov_up_deg <= geometry.fov_down_deg:
        raise SystemExit(f"train.py: --source {spec!r}: height and width must be even, fov_up > fov_down")
    frames = frame_range(fields["frames"]) if "frames" in fields else None
    snow_label = int(fields["snow_label"]) if "snow_label" in fields else None
    seqs = [load_sequence(d, frames, static=fields.get("static", "0") == "1",
                          range_jitter_m=float(fields.get("jitter", 0.0)), projection_=geometry,
                          snow_label=snow_label, intensity=fields.get("intensity", "auto"))
            for d in find_sequences(fields["path"])]
    paste = float(fields.get("paste", 0.0))
    if not 0.0 <= paste <= 1.0:
        raise SystemExit(f"train.py: --source {spec!r}: paste must be in [0, 1]")
    for s in seqs:
        s.paste_share, s.paste_dz_m = paste, float(fields.get("paste_dz", 0.0))
    return Source(fields.get("name", os.path.basename(os.path.normpath(fields["path"]))), seqs,
                  float(fields.get("share", 1.0)))


def parse_snow_bank(spec: str) -> SnowBank:
    src = parse_source(spec)
    return SnowBank.from_sequences(src.sequences)


def main(argv=None) -> int:
    args = parse_args(argv)
    if not 0.0 <= args.thin_crop_share <= 1.0:
        raise SystemExit("train.py: --thin-crop-share must be in [0, 1]")
    if args.crop % 2 or args.crop > args.width:
        raise SystemExit("train.py: --crop must be even and at most --width")
    torch.set_num_threads(args.threads)
    os.makedirs(args.out, exist_ok=True)
    ckpt_path = os.path.join(args.out, "checkpoint.pt")
    log_path = os.path.join(args.out, "log.jsonl")

    sims = [load_sequence(s) for root in args.train for s in find_sequences(root)]
    kitti = [load_sequence(args.snowykitti, frame_range(args.snowykitti_frames), static=True,
                           range_jitter_m=0.05)] if args.snowykitti else []
    sources = [parse_source(spec) for spec in args.source]
    if sims:
        sources.append(Source("simulated", sims, 1.0 - (args.snowykitti_share if kitti else 0.0)))
    if kitti:
        sources.append(Source("snowykitti", kitti, args.snowykitti_share if (sims or sources) else 1.0))
    sources = [src for src in sources if src.share > 0]
    pasting = [s for src in sources for s in src.sequences if s.paste_share > 0]
    if pasting and not args.snow_bank:
        raise SystemExit("train.py: a source has paste=P but no --snow-bank was given")
    if args.snow_bank:
        bank = parse_snow_bank(args.snow_bank)
        print(f"snow bank: {len(bank.pairs)} scan pairs, "
              f"{sum(len(c) for _, c in bank.pairs) / len(bank.pairs):.0f} snow points per scan", flush=True)
        for s in pasting:
            s.paste_bank = bank
    if not sources:
        raise SystemExit("train.py: give --train, --snowykitti and/or --source")
    if args.batch > 1 and len({(s.projection.height) for src in sources for s in src.sequences}) > 1:
        raise SystemExit("train.py: --batch > 1 needs every source projected to the same height")
    if any(s.projection.width < args.crop for src in sources for s in src.sequences):
        raise SystemExit("train.py: --crop is wider than a source's image")
    vals = [load_sequence(s) for root in args.val for s in find_sequences(root)]
    val_sources = [parse_source(spec) for spec in args.val_source]
    for src in sources:
        print(f"train source {src.name}: {len(src.sequences)} sequences, "
              f"{sum(len(s.scans) for s in src.sequences)} frames, share {src.share:.2f}, "
              f"projection {src.sequences[0].projection}", flush=True)
    print(f"val: {len(vals)} simulated sequences, {len(val_sources)} sources", flush=True)

    rng = np.random.default_rng(args.seed)
    torch.manual_seed(args.seed)
    net = (export_lib.load_model(args.init, arch=args.arch).train() if args.init
           else model_lib.FourDenoiseNet(arch=args.arch))
    with_intensity = net.input_channels == 5
    if not 0.0 <= args.intensity_dropout <= 1.0:
        raise SystemExit("train.py: --intensity-dropout must be in [0, 1]")
    lr = args.lr if args.lr is not None else (1e-3 if args.optimizer == "adam" else 1e-2)
    if args.optimizer == "adam":
        opt = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=1e-4)
    else:
        opt = torch.optim.SGD(net.parameters(), lr=lr, momentum=0.9, weight_decay=1e-4)
    weights, freq = class_weights([s for src in sources for s in src.sequences])
    print(f"class frequencies (empty, non-snow, snow) {np.round(freq, 4).tolist()}, "
          f"weights {np.round(weights.numpy(), 2).tolist()}", flush=True)

    def set_training_mode():
        net.train()
        if args.freeze_bn:
            for m in net.modules():
                if isinstance(m, torch.nn.BatchNorm2d):
                    m.eval()

    step, elapsed_before, log = 0, 0.0, []
    if os.path.exists(ckpt_path):
        ck = torch.load(ckpt_path)
        net.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimiser"])
        step, elapsed_before, log = ck["step"], ck["elapsed_s"], ck.get("log", [])
        rng.bit_generator.state = ck["rng"]
        torch.set_rng_state(ck["torch_rng"])
        print(f"resumed at step {step} ({elapsed_before / 60:.1f} min trained)", flush=True)

    val_pairs = [make_pair(s, i, rng, False, with_intensity) for s in vals for i in range(1, len(s.scans))]
    monitor_pairs = {}
    if args.monitor:
        if args.snowykitti and os.path.samefile(args.monitor, args.snowykitti):
            a, b = frame_range(args.monitor_frames)
            c, d = frame_range(args.snowykitti_frames)
            if a <= d and c <= b:
                raise SystemExit(f"train.py: --monitor-frames {args.monitor_frames} overlap the training "
                                 f"frames {args.snowykitti_frames}")
        mon = load_sequence(args.monitor, frame_range(args.monitor_frames))
        monitor_pairs["dev"] = [make_pair(mon, i, rng, False, with_intensity) for i in range(1, len(mon.scans))]
        mon.range_jitter_m = 0.01
        monitor_pairs["dev_jitter"] = [make_pair(mon, i, np.random.default_rng(0), False, with_intensity)
                                       for i in range(1, len(mon.scans))]
    for src in val_sources:
        monitor_pairs["val:" + src.name] = [make_pair(s, i, np.random.default_rng(0), False, with_intensity)
                                            for s in src.sequences for i in range(1, len(s.scans))]

    def evaluate(tag: str):
        rec = {"step": step, "tag": tag, "minutes": round((elapsed_before + time.time() - t0) / 60, 2)}
        if val_pairs:
            rec["val"] = snow_iou(net, val_pairs)
        for name, pairs in monitor_pairs.items():
            rec[name] = snow_iou(net, pairs)
        set_training_mode()
        log.append(rec)
        with open(log_path, "a") as f:
            f.write(json.dumps(rec) + "\n")
        print("eval " + json.dumps(rec), flush=True)

    set_training_mode()
    t0 = time.time()
    last_ckpt = t0
    budget_s = args.time_budget_min * 60.0
    pools = [[(s, i) for s in src.sequences for i in range(1, len(s.scans))] for src in sources]
    shares = np.array([src.share for src in sources], dtype=np.float64)
    shares /= shares.sum()
    running = None
    while step < args.steps:
        if elapsed_before + time.time() - t0 > budget_s:
            print(f"time budget of {args.time_budget_min} min reached at step {step}", flush=True)
            break
        for g in opt.param_groups:
            g["lr"] = lr_at(step, args.steps, args.warmup, lr, (elapsed_before + time.time() - t0) / budget_s)
        xs, ps, ys, ts = [], [], [], []
        for _ in range(args.batch):
            pool = pools[int(rng.choice(len(pools), p=shares))]
            seq, i = pool[rng.integers(len(pool))]
            x_cur, x_pre, y, thin = make_pair(seq, i, rng, True, with_intensity, args.intensity_dropout,
                                              args.dark_returns)
            c0 = crop_start(thin, args.crop, rng, args.thin_crop_share)
            ts.append(thin[:, c0:c0 + args.crop])
            xs.append(x_cur[:, :, c0:c0 + args.crop])
            ps.append(x_pre[:, :, c0:c0 + args.crop])
            ys.append(y[:, c0:c0 + args.crop])
        logits = net.forward_logits(torch.stack(xs), torch.stack(ps))
        loss = loss_fn(logits, torch.stack(ys), weights, torch.stack(ts), args.thin_weight)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        step += 1
        running = float(loss) if running is None else 0.98 * running + 0.02 * float(loss)
        now = time.time()
        if step % 25 == 0:
            total = elapsed_before + now - t0
            rate = step / max(total, 1e-9)
            eta = min((args.steps - step) / max(rate, 1e-9), budget_s - total)
            print(f"step {step}/{args.steps} loss {running:.4f} lr {opt.param_groups[0]['lr']:.2e} "
                  f"{total / 60:.1f} min, eta {max(eta, 0) / 60:.1f} min", flush=True)
        if step % args.eval_every == 0:
            evaluate("periodic")
        if now - last_ckpt > args.checkpoint_minutes * 60:
            save_checkpoint(ckpt_path, net, opt, step, rng, elapsed_before + now - t0, log)
            last_ckpt = now
    evaluate("final")
    save_checkpoint(ckpt_path, net, opt, step, rng, elapsed_before + time.time() - t0, log)
    net.eval()
    description = args.training_data or (
        f"sources: {'; '.join(args.source + args.train)}; SnowyKITTI {args.snowykitti} frames "
        f"{args.snowykitti_frames} (+-5 cm range jitter); init {args.init}; thin weight {args.thin_weight}; "
        f"{step} steps, batch {args.batch}, crop {args.crop}, thin crops {args.thin_crop_share}, "
        f"snow bank {args.snow_bank}, "
        f"seed {args.seed}")
    model_path = os.path.join(args.out, args.model_name)
    export_lib.export_model(net, model_path, training_data=description,
                            extra={"training_steps": str(step), "training_minutes":
                                   f"{(elapsed_before + time.time() - t0) / 60:.1f}"})
    print(f"wrote {model_path}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
