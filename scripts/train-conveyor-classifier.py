#!/usr/bin/python3
"""Trains the conveyor station's bit classifier from scratch on `picker sim conveyor` images and
exports it to ONNX for OpenCV's DNN module.

The detector finds each bit and the orientation stage gives its centre and heading; the classifier
then sees the bit cut out along its axis, shank left and tip right, at the camera's own resolution
(PATCH_W x PATCH_H pixels). Aligned so, the 12 types differ only where they really do: the length,
the tip's shape and size. The cut is the same affine warp as src/conveyor/bit_classifier.cpp's.

Training crops come from truth.json (centre and heading), jittered by what the orientation stage
gets wrong, turned end for end and mirrored at random (so a wrong heading does not change the
class). Nothing is downloaded; the weights start random (torch.manual_seed).

  scripts/train-conveyor-classifier.py --data /tmp/d1 /tmp/d2 --out conveyor-bit-classes.onnx
"""
import argparse
import json
import math
import os
import sys
import time

import cv2
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

PATCH_W, PATCH_H = 304, 48  # 76 x 12 mm at 4 px/mm: the longest bit (70 mm) whole


def cut(img, center, heading_deg):
    """The patch around `center` (image pixels) along `heading_deg` (counter-clockwise as seen)."""
    h = math.radians(heading_deg)
    ux, uy = math.cos(h), -math.sin(h)  # along the bit, in the image (y down)
    nx, ny = -uy, ux                     # across it
    cx, cy = center
    m = np.array([[ux, nx, cx - ux * (PATCH_W - 1) / 2 - nx * (PATCH_H - 1) / 2],
                  [uy, ny, cy - uy * (PATCH_W - 1) / 2 - ny * (PATCH_H - 1) / 2]], np.float64)
    return cv2.warpAffine(img, m, (PATCH_W, PATCH_H), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REPLICATE)


def conv(c1, c2, s=1):
    return nn.Sequential(nn.Conv2d(c1, c2, 3, s, 1, bias=False), nn.BatchNorm2d(c2), nn.ReLU(inplace=True))


class BitClassifier(nn.Module):
    def __init__(self, classes):
        super().__init__()
        # Thin where the patch is large (the cost of a convolution is its pixels times its
        # channels squared), wider as it shrinks: about 18 M multiply-adds a bit.
        self.features = nn.Sequential(conv(3, 8, 2), conv(8, 16, 2), conv(16, 32), conv(32, 32, 2),
                                      conv(32, 64), conv(64, 64, 2), conv(64, 96))
        self.fc = nn.Linear(96, classes)

    def forward(self, x):
        x = self.features(x)
        x = F.adaptive_avg_pool2d(x, 1).flatten(1)
        return self.fc(x)


class Probabilities(nn.Module):
    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, x):
        return F.softmax(self.net(x), dim=1)


def load(folders):
    names, samples = None, []
    for d in folders:
        t = json.load(open(os.path.join(d, "truth.json")))
        if names is not None and t["classes"] != names:
            sys.exit("%s: its classes differ from the first folder's" % d)
        names = t["classes"]
        for im in t["images"]:
            path = os.path.join(d, im["file"])
            for b in im["bits"]:
                samples.append((path, b["center_px"], b["heading_deg"], b["class_id"]))
    return names, samples


def patches(samples, rng, cache, jitter=True):
    xs, ys = [], []
    for path, c, heading, cls in samples:
        img = cache.get(path)
        if img is None:
            img = cv2.imread(path)
            if img is None:
                sys.exit("cannot read " + path)
            if len(cache) > 400:
                cache.clear()
            cache[path] = img
        if jitter:
            h = math.radians(heading)
            along, across = rng.normal(0, 2.0), rng.normal(0, 1.0)
            c = (c[0] + along * math.cos(h) + across * math.sin(h), c[1] - along * math.sin(h) + across * math.cos(h))
            heading = heading + rng.normal(0, 1.5) + (180 if rng.random() < 0.5 else 0)
        p = cut(img, c, heading).astype(np.float32)
        if jitter:
            if rng.random() < 0.5:
                p = p[::-1]
            p = p * rng.uniform(0.8, 1.2) + rng.uniform(-15, 15)
            p = p + rng.normal(0, rng.uniform(0, 4), p.shape)
        xs.append(np.clip(p, 0, 255).transpose(2, 0, 1) / 255.0)
        ys.append(cls)
    return torch.from_numpy(np.ascontiguousarray(np.stack(xs), dtype=np.float32)), torch.tensor(ys)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", nargs="+", required=True, help="folders written by `picker sim conveyor`")
    p.add_argument("--out", required=True, help="the ONNX file to write")
    p.add_argument("--epochs", type=int, default=6)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--lr", type=float, default=3e-3)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--max-steps", type=int, default=0, help="stop after this many steps (a smoke test)")
    a = p.parse_args()
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    torch.set_num_threads(a.threads)
    names, samples = load(a.data)
    if not samples:
        sys.exit("no bits in " + " ".join(a.data))
    model = BitClassifier(len(names))
    opt = torch.optim.AdamW(model.parameters(), lr=a.lr, weight_decay=5e-4)
    steps_per_epoch = max(1, len(samples) // a.batch)
    total = a.max_steps or a.epochs * steps_per_epoch
    warmup = max(1, total // 20)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda k: (k + 1) / warmup if k < warmup else 0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * (k - warmup) / max(1, total - warmup))))
    print("%d bits, %d classes, %d parameters, %d steps" % (len(samples), len(names), sum(q.numel() for q in model.parameters()), total), flush=True)
    t0, step, cache = time.time(), 0, {}
    correct = seen = 0
    while step < total:
        model.train()
        order = rng.permutation(len(samples))
        # Images in order within a batch keep the cache useful; batches themselves shuffled.
        for k in range(steps_per_epoch):
            batch = [samples[i] for i in order[k * a.batch:(k + 1) * a.batch]]
            x, y = patches(batch, rng, cache)
            logits = model(x)
            loss = F.cross_entropy(logits, y, label_smoothing=0.05)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            step += 1
            correct += int((logits.argmax(1) == y).sum())
            seen += len(y)
            if step % 25 == 0 or step == 1:
                print("step %d/%d loss %.4f train accuracy %.2f %% lr %.2e %.0f s" %
                      (step, total, float(loss), 100.0 * correct / seen, sched.get_last_lr()[0], time.time() - t0), flush=True)
                correct = seen = 0
            if step >= total:
                break
    model.eval()
    tmp = a.out + ".tmp"
    torch.onnx.export(Probabilities(model), torch.zeros(1, 3, PATCH_H, PATCH_W), tmp, opset_version=12,
                      input_names=["patches"], output_names=["probabilities"], do_constant_folding=True,
                      dynamic_axes={"patches": {0: "n"}, "probabilities": {0: "n"}})
    os.replace(tmp, a.out)
    print("wrote %s (%d bytes) after %d steps in %.0f s" % (a.out, os.path.getsize(a.out), step, time.time() - t0), flush=True)


if __name__ == "__main__":
    main()
