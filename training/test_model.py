"""Self-checks of the reference network and its file formats.

    cd training && /usr/bin/python3 -m unittest test_model -v
"""

from __future__ import annotations

import json
import math
import os
import struct
import sys
import tempfile
import unittest

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import convert_reference  # noqa: E402
import export  # noqa: E402
import model as model_lib  # noqa: E402
import projection  # noqa: E402
import safetensors_io  # noqa: E402

GOLDEN_DIR = os.path.join(HERE, "..", "tests", "core", "nn", "golden")


def naive_knn(cur: np.ndarray, pre: np.ndarray, ws: np.ndarray, wt: np.ndarray, temporal_key: str):
    """Pixel-by-pixel kNN block written from the NETWORK.md text, sharing no code with model.py.
    cur, pre: float32 [4, H, W]; ws: [4, 32, 3, 3]; wt: [3, 32, 3, 3]."""
    _, H, W = cur.shape
    ws_m = ws.reshape(-1).reshape(32, 36).astype(np.float64)
    wt_m = wt.reshape(-1).reshape(32, 27).astype(np.float64)
    key_ch = 0 if temporal_key == "range" else 1
    out_s = np.zeros((32, H, W))
    out_t = np.zeros((32, H, W))
    idx_s = np.zeros((9, H, W), dtype=np.int64)
    idx_t = np.zeros((9, H, W), dtype=np.int64)

    def px(img, ch, r, c):
        return img[ch, r, c] if 0 <= r < H and 0 <= c < W else np.float32(0.0)

    for r in range(H):
        for c in range(W):
            centre = cur[0, r, c]
            cand = []
            for j in range(25):
                dr, dc = j // 5 - 2, j % 5 - 2
                d = np.float32(abs(np.float32(px(cur, 0, r + dr, c + dc) - centre)))
                cand.append((-1.0 if j == 12 else float(d), j))
            chosen = [j for _, j in sorted(cand)[:9]]
            idx_s[:, r, c] = chosen
            v = [float(px(cur, ch, r + j // 5 - 2, c + j % 5 - 2)) for ch in range(4) for j in chosen]
            out_s[:, r, c] = np.maximum(ws_m @ np.array(v), 0.0)

            cand = []
            for j in range(49):
                dr, dc = j // 7 - 3, j % 7 - 3
                d = np.float32(abs(np.float32(px(pre, key_ch, r + dr, c + dc) - centre)))
                cand.append((float(d), j))
            chosen = [j for _, j in sorted(cand)[:9]]
            idx_t[:, r, c] = chosen
            rho, theta, phi = [], [], []
            for j in chosen:
                q = (r + j // 7 - 3, c + j % 7 - 3)
                dx = float(px(pre, 1, *q)) - float(cur[1, r, c])
                dy = float(px(pre, 2, *q)) - float(cur[2, r, c])
                dz = float(px(pre, 3, *q)) - float(cur[3, r, c])
                rh = math.sqrt(dx * dx + dy * dy + dz * dz)
                th = math.atan2(math.sqrt(dx * dx + dy * dy), dz * dz)
                rho.append(rh)
                theta.append(th)
                phi.append(math.atan2(th * th, rh * rh))
            out_t[:, r, c] = np.maximum(wt_m @ np.array(rho + theta + phi), 0.0)
    return out_s, out_t, idx_s, idx_t


def structured_inputs(h: int, w: int, seed: int):
    """Normalised inputs with quantised ranges (exact ties), empty pixels and a shifted copy."""
    g = np.random.default_rng(seed)
    rng = np.round(g.uniform(2.0, 30.0, size=(h, w)) * 2) / 2  # 0.5 m steps -> many ties
    rng[g.random((h, w)) < 0.15] = 0.0
    az = np.linspace(-0.5, 0.5, w)[None, :]
    el = np.linspace(0.03, -0.4, h)[:, None]
    x, y, z = (rng * np.cos(el) * np.cos(az), rng * np.cos(el) * np.sin(az), rng * np.sin(el) * np.ones_like(az))
    cur = model_lib.normalise(*(torch.tensor(a, dtype=torch.float32) for a in (rng, x, y, z)))
    prng = np.roll(rng, 1, axis=1) * 1.01
    px, py, pz = (np.roll(a, 1, axis=1) * 1.01 for a in (x, y, z))
    pre = model_lib.normalise(*(torch.tensor(a, dtype=torch.float32) for a in (prng, px, py, pz)))
    return cur, pre


def reference_spherical_inplace(d: torch.Tensor) -> torch.Tensor:
    """The published code's conversion, step by step, including its in-place writes through
    views (d: [B, 3, K, L], modified and returned)."""
    xv = d[:, 0, :, :].unsqueeze(dim=1)
    yv = d[:, 1, :, :].unsqueeze(dim=1)
    zv = d[:, 2, :, :].unsqueeze(dim=1)
    xy = xv ** 2 + yv ** 2
    d[:, 0, :, :] = torch.sqrt(xy + zv ** 2)[:, 0]
    d[:, 1, :, :] = torch.arctan2(torch.sqrt(xy), zv ** 2)[:, 0]
    d[:, 2, :, :] = torch.arctan2(yv ** 2, xv ** 2)[:, 0]
    return d


class KnnBlockMatchesNaive(unittest.TestCase):
    def _check(self, temporal_key: str, seed: int):
        torch.manual_seed(seed)
        blk = model_lib.KNNConvBlock(temporal_key=temporal_key)
        cur, pre = structured_inputs(7, 9, seed)
        extras = {}
        with torch.no_grad():
            s, t = blk(cur[None], pre[None], extras)
        ns, nt, nis, nit = naive_knn(cur.numpy(), pre.numpy(), blk.range_weight.detach().numpy(),
                                     blk.pre_range_weight.detach().numpy(), temporal_key)
        np.testing.assert_array_equal(extras["knn.spatial.index"][0].numpy(), nis)
        np.testing.assert_array_equal(extras["knn.temporal.index"][0].numpy(), nit)
        np.testing.assert_allclose(s[0].numpy(), ns, atol=2e-5, rtol=1e-5)
        np.testing.assert_allclose(t[0].numpy(), nt, atol=2e-5, rtol=1e-5)
        self.assertGreater(float(s.abs().sum()), 0.0)
        self.assertGreater(float(t.abs().sum()), 0.0)

    def test_range_key(self):
        self._check("range", 3)

    def test_previous_x_key(self):
        self._check("previous_x", 4)

    def test_centre_always_first_and_ties_take_lower_index(self):
        blk = model_lib.KNNConvBlock()
        cur = torch.zeros(1, 4, 5, 5)
        cur[0, 0] = 0.5  # every pixel ties with the centre
        sidx, tidx = blk.select(cur, torch.zeros(1, 4, 5, 5))
        centre_pixel = 2 * 5 + 2
        self.assertEqual(sidx[0, :, centre_pixel].tolist(), [12, 0, 1, 2, 3, 4, 5, 6, 7])
        # previous scan empty: padding and empty pixels tie, lowest window indices win
        self.assertEqual(tidx[0, :, centre_pixel].tolist(), list(range(9)))

    def test_weight_is_a_row_major_view_not_a_transpose(self):
        blk = model_lib.KNNConvBlock()
        with torch.no_grad():
            blk.range_weight.zero_()
            blk.range_weight.view(-1)[5] = 1.0   # row 0, column 5 of the 32 x 36 view
        cur, pre = structured_inputs(6, 6, 1)
        extras = {}
        with torch.no_grad():
            s, _ = blk(cur[None], pre[None], extras)
        idx = extras["knn.spatial.index"][0]
        # column 5 = channel 0 (range) of neighbour rank 5
        r, c = 3, 3
        j = int(idx[5, r, c])
        expect = max(float(cur[0, r + j // 5 - 2, c + j % 5 - 2]), 0.0)
        self.assertAlmostEqual(float(s[0, 0, r, c]), expect, places=6)
        self.assertEqual(float(s[0, 1:].abs().sum()), 0.0)


class SphericalAliasing(unittest.TestCase):
    def test_matches_reference_inplace_code(self):
        torch.manual_seed(0)
        d = torch.randn(2, 3, 9, 40)
        ours = model_lib.KNNConvBlock.spherical(d.clone())
        ref = reference_spherical_inplace(d.clone())
        torch.testing.assert_close(ours, ref, rtol=0, atol=0)

    def test_third_channel_is_not_the_azimuth_formula(self):
        torch.manual_seed(1)
        d = torch.randn(1, 3, 9, 40)
        ours = model_lib.KNNConvBlock.spherical(d.clone())
        naive_azimuth = torch.atan2(d[:, 1] ** 2, d[:, 0] ** 2)
        self.assertGreater(float((ours[:, 2] - naive_azimuth).abs().max()), 0.1)
        rho, theta = ours[:, 0], ours[:, 1]
        torch.testing.assert_close(ours[:, 2], torch.atan2(theta ** 2, rho ** 2))


class NetworkShapes(unittest.TestCase):
    def test_intermediates_and_probabilities(self):
        net = model_lib.FourDenoiseNet().eval()
        cur, pre = structured_inputs(8, 16, 2)
        ex = {}
        with torch.no_grad():
            p = net(cur[None], pre[None], ex)
        self.assertEqual(tuple(p.shape), (1, 3, 8, 16))
        torch.testing.assert_close(p.sum(1), torch.ones(1, 8, 16))
        self.assertEqual(tuple(ex["resBlock1.out"].shape), (1, 64, 4, 8))
        self.assertEqual(tuple(ex["resBlock1.skip"].shape), (1, 64, 8, 16))
        self.assertEqual(tuple(ex["resBlock7.out"].shape), (1, 128, 4, 8))
        self.assertEqual(tuple(ex["upBlock6.out"].shape), (1, 32, 8, 16))

    def test_odd_size_rejected(self):
        net = model_lib.FourDenoiseNet().eval()
        with self.assertRaises(ValueError):
            net(torch.zeros(1, 4, 7, 16), torch.zeros(1, 4, 7, 16))

    def test_normalise_zeroes_empty_pixels(self):
        r = torch.tensor([[0.0, 12.12, -1.0, float("nan")]])
        n = model_lib.normalise(r, r, r, r)
        self.assertEqual(n[:, 0, 0].tolist(), [0.0] * 4)
        self.assertEqual(n[:, 0, 2].tolist(), [0.0] * 4)
        self.assertEqual(n[:, 0, 3].tolist(), [0.0] * 4)
        self.assertEqual(float(n[0, 0, 1]), 0.0)  # (12.12 - 12.12) / 12.32
        self.assertAlmostEqual(float(n[1, 0, 1]), (12.12 - 10.88) / 11.47, places=6)

    def test_reference_state_dict_names_load(self):
        names = set(model_lib.FourDenoiseNet().state_dict())
        for n in ("KNNBlock.range_weight", "KNNBlock.pre_range_weight", "resBlock1.conv5.weight",
                  "resBlock_pre.bn4.running_var", "resBlock7.conv4.weight", "upBlock6.conv4.weight",
                  "attentionBlock.conv1.weight", "attentionBlock.conv2.bias", "logits.weight"):
            self.assertIn(n, names)


def _random_model(seed: int, key: str = "range") -> model_lib.FourDenoiseNet:
    torch.manual_seed(seed)
    net = model_lib.FourDenoiseNet(temporal_key=key)
    model_lib.randomise_batchnorm(net, torch.Generator().manual_seed(seed))
    return net.eval()


class ExportRoundTrip(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.path = os.path.join(self.tmp.name, "w.safetensors")

    def tearDown(self):
        self.tmp.cleanup()

    def test_tensors_metadata_and_checksum(self):
        net = _random_model(5)
        meta = export.export_model(net, self.path, training_data="unit test")
        tensors, meta2 = safetensors_io.load(self.path)
        self.assertEqual(meta, meta2)
        self.assertEqual(list(tensors), export.expected_names())
        self.assertEqual(len(tensors), 78)
        self.assertFalse(any("running" in k or "num_batches" in k or ".bn1.weight" in k for k in tensors))
        bn = net.resBlock7.bn2
        scale = bn.weight.detach().double() / torch.sqrt(bn.running_var.double() + bn.eps)
        np.testing.assert_allclose(tensors["resBlock7.bn2.scale"], scale.numpy(), rtol=1e-6)
        np.testing.assert_allclose(tensors["resBlock7.bn2.shift"],
                                   (bn.bias.detach().double() - bn.running_mean.double() * scale).numpy(),
                                   rtol=1e-6, atol=1e-7)
        np.testing.assert_array_equal(tensors["upBlock6.conv3.weight"], net.upBlock6.conv3.weight.detach().numpy())
        for k in ("architecture", "version", "input_size", "normalisation", "class_names", "temporal_knn_key",
                  "training_data", "source_commit", "checksum", "checksum_algorithm", "fov_up_deg", "fov_down_deg"):
            self.assertIn(k, meta)
        self.assertEqual(meta["architecture"], "4DenoiseNet")
        self.assertEqual(meta["input_size"], "64x2048")
        with open(self.path, "rb") as f:
            blob = f.read()
        (n,) = struct.unpack("<Q", blob[:8])
        self.assertEqual(n % 8, 0)
        self.assertEqual(safetensors_io.data_checksum(blob[8 + n:]), meta["checksum"])

    def test_loaded_model_reproduces_original(self):
        net = _random_model(6)
        export.export_model(net, self.path)
        back = export.load_model(self.path)
        cur, pre = structured_inputs(8, 16, 7)
        with torch.no_grad():
            torch.testing.assert_close(back(cur[None], pre[None]), net(cur[None], pre[None]), atol=1e-5, rtol=1e-4)

    def test_corruption_is_detected(self):
        export.export_model(_random_model(7), self.path)
        with open(self.path, "rb") as f:
            blob = bytearray(f.read())
        blob[-3] ^= 0xFF
        with open(self.path, "wb") as f:
            f.write(blob)
        with self.assertRaisesRegex(ValueError, "sha256"):
            safetensors_io.load(self.path)
        with open(self.path, "wb") as f:
            f.write(struct.pack("<Q", 1 << 40) + b"{}")
        with self.assertRaisesRegex(ValueError, "header length"):
            safetensors_io.load(self.path)
        with open(self.path, "wb") as f:
            f.write(struct.pack("<Q", 40) + b'{"a":{"dtype":"F32","shape":[4],"data_offsets":[0,16]}}'[:40])
        with self.assertRaises(ValueError):
            safetensors_io.load(self.path)

    def test_mismatched_state_dict_rejected(self):
        sd = _random_model(8).state_dict()
        del sd["logits.bias"]
        with self.assertRaisesRegex(ValueError, "missing"):
            export.export_state_dict(sd, self.path)


class ConvertReference(unittest.TestCase):
    def test_trainer_checkpoint_bare_and_dataparallel(self):
        net = _random_model(9)
        with tempfile.TemporaryDirectory() as tmp:
            ours = os.path.join(tmp, "ours.safetensors")
            export.export_model(net, ours)
            want, _ = safetensors_io.load(ours)
            sd = net.state_dict()
            variants = {
                "trainer": {"epoch": 12, "state_dict": sd, "optimizer": {}, "info": {}},
                "bare": sd,
                "dataparallel": {"state_dict": {"module." + k: v for k, v in sd.items()}},
            }
            for name, obj in variants.items():
                src = os.path.join(tmp, name)
                torch.save(obj, src)
                dst = os.path.join(tmp, name + ".safetensors")
                meta = convert_reference.convert(src, dst, temporal_key="previous_x")
                got, meta2 = safetensors_io.load(dst)
                self.assertEqual(list(got), list(want), name)
                for k in want:
                    np.testing.assert_array_equal(got[k], want[k], err_msg=f"{name}: {k}")
                self.assertEqual(meta2["temporal_knn_key"], "previous_x")
                self.assertEqual(meta["checksum"], safetensors_io.load(ours)[1]["checksum"])
                self.assertEqual(export.load_model(dst).temporal_key, "previous_x")

    def test_five_channel_checkpoint_rejected(self):
        sd = _random_model(10).state_dict()
        sd["KNNBlock.range_weight"] = torch.zeros(5, 32, 3, 3)
        with tempfile.TemporaryDirectory() as tmp:
            src = os.path.join(tmp, "ck")
            torch.save({"state_dict": sd}, src)
            with self.assertRaisesRegex(ValueError, "4-input"):
                convert_reference.convert(src, os.path.join(tmp, "o.safetensors"))
            with open(src, "wb") as f:
                f.write(b"not a checkpoint")
            with self.assertRaises(ValueError):
                convert_reference.convert(src, os.path.join(tmp, "o.safetensors"))


class Projection(unittest.TestCase):
    def test_pixel_placement_and_nearest_wins(self):
        pts = np.array([
            [10.0, 0.0, 0.0],                      # azimuth 0: column W/2
            [5.0, 0.0, 0.0],                       # same pixel, nearer: wins
            [0.0, 10.0, 0.0],                      # +90 deg (left): column W/4
            [0.0, 0.0, 0.0],                       # zero range: dropped
            [np.nan, 1.0, 1.0],                    # not finite: dropped
        ])
        out = projection.project(pts, 64, 2048, 3.0, -25.0)
        row0 = int(np.floor((1 - 25.0 / 28.0) * 64))
        self.assertEqual(out["row"][0], row0)
        self.assertEqual(out["col"][0], 1024)
        self.assertEqual(out["col"][2], 512)
        self.assertEqual(out["row"][3], -1)
        self.assertEqual(out["row"][4], -1)
        self.assertAlmostEqual(float(out["range"][row0, 1024]), 5.0, places=5)
        self.assertAlmostEqual(float(out["x"][row0, 1024]), 5.0, places=5)
        self.assertEqual(int(out["mask"].sum()), 2)

    def test_ring_table_puts_each_point_on_its_nearest_ring(self):
        rings = [15.0, 10.0, 2.0, 1.0, -1.0, -8.0, -25.0]  # non-uniform, as a VLP-32C's
        elevations = np.array([15.0, 12.6, 12.4, 1.6, 1.4, 0.1, -4.4, -4.6, -30.0, 40.0])
        expected = [0, 0, 1, 2, 3, 3, 4, 5, 6, 0]
        rad = np.radians(elevations)
        pts = np.stack([10 * np.cos(rad), np.zeros_like(rad), 10 * np.sin(rad)], axis=1)
        pts[:, 1] = np.arange(len(pts)) * 0.01  # distinct columns
        out = projection.project(pts, 8, 2048, ring_elevations_deg=rings)
        self.assertEqual(out["row"].tolist(), expected)
        self.assertFalse(out["mask"][7].any())  # below the last ring: empty
        # The elevation is seen from the rings' apex: 0.5 m up turns the 0.1 deg point at 10 m into -2.8 deg.
        raised = projection.project(pts[5:6], 8, 2048, ring_elevations_deg=rings, ring_origin_height_m=0.5)
        self.assertEqual(int(raised["row"][0]), 4)
        for bad in ([1.0, 2.0], [], list(range(9, 0, -1))):
            with self.assertRaises(ValueError, msg=str(bad)):
                projection.project(pts, 8, 2048, ring_elevations_deg=bad)

    def test_snowykitti_rows_match_laser_rows(self):
        path = os.path.join(HERE, "..", "..", "shared", "data", "snowykitti-dev", "sequences", "22",
                            "snow_velodyne", "000000.bin")
        if not os.path.exists(path):
            self.skipTest(f"{path} not available")
        raw = np.fromfile(path, dtype="<f4").reshape(-1, 4)
        stored_row = np.arange(len(raw)) // 2048
        real = ~np.all(raw == -1.0, axis=1)
        pts = projection.load_snowykitti_scan(path)
        self.assertEqual(len(pts), int(real.sum()))
        out = projection.project(pts)
        # the files store HDL-64E laser rows; the paper's projection reproduces them
        agree = float(np.mean(out["row"] == stored_row[real]))
        self.assertGreater(agree, 0.99)
        self.assertGreater(int(out["mask"].sum()), 60000)
        self.assertTrue(np.all(out["range"][out["mask"]] > 0))


class GoldenFilesAreCurrent(unittest.TestCase):
    """The committed golden files must agree with this model (regenerate with make_golden.py)."""

    def test_golden_reproduces(self):
        """The default network's files, and those of every other description in a
        subdirectory (make_golden.py --arch): each weight file builds its own network."""
        dirs = [GOLDEN_DIR] + sorted(os.path.join(GOLDEN_DIR, d) for d in os.listdir(GOLDEN_DIR)
                                     if os.path.isdir(os.path.join(GOLDEN_DIR, d)))
        for directory in dirs:
            with self.subTest(directory=os.path.basename(directory)):
                self._golden_reproduces(directory)

    def _golden_reproduces(self, directory):
        weights = os.path.join(directory, "random_weights.safetensors")
        if not os.path.exists(weights):
            self.skipTest("golden files not generated")
        net = export.load_model(weights)
        for fname in sorted(f for f in os.listdir(directory) if f.startswith("golden_")):
            t, meta = safetensors_io.load(os.path.join(directory, fname))
            net.KNNBlock.temporal_key = meta["temporal_knn_key"]
            def inputs(side):
                intensity = t.get(f"input.{side}.intensity")
                return model_lib.normalise(*(torch.from_numpy(t[f"input.{side}.{k}"]) for k in "range x y z".split()),
                                           intensity=None if intensity is None else torch.from_numpy(intensity))
            cur, pre = inputs("current"), inputs("previous")
            np.testing.assert_array_equal(cur[:4].numpy(), t["input.current.normalised"])
            ex = {}
            with torch.no_grad():
                net(cur[None], pre[None], ex)
            for name, want in t.items():
                if name.startswith("input."):
                    continue
                got = ex[name][0].numpy()
                if name.endswith(".index"):
                    np.testing.assert_array_equal(got, want, err_msg=f"{fname}: {name}")
                else:
                    # 5e-5: torch's convolutions round differently on other CPUs (AVX-512 vs
                    # AVX2); the C++ parity test holds the engine to 1e-4.
                    np.testing.assert_allclose(got, want, atol=5e-5, rtol=1e-5, err_msg=f"{fname}: {name}")
            self.assertEqual(int(meta["height"]), t["probabilities"].shape[1])


class TrainerSources(unittest.TestCase):
    """train.py: per-source projections and the thin-structure loss weight."""

    def _write_sequence(self, root, frames=2):
        seq = os.path.join(root, "sequences", "00")
        os.makedirs(os.path.join(seq, "velodyne"))
        os.makedirs(os.path.join(seq, "labels"))
        rng = np.random.default_rng(0)
        for f in range(frames):
            pts = rng.uniform(-20, 20, size=(500, 4)).astype("<f4")
            pts[:, 2] = rng.uniform(-2, 1, size=500)
            labels = np.full(500, 40, dtype="<u4")      # road
            labels[:50] = 110                           # falling snow
            labels[50:80] = 80                          # pole
            pts.tofile(os.path.join(seq, "velodyne", f"{f:06d}.bin"))
            labels.tofile(os.path.join(seq, "labels", f"{f:06d}.label"))
        return seq

    def test_source_spec_sets_projection_share_and_thin_points(self):
        import train
        with tempfile.TemporaryDirectory() as d:
            self._write_sequence(d)
            src = train.parse_source(f"path={d},share=0.4,height=128,fov_up=15.5,fov_down=-25.5,name=real")
            self.assertEqual(src.name, "real")
            self.assertAlmostEqual(src.share, 0.4)
            seq = src.sequences[0]
            self.assertEqual((seq.projection.height, seq.projection.fov_up_deg), (128, 15.5))
            self.assertEqual(int(seq.scans[0].snow.sum()), 50)
            self.assertEqual(int(seq.scans[0].thin.sum()), 30)
            x, y, thin = train.to_image(seq.scans[0].points, seq.scans[0].snow, seq.projection, seq.scans[0].thin)
            self.assertEqual(tuple(x.shape), (4, 128, 2048))
            self.assertTrue(bool(thin.any()))
            self.assertFalse(bool((thin & (y == train.SNOW)).any()))  # a thin pixel is never snow
            for bad in (f"path={d},height=127", f"path={d},fov_up=-30", f"path={d},colour=red", "share=1"):
                with self.assertRaises(SystemExit, msg=bad):
                    train.parse_source(bad)

    def test_held_out_sources_report_thin_structure_removal(self):
        import train

        class Constant(torch.nn.Module):
            """P(snow) = `p` everywhere."""
            def __init__(self, p):
                super().__init__()
                self.p = p

            def forward(self, x_cur, x_pre):
                probs = torch.zeros(x_cur.shape[0], 3, *x_cur.shape[2:])
                probs[:, train.SNOW] = self.p
                probs[:, train.NON_SNOW] = 1.0 - self.p
                return probs

        with tempfile.TemporaryDirectory() as d:
            self._write_sequence(d)
            seq = train.parse_source(f"path={d}").sequences[0]
            pairs = [train.make_pair(seq, 1, np.random.default_rng(0), False)]
            everything = train.snow_iou(Constant(1.0), pairs)
            nothing = train.snow_iou(Constant(0.0), pairs)
            self.assertEqual(everything["thin_removed"], 1.0)
            self.assertEqual(nothing["thin_removed"], 0.0)
            self.assertEqual(nothing["snow_iou"], 0.0)
            self.assertGreater(everything["nonsnow_removed"], 0.99)

    def test_thin_crops_hold_a_thin_structure_pixel(self):
        import train
        thin = torch.zeros(64, 2048, dtype=torch.bool)
        thin[10:20, 1500] = True
        rng = np.random.default_rng(3)
        for _ in range(200):
            c0 = train.crop_start(thin, 512, rng, 1.0)
            self.assertEqual(c0 % 2, 0)
            self.assertTrue(c0 + 128 <= 1500 < c0 + 512 - 127, c0)
        thin[:, 2047] = True  # at the edge the crop stays inside the scan
        starts = {train.crop_start(thin[:, 2000:], 48, rng, 1.0) for _ in range(50)}
        self.assertEqual(starts, {0})
        # No thin pixel, or share 0: uniform over the scan.
        uniform = [train.crop_start(torch.zeros(64, 2048, dtype=torch.bool), 512, rng, 1.0) for _ in range(200)]
        self.assertGreater(max(uniform) - min(uniform), 1000)
        uniform = [train.crop_start(thin, 512, rng, 0.0) for _ in range(200)]
        self.assertGreater(max(uniform) - min(uniform), 1000)

    def test_rings_key_reads_the_table_eval_wrote(self):
        import train
        with tempfile.TemporaryDirectory() as d:
            self._write_sequence(d)
            table = os.path.join(d, "rings.json")
            with open(table, "w") as f:  # the shape of `eval --rings ... --json`
                json.dump({"projection": {"rows": 3, "cols": 1800, "rings": "table",
                                          "ring_elevations_deg": [2.0, 0.0, -2.0],
                                          "ring_origin_height_m": 0.1}}, f)
            seq = train.parse_source(f"path={d},rings={table}").sequences[0]
            geometry = seq.projection
            self.assertEqual((geometry.height, geometry.width), (4, 1800))  # odd ring count: padded
            self.assertEqual(geometry.ring_elevations_deg, (2.0, 0.0, -2.0))
            self.assertAlmostEqual(geometry.ring_origin_height_m, 0.1)
            x, _, _ = train.to_image(seq.scans[0].points, seq.scans[0].snow, geometry)
            self.assertEqual(tuple(x.shape), (4, 4, 1800))
            self.assertEqual(train.parse_source(f"path={d},rings={table},width=1024").sequences[0].projection.width, 1024)
            with open(table, "w") as f:
                json.dump({"rows": 64}, f)
            with self.assertRaises(SystemExit):
                train.parse_source(f"path={d},rings={table}")

    def test_pasted_real_snow_occludes_what_is_behind_it_and_hides_behind_nearer_surfaces(self):
        import train
        with tempfile.TemporaryDirectory() as d:
            bank_dir = os.path.join(d, "bank")
            self._write_sequence(bank_dir, frames=3)
            bank = train.parse_snow_bank(f"path={bank_dir}")
            self.assertEqual(len(bank.pairs), 2)
            self.assertTrue(all(len(pre) == 50 and len(cur) == 50 for pre, cur in bank.pairs))
            with self.assertRaises(SystemExit):
                train.parse_source(f"path={bank_dir},paste=1.5")
            # A wall of non-snow at 10 m straight ahead; snow at 5 m in front of it, snow at 20 m behind it.
            geometry = train.Projection(64, 2048)
            wall = np.array([[10.0, 0.0, 0.0]], dtype=np.float32)
            front = np.array([[5.0, 0.0, 0.0, 0.0]], dtype=np.float32)
            behind = np.array([[20.0, 0.0, 0.0, 3.0], [0.0, 8.0, -1.0, 0.0]], dtype=np.float32)
            pts, snow, thin, intensity = train.paste_snow(wall, np.zeros(1, bool), np.array([True]),
                                                          np.array([40.0], np.float32), np.concatenate([front, behind]))
            self.assertEqual((len(pts), int(snow.sum()), int(thin.sum())), (4, 3, 1))
            self.assertEqual(intensity.tolist(), [40.0, 0.0, 3.0, 0.0])
            _, y, thin_map = train.to_image(pts, snow, geometry, thin)
            self.assertEqual(int((y == train.SNOW).sum()), 2)   # the flake in front and the free one
            self.assertFalse(bool(thin_map.any()))              # the wall lost its pixel to the flake
            pts, snow, thin, _ = train.paste_snow(wall, np.zeros(1, bool), np.array([True]), None, behind[:1])
            _, y, thin_map = train.to_image(pts, snow, geometry, thin)
            self.assertEqual(int((y == train.SNOW).sum()), 0)   # hidden behind the wall
            self.assertTrue(bool(thin_map.any()))
            # A source with paste=1 gets the bank's snow in both scans of every training pair.
            clean_dir = os.path.join(d, "clean")
            self._write_sequence(clean_dir, frames=2)
            seq = train.parse_source(f"path={clean_dir},paste=1").sequences[0]
            seq.paste_bank = bank
            _, _, y_plain, _ = train.make_pair(seq, 1, np.random.default_rng(1), False)
            _, _, y_pasted, _ = train.make_pair(seq, 1, np.random.default_rng(1), True)
            self.assertGreater(int((y_pasted == train.SNOW).sum()), int((y_plain == train.SNOW).sum()))

    def test_intensity_reaches_the_input_in_model_units_and_is_unknown_where_it_is_an_artefact(self):
        import train
        with tempfile.TemporaryDirectory() as d:
            # 0..1 reflectance (KITTI's) is scaled to 0..255; 0..255 stays; "none" is unknown.
            self._write_sequence(os.path.join(d, "refl"), frames=2)
            raw = np.fromfile(os.path.join(d, "refl", "sequences", "00", "velodyne", "000000.bin"), "<f4").reshape(-1, 4)
            seq = train.parse_source(f"path={d}/refl").sequences[0]
            self.assertEqual(float(train.intensity_scale_of(raw[:, 3] / 40.0, "auto")), 255.0)
            self.assertEqual(float(train.intensity_scale_of(raw[:, 3], "7")), 7.0)
            self.assertIsNone(train.intensity_scale_of(raw[:, 3], "none"))
            self.assertIsNone(train.parse_source(f"path={d}/refl,intensity=none").sequences[0].scans[0].intensity)
            scan = seq.scans[0]
            self.assertIsNotNone(scan.intensity)
            scan.intensity = np.abs(scan.intensity)   # the fixture's column is -20..20
            geometry = train.Projection(64, 2048)
            x4, _, _ = train.to_image(scan.points, scan.snow, geometry, scan.thin, scan.intensity)
            x5, _, _ = train.to_image(scan.points, scan.snow, geometry, scan.thin, scan.intensity, True)
            self.assertEqual(tuple(x4.shape), (4, 64, 2048))
            self.assertTrue(torch.equal(x5[:4], x4))
            valid = (x4 != 0).any(dim=0)
            self.assertTrue(bool((x5[4][valid] >= 0).all()) and bool((x5[4][~valid] == -1).all()))
            self.assertAlmostEqual(float(x5[4][valid].max()), float(scan.intensity.max()), places=4)
            # Unknown intensity: -1 everywhere, and the features are all 0 there.
            xu, _, _ = train.to_image(scan.points, scan.snow, geometry, scan.thin, None, True)
            self.assertTrue(bool((xu[4] == -1).all()))
            self.assertEqual(float(model_lib.intensity_features(xu[4][None]).abs().sum()), 0.0)
            # Dropout and dark returns only while training.
            pair = train.make_pair(seq, 1, np.random.default_rng(0), True, True, intensity_dropout=1.0)
            self.assertTrue(bool((pair[0][4] == -1).all()))
            pair = train.make_pair(seq, 1, np.random.default_rng(0), False, True, intensity_dropout=1.0)
            self.assertTrue(bool((pair[0][4] >= 0).any()))
            self.assertTrue(bool((pair[1][4] == -1).all()))   # the previous scan's intensity is not read

    def test_intensity_features_resolve_the_dim_end(self):
        i = torch.tensor([[[-1.0, 0.0, 0.4, 3.0, 8.0, 255.0, 400.0]]])
        f = model_lib.intensity_features(i)[0, :, 0]
        self.assertEqual(f[:, 0].tolist(), [0.0, 0.0, 0.0, 0.0])           # unknown
        self.assertEqual(f[3].tolist(), [0.0, 1, 1, 1, 1, 1, 1])           # known flag
        self.assertEqual(f[1].tolist(), [0.0, 1, 1, 0, 0, 0, 0])           # zero
        self.assertEqual(f[2].tolist(), [0.0, 1, 1, 1, 0, 0, 0])           # dim
        self.assertAlmostEqual(float(f[0, 5]), 1.0, places=6)
        self.assertAlmostEqual(float(f[0, 6]), 1.0, places=6)              # clamped at full scale
        self.assertAlmostEqual(float(f[0, 3]), math.log1p(3.0) / math.log1p(255.0), places=6)

    def test_a_description_that_reads_intensity_widens_a_plain_model_without_changing_it(self):
        with tempfile.TemporaryDirectory() as d:
            torch.manual_seed(3)
            plain = model_lib.FourDenoiseNet()
            path = os.path.join(d, "plain.safetensors")
            export.export_model(plain, path)
            arch = os.path.join(model_lib.ARCH_DIR, "4denoisenet-intensity.json")
            widened = export.load_model(path, arch=arch)
            self.assertEqual(widened.input_channels, 5)
            cur = torch.randn(1, 4, 8, 32)
            pre = torch.randn(1, 4, 8, 32)
            intensity = torch.randint(-1, 60, (1, 1, 8, 32)).float()
            with torch.no_grad():
                want = export.load_model(path)(cur, pre)
                got = widened(torch.cat([cur, intensity], 1), torch.cat([pre, intensity], 1))
            self.assertTrue(torch.allclose(got, want, atol=1e-6))
            with self.assertRaises(ValueError):
                widened(cur, pre)   # four channels where five are read

    def test_thin_weight_raises_the_loss_of_misclassified_thin_pixels(self):
        import train
        logits = torch.zeros(1, 3, 2, 2)
        logits[0, train.SNOW] = 3.0  # everything called snow
        target = torch.full((1, 2, 2), train.NON_SNOW, dtype=torch.long)
        thin = torch.tensor([[[True, False], [False, False]]])
        w = torch.ones(3)
        plain = float(train.loss_fn(logits, target, w, thin, 1.0))
        weighted = float(train.loss_fn(logits, target, w, thin, 4.0))
        self.assertAlmostEqual(plain, float(train.loss_fn(logits, target, w)), places=6)
        # All pixels are equally wrong: the weighted mean is unchanged, so make one pixel right.
        logits[0, train.NON_SNOW, 1, 1] = 6.0
        plain = float(train.loss_fn(logits, target, w, thin, 1.0))
        weighted = float(train.loss_fn(logits, target, w, thin, 4.0))
        self.assertGreater(weighted, plain)


if __name__ == "__main__":
    unittest.main()
