#!/usr/bin/env python3
"""The weak (and strong) training step of mvlift in PyTorch, for a same-device comparison with
`mvlift bench --json`: on one GPU (scripts/bench-gpu.sh runs both) or on the CPU with the same
number of threads as mvlift's CPU backend (`--device cpu --threads N`; scripts/bench-cpu.sh).

Same network (Martinez-style MLP: Linear(in, H, no bias) -> BN -> ReLU -> Dropout, two residual
blocks of 2 x [Linear(H, H, no bias) -> BN -> ReLU -> Dropout], Linear(H, 3J) with bias), same
losses (docs/maths.md: L = lambda L_M + (1 - lambda) L_R with Huber terms, masked means, perspective
re-projection with the depth guard; strong: L_S), same batch size (F frames x V views), same
optimiser (Adam, lr 5e-4, betas 0.9/0.999, eps 1e-8, L2 weight decay 1e-5). The batch is random
but shaped like a real one (cameras ~3.2 m away, masked views, invisible joints). f32 throughout,
eager mode by default (`--compile` tries torch.compile). Prints one JSON object.

Needs nothing from the network: only torch (and, for `--device cuda`, a CUDA GPU).
"""
import argparse, json, math, statistics, sys, time

import torch
import torch.nn as nn
import torch.nn.functional as F


class Lifter(nn.Module):
    def __init__(self, in_dim, hidden, out_dim, blocks, dropout):
        super().__init__()
        self.inp = nn.Linear(in_dim, hidden, bias=False)
        self.bn0 = nn.BatchNorm1d(hidden, momentum=0.1, eps=1e-5)
        self.blocks = nn.ModuleList()
        for _ in range(blocks):
            self.blocks.append(nn.ModuleList([
                nn.Linear(hidden, hidden, bias=False), nn.BatchNorm1d(hidden, momentum=0.1, eps=1e-5),
                nn.Linear(hidden, hidden, bias=False), nn.BatchNorm1d(hidden, momentum=0.1, eps=1e-5)]))
        self.out = nn.Linear(hidden, out_dim)
        self.drop = nn.Dropout(dropout)
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.xavier_uniform_(m.weight)
                if m.bias is not None:
                    nn.init.zeros_(m.bias)

    def forward(self, x):
        h = self.drop(F.relu(self.bn0(self.inp(x))))
        for l1, b1, l2, b2 in self.blocks:
            a = self.drop(F.relu(b1(l1(h))))
            a = self.drop(F.relu(b2(l2(a))))
            h = h + a
        return self.out(h)


def synthetic_batch(frames, views, joints, device, gen):
    """Cameras on a ring ~3.2 m from a random pose; returns every tensor the losses read."""
    s = frames * views
    yaw = torch.arange(views, dtype=torch.float32).repeat(frames) * (2 * math.pi / views)
    cy, sy = torch.cos(yaw), torch.sin(yaw)
    z, o = torch.zeros_like(yaw), torch.ones_like(yaw)
    rot = torch.stack([cy, z, sy, z, o, z, -sy, z, cy], 1).view(s, 3, 3)
    trans = torch.randn(s, 3, generator=gen) * 50 + torch.tensor([0.0, 0.0, 3200.0])
    fx = 1400 + 200 * torch.rand(s, generator=gen)
    intr = torch.zeros(s, 3, 3)
    intr[:, 0, 0], intr[:, 0, 1], intr[:, 0, 2] = fx, 0.5, 960
    intr[:, 1, 1], intr[:, 1, 2], intr[:, 2, 2] = fx, 540, 1
    root = torch.randn(frames, 3, generator=gen) * 300
    pose = torch.randn(frames, joints, 3, generator=gen) * 250
    pose[:, 0] = 0
    world = (pose + root[:, None]).repeat_interleave(views, 0)                     # (S, J, 3)
    cam = torch.einsum("sab,sjb->sja", rot, world) + trans[:, None]
    px = torch.einsum("sab,sjb->sja", intr, cam / cam[..., 2:3])[..., :2] + torch.randn(s, joints, 2, generator=gen) * 1.5
    vis = (torch.rand(s, joints, generator=gen) > 0.15).float()
    view_mask = torch.ones(frames, views)
    view_mask[1::2, -1] = 0
    target3d = torch.einsum("sab,sjb->sja", rot, pose.repeat_interleave(views, 0))
    target_w = (torch.rand(s, joints, generator=gen) > 0.1).float()
    inp = ((px - px[:, :1]) / 100 * vis[..., None]).reshape(s, 2 * joints)
    t = dict(input=inp, x2d=px, vis=vis, view_mask=view_mask, rot=rot, trans=trans, intr=intr, root=root,
             target3d=target3d, target_w=target_w)
    return {k: v.to(device) for k, v in t.items()}


def huber(r, delta):
    return F.huber_loss(r, torch.zeros_like(r), reduction="none", delta=delta)


