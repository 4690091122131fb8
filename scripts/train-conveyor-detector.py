#!/usr/bin/python3
"""Trains the conveyor station's bit detector from scratch on `picker sim conveyor` images and
exports it to ONNX for OpenCV's DNN module.

The network is a small one-stage, anchor-free detector of the YOLO family: a strided residual
backbone, one top-down fusion, and one head at stride 16 that predicts, per cell, the distances to
the box's four sides, an objectness and one score per class. Its ONNX output has YOLOv5's layout,
[1, N, 5 + classes] = (cx, cy, w, h, objectness, class scores...) in input pixels, already decoded,
so the product's detector also runs a user's own YOLOv5-style export.

Nothing is downloaded: the weights start random (torch.manual_seed) and learn only from the
folders given. Typical use (the command that made the shipped model is in
firmware_cfg/models/conveyor-bits.md):

  scripts/train-conveyor-detector.py --data /tmp/d1 /tmp/d2 --out conveyor-bits.onnx --epochs 12
"""
import argparse
import json
import math
import os
import random
import sys
import time

import cv2
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

STRIDE = 16


def conv(c1, c2, k=3, s=1):
    return nn.Sequential(nn.Conv2d(c1, c2, k, s, k // 2, bias=False), nn.BatchNorm2d(c2), nn.LeakyReLU(0.1, inplace=True))


class Residual(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.a = conv(c, c // 2, 1)
        self.b = conv(c // 2, c, 3)

    def forward(self, x):
        return x + self.b(self.a(x))


class BitDetector(nn.Module):
    def __init__(self, classes, widths=(8, 16, 32, 64, 128)):
        super().__init__()
        w = widths
        self.classes = classes
        self.s4 = nn.Sequential(conv(3, w[0], 3, 2), conv(w[0], w[1], 3, 2), Residual(w[1]))
        self.s8 = nn.Sequential(conv(w[1], w[2], 3, 2), Residual(w[2]), Residual(w[2]))
        self.s16 = nn.Sequential(conv(w[2], w[3], 3, 2), Residual(w[3]), Residual(w[3]))
        self.s32 = nn.Sequential(conv(w[3], w[4], 3, 2), Residual(w[4]), Residual(w[4]))
        self.lateral = conv(w[4], w[3], 1)
        self.fuse = nn.Sequential(conv(2 * w[3], w[3], 1), conv(w[3], w[3], 3), Residual(w[3]))
        self.head = nn.Conv2d(w[3], 4 + 1 + classes, 1)
        prior = 0.01  # objectness starts rare, as in RetinaNet, so the first steps are not swamped
        nn.init.constant_(self.head.bias, 0.0)
        with torch.no_grad():
            self.head.bias[4] = -math.log((1 - prior) / prior)
            self.head.bias[5:] = -math.log((1 - prior) / prior)
        self.export = False

    def raw(self, x):
        x = self.s4(x)
        x = self.s8(x)
        p4 = self.s16(x)
        p5 = self.s32(p4)
        up = F.interpolate(self.lateral(p5), scale_factor=2.0, mode="nearest")
        return self.head(self.fuse(torch.cat([p4, up], 1)))  # [B, 5 + C, H/16, W/16]

    def forward(self, x):
        out = self.raw(x)
        if not self.export:
            return out
        b, c, h, w = out.shape
        ys = (torch.arange(h, dtype=torch.float32) + 0.5) * STRIDE
        xs = (torch.arange(w, dtype=torch.float32) + 0.5) * STRIDE
        gy = ys.view(1, h, 1).expand(1, h, w).reshape(1, 1, h * w)
        gx = xs.view(1, 1, w).expand(1, h, w).reshape(1, 1, h * w)
        out = out.reshape(b, c, h * w)
        ltrb = torch.exp(out[:, 0:4]) * STRIDE  # no clamp: OpenCV 4.6 reads only Clip without inputs
        x1 = gx - ltrb[:, 0:1]
        y1 = gy - ltrb[:, 1:2]
        x2 = gx + ltrb[:, 2:3]
        y2 = gy + ltrb[:, 3:4]
        box = torch.cat([(x1 + x2) * 0.5, (y1 + y2) * 0.5, x2 - x1, y2 - y1], 1)
        scores = torch.sigmoid(out[:, 4:])
        if self.export == "yolov8":  # [B, 4 + C, N], objectness folded into the class scores
            return torch.cat([box, scores[:, 1:] * scores[:, 0:1]], 1)
        return torch.cat([box, scores], 1).permute(0, 2, 1)  # [B, N, 5 + C], YOLOv5's layout


def load_folder(folder):
    truth = json.load(open(os.path.join(folder, "truth.json")))
    items = []
    for im in truth["images"]:
        boxes = [(b["class_id"], *b["box_px"]) for b in im["bits"]]
        items.append((os.path.join(folder, im["file"]), np.array(boxes, dtype=np.float32).reshape(-1, 5)))
    return truth["classes"], items


def augment(img, boxes, rng):
    """Flips and quarter turns (a bit's class does not depend on its pose), light and contrast."""
    h, w = img.shape[:2]
    b = boxes.copy()  # class, x, y, bw, bh (top-left, size)
    if rng.random() < 0.5:
        img = img[:, ::-1]
        b[:, 1] = w - b[:, 1] - b[:, 3]
    if rng.random() < 0.5:
        img = img[::-1, :]
        b[:, 2] = h - b[:, 2] - b[:, 4]
    img = np.ascontiguousarray(img).astype(np.float32)
    img = img * rng.uniform(0.75, 1.25) + rng.uniform(-20, 20)
    img = img + rng.normal(0, rng.uniform(0, 4), img.shape).astype(np.float32)
    return np.clip(img, 0, 255), b


def crop(img, boxes, ch, cw, rng):
    """A random ch x cw window (the network is convolutional: a smaller window trains it as well,
    at a fraction of the cost). A bit keeps its label when most of it is inside; one cut more
    than that is neither positive nor negative there (its cells are ignored)."""
    h, w = img.shape[:2]
    if h <= ch and w <= cw:
        return img, boxes, np.zeros((0, 4), np.float32)
    y0 = int(rng.integers(0, h - ch + 1))
    x0 = int(rng.integers(0, w - cw + 1))
    img = img[y0:y0 + ch, x0:x0 + cw]
    keep, ignore = [], []
    for c, x, y, bw, bh in boxes:
        x1, y1, x2, y2 = max(x - x0, 0), max(y - y0, 0), min(x + bw - x0, cw), min(y + bh - y0, ch)
        if x2 <= x1 or y2 <= y1:
            continue
        if (x2 - x1) * (y2 - y1) >= 0.85 * bw * bh:
            keep.append((c, x1, y1, x2 - x1, y2 - y1))
        else:
            ignore.append((x1, y1, x2, y2))
    return img, np.array(keep, np.float32).reshape(-1, 5), np.array(ignore, np.float32).reshape(-1, 4)


def targets(boxes, h, w, classes, ignore=()):
    """Per cell: the box it answers for (x1, y1, x2, y2), its class, and whether it is positive.
    A cell is positive for a bit when its centre lies inside the bit's box and within 1.5 cells of
    the box's centre; a cell claimed by two bits answers for the nearer."""
    gh, gw = h // STRIDE, w // STRIDE
    pos = np.zeros((gh, gw), np.float32)
    tbox = np.zeros((4, gh, gw), np.float32)
    tcls = np.zeros((gh, gw), np.int64)
    best = np.full((gh, gw), np.inf, np.float32)
    cy = (np.arange(gh) + 0.5) * STRIDE
    cx = (np.arange(gw) + 0.5) * STRIDE
    gx, gy = np.meshgrid(cx, cy)
    radius = 1.5 * STRIDE
    weight = np.ones((gh, gw), np.float32)
    for x1, y1, x2, y2 in ignore:
        weight[(gx > x1) & (gx < x2) & (gy > y1) & (gy < y2)] = 0
    for c, x, y, bw, bh in boxes:
        x1, y1, x2, y2 = x, y, x + bw, y + bh
        mx, my = (x1 + x2) / 2, (y1 + y2) / 2
        d = np.hypot(gx - mx, gy - my)
        inside = (gx > x1) & (gx < x2) & (gy > y1) & (gy < y2)
        m = inside & (np.abs(gx - mx) <= radius) & (np.abs(gy - my) <= radius)
        j, i = min(int(my // STRIDE), gh - 1), min(int(mx // STRIDE), gw - 1)
        m[j, i] = True  # the centre's own cell, always
        m &= d < best
        best[m] = d[m]
        pos[m] = 1
        tcls[m] = int(c)
        tbox[0][m], tbox[1][m], tbox[2][m], tbox[3][m] = x1, y1, x2, y2
    weight[pos > 0] = 1
    return pos, tbox, tcls, weight


def giou(a, b):
    """Generalised IoU of [N, 4] x1 y1 x2 y2 boxes."""
    ix1, iy1 = torch.max(a[:, 0], b[:, 0]), torch.max(a[:, 1], b[:, 1])
    ix2, iy2 = torch.min(a[:, 2], b[:, 2]), torch.min(a[:, 3], b[:, 3])
    inter = (ix2 - ix1).clamp(min=0) * (iy2 - iy1).clamp(min=0)
    area = lambda r: (r[:, 2] - r[:, 0]).clamp(min=0) * (r[:, 3] - r[:, 1]).clamp(min=0)
    union = area(a) + area(b) - inter + 1e-6
    iou = inter / union
    cx1, cy1 = torch.min(a[:, 0], b[:, 0]), torch.min(a[:, 1], b[:, 1])
    cx2, cy2 = torch.max(a[:, 2], b[:, 2]), torch.max(a[:, 3], b[:, 3])
    hull = (cx2 - cx1) * (cy2 - cy1) + 1e-6
    return iou - (hull - union) / hull, iou


def loss_fn(out, pos, tbox, tcls, weight, classes):
    b, _, gh, gw = out.shape
    ys = (torch.arange(gh, dtype=torch.float32) + 0.5) * STRIDE
    xs = (torch.arange(gw, dtype=torch.float32) + 0.5) * STRIDE
    gy, gx = torch.meshgrid(ys, xs, indexing="ij")
    ltrb = torch.exp(out[:, 0:4].clamp(max=8.0)) * STRIDE
    pred = torch.stack([gx - ltrb[:, 0], gy - ltrb[:, 1], gx + ltrb[:, 2], gy + ltrb[:, 3]], 1)
    m = pos > 0
    n = max(1.0, float(m.sum()))
    obj_loss = (F.binary_cross_entropy_with_logits(out[:, 4], pos, reduction="none") * weight).sum() / n
    if m.any():
        pb = pred.permute(0, 2, 3, 1)[m]
        tb = tbox.permute(0, 2, 3, 1)[m]
        g, iou = giou(pb, tb)
        box_loss = (1 - g).sum() / n
        logits = out[:, 5:].permute(0, 2, 3, 1)[m]
        onehot = F.one_hot(tcls[m], classes).float()
        cls_loss = F.binary_cross_entropy_with_logits(logits, onehot, reduction="sum") / n
        mean_iou = float(iou.mean())
    else:
        box_loss = cls_loss = out.sum() * 0
        mean_iou = 0.0
    return obj_loss + 5.0 * box_loss + cls_loss, (float(obj_loss), float(box_loss), float(cls_loss), mean_iou)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", nargs="+", required=True, help="folders written by `picker sim conveyor`")
    p.add_argument("--out", required=True, help="the ONNX file to write")
    p.add_argument("--epochs", type=int, default=12)
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--lr", type=float, default=2e-3)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--crop", type=int, nargs=2, default=(320, 256), metavar=("W", "H"),
                   help="train on random windows of this size (multiples of 16)")
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--max-steps", type=int, default=0, help="stop after this many steps (a smoke test)")
    p.add_argument("--export-each-epoch", action="store_true", help="write the ONNX file after every epoch too")
    p.add_argument("--export-only", metavar="LAYOUT", choices=("yolov5", "yolov8"),
                   help="no training: write --out from --checkpoint in this output layout")
    p.add_argument("--checkpoint", help="a .pt file to resume from and to save to after each epoch")
    a = p.parse_args()

    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    random.seed(a.seed)
    torch.set_num_threads(a.threads)
    names, items = None, []
    for d in a.data:
        n, it = load_folder(d)
        if names is not None and n != names:
            sys.exit("%s: its classes differ from the first folder's" % d)
        names = n
        items += it
    if not items:
        sys.exit("no images in " + " ".join(a.data))
    classes = len(names)
    model = BitDetector(classes)
    opt = torch.optim.AdamW(model.parameters(), lr=a.lr, weight_decay=5e-4)
    steps_per_epoch = max(1, len(items) // a.batch)
    total = a.epochs * steps_per_epoch if not a.max_steps else a.max_steps
    warmup = max(1, total // 20)
    sched = torch.optim.lr_scheduler.LambdaLR(  # a short warm-up, then a cosine down to 2 %
        opt, lambda k: (k + 1) / warmup if k < warmup else 0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * (k - warmup) / max(1, total - warmup))))
    start_epoch, step = 0, 0
    if a.checkpoint and os.path.exists(a.checkpoint):
        ck = torch.load(a.checkpoint)
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        sched.load_state_dict(ck["sched"])
        start_epoch, step = ck["epoch"], ck["step"]
        print("resumed at epoch %d, step %d" % (start_epoch, step), flush=True)
    if a.export_only:
        if not (a.checkpoint and os.path.exists(a.checkpoint)):
            sys.exit("--export-only needs an existing --checkpoint")
        export(model, a.out, names, layout=a.export_only)
        print("wrote %s (%s layout) from %s" % (a.out, a.export_only, a.checkpoint))
        return
    print("%d images, %d classes, %d parameters, %d steps" % (len(items), classes, sum(p.numel() for p in model.parameters()), total), flush=True)
    t0 = time.time()
    done = False
    for epoch in range(start_epoch, a.epochs):
        model.train()
        order = rng.permutation(len(items))
        for k in range(steps_per_epoch):
            batch = [items[i] for i in order[k * a.batch:(k + 1) * a.batch]]
            imgs, P, B, C, W = [], [], [], [], []
            for path, boxes in batch:
                img = cv2.imread(path)
                if img is None:
                    sys.exit("cannot read " + path)
                img, boxes = augment(img, boxes, rng)
                img, boxes, ignore = crop(img, boxes, a.crop[1], a.crop[0], rng)
                h, w = img.shape[:2]
                h16, w16 = h // STRIDE * STRIDE, w // STRIDE * STRIDE
                img = img[:h16, :w16]
                pos, tb, tc, wt = targets(boxes, h16, w16, classes, ignore)
                W.append(torch.from_numpy(wt))
                imgs.append(torch.from_numpy(img.transpose(2, 0, 1).copy()) / 255.0)
                P.append(torch.from_numpy(pos))
                B.append(torch.from_numpy(tb))
                C.append(torch.from_numpy(tc))
            shapes = {tuple(i.shape) for i in imgs}
            if len(shapes) > 1:  # folders of other sizes: one size per batch
                keep = [j for j, i in enumerate(imgs) if tuple(i.shape) == tuple(imgs[0].shape)]
                imgs, P, B, C, W = [imgs[j] for j in keep], [P[j] for j in keep], [B[j] for j in keep], [C[j] for j in keep], [W[j] for j in keep]
            out = model.raw(torch.stack(imgs))
            loss, parts = loss_fn(out, torch.stack(P), torch.stack(B), torch.stack(C), torch.stack(W), classes)
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            sched.step()
            step += 1
            if step % 20 == 0 or step == 1:
                print("epoch %d step %d/%d loss %.3f obj %.3f box %.3f cls %.3f iou %.3f lr %.2e %.0f s" %
                      (epoch, step, total, float(loss), *parts, sched.get_last_lr()[0], time.time() - t0), flush=True)
            if a.max_steps and step >= a.max_steps:
                done = True
                break
        if a.export_each_epoch:
            export(model, a.out, names)
            print("epoch %d: exported %s" % (epoch, a.out), flush=True)
        if a.checkpoint:
            torch.save({"model": model.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(),
                        "epoch": epoch + 1, "step": step}, a.checkpoint)
        if done:
            break
    export(model, a.out, names)
    print("wrote %s (%d bytes) after %d steps in %.0f s" % (a.out, os.path.getsize(a.out), step, time.time() - t0), flush=True)


def export(model, path, names, size=(640, 480), layout="yolov5"):
    """The ONNX file (opset 12, which OpenCV 4.6 reads) and its class names beside it."""
    model.eval()
    model.export = layout
    tmp = path + ".tmp"
    torch.onnx.export(model, torch.zeros(1, 3, size[1], size[0]), tmp, opset_version=12, input_names=["images"],
                      output_names=["output"], do_constant_folding=True)
    os.replace(tmp, path)
    with open(os.path.splitext(path)[0] + ".classes.txt", "w") as f:
        f.write("\n".join(names) + "\n")
    model.export = False


if __name__ == "__main__":
    main()