def weak_loss(x_n, b, mu, sigma, frames, views, joints, lam=0.8, delta=1.0, min_depth=100.0):
    x = (x_n * sigma + mu).view(frames, views, joints, 3)                         # camera frame, mm
    rot = b["rot"].view(frames, views, 3, 3)
    m = b["view_mask"]                                                              # (F, V)
    w = torch.einsum("fvba,fvjb->fvja", rot, x)                                     # R^T X: world frame
    n = m.sum(1).clamp(min=1)
    wbar = (m[..., None, None] * w).sum(1) / n[:, None, None]                       # (F, J, 3)
    l_m = (m[..., None, None] * huber(wbar[:, None] - w, delta)).sum() / (3 * joints * m.sum())
    a = wbar + b["root"][:, None]                                                    # (F, J, 3) world
    y = torch.einsum("fvab,fjb->fvja", rot, a) + b["trans"].view(frames, views, 1, 3)
    zc = torch.clamp(y[..., 2:3], min=min_depth)                                    # depth guard
    p = y[..., :2] / zc
    k = b["intr"].view(frames, views, 3, 3)
    xbar = torch.einsum("fvab,fvjb->fvja", k[..., :2, :2], p) + k[..., :2, 2][:, :, None]
    wv = m[..., None] * b["vis"].view(frames, views, joints)                        # (F, V, J)
    r = huber(xbar - b["x2d"].view(frames, views, joints, 2), delta)
    l_r = (wv[..., None] * r).sum() / (2 * wv.sum()).clamp(min=1e-12)
    return lam * l_m + (1 - lam) * l_r


def strong_loss(x_n, b, mu, sigma, frames, views, joints, delta=1.0):
    x = (x_n * sigma + mu).view(frames * views, joints, 3)
    wv = b["view_mask"].reshape(-1, 1) * b["target_w"]
    r = huber(x - b["target3d"], delta)
    return (wv[..., None] * r).sum() / (3 * wv.sum()).clamp(min=1e-12)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hidden", type=int, default=1024)
    ap.add_argument("--blocks", type=int, default=2)
    ap.add_argument("--joints", type=int, default=18)
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--views", type=int, default=16)
    ap.add_argument("--dropout", type=float, default=0.5)
    ap.add_argument("--warmup", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=50)
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--threads", type=int, default=0,
                    help="CPU threads for the step (torch.set_num_threads; 0 = PyTorch's default, every core)")
    ap.add_argument("--compile", action="store_true", help="torch.compile the step (reported separately)")
    args = ap.parse_args()
    dev = torch.device(args.device)
    if args.threads > 0:
        # Intra-op threads run the products and element-wise ops; one inter-op thread, as mvlift
        # runs one op at a time.
        torch.set_num_threads(args.threads)
        torch.set_num_interop_threads(1)
    if dev.type == "cuda" and not torch.cuda.is_available():
        sys.exit("torch_step.py: no CUDA device visible to PyTorch (use --device cpu for a dry run)")
    torch.backends.cuda.matmul.allow_tf32 = False   # mvlift computes in plain f32: compare like with like
    torch.backends.cudnn.allow_tf32 = False
    gen = torch.Generator().manual_seed(7)
    j, fr, vw = args.joints, args.frames, args.views
    b = synthetic_batch(fr, vw, j, dev, gen)
    mu = torch.zeros(3 * j, device=dev)
    sigma = torch.full((3 * j,), 250.0, device=dev)
    sigma[:3] = 0
    out = {"torch_version": torch.__version__, "device": torch.cuda.get_device_name(dev) if dev.type == "cuda" else "cpu",
           "threads": torch.get_num_threads(),
           "samples_per_step": fr * vw, "hidden": args.hidden, "joints": j, "frames": fr, "views": vw,
           "tf32": False, "compiled": args.compile, "command": " ".join(sys.argv)}
    for sup in ["weak", "strong"]:
        torch.manual_seed(1)
        net = Lifter(2 * j, args.hidden, 3 * j, args.blocks, args.dropout).to(dev).train()
        opt = torch.optim.Adam(net.parameters(), lr=5e-4, betas=(0.9, 0.999), eps=1e-8, weight_decay=1e-5)
        loss_fn = weak_loss if sup == "weak" else strong_loss

        def step():
            opt.zero_grad(set_to_none=True)
            loss = loss_fn(net(b["input"]), b, mu, sigma, fr, vw, j)
            loss.backward()
            opt.step()
            return loss

        if args.compile:
            step = torch.compile(step)
        sync = torch.cuda.synchronize if dev.type == "cuda" else (lambda: None)
        for _ in range(args.warmup):
            step()
        sync()
        ms = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            loss = step()
            sync()
            ms.append((time.perf_counter() - t) * 1e3)
        med = statistics.median(ms)
        out[f"{sup}_step"] = {"median_ms": med, "min_ms": min(ms), "runs": len(ms), "steps_per_s": 1e3 / med,
                              "samples_per_s": 1e3 / med * fr * vw, "last_loss": float(loss.detach())}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
