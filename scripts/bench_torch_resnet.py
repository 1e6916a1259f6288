#!/usr/bin/env python3
"""PyTorch timings of the same ResNet encoder that `wildhand bench net` times (an outside
reference only): stem 7x7/2 + max-pool, bottleneck (50) or basic (18/34) stages, global
average pool, a linear layer to v. Train step = forward, mean squared v, backward, Adam with
weight decay 1e-5. Inference = eval mode, no_grad. Prints one JSON object."""
import argparse, json, statistics, time
import torch
import torch.nn as nn


class Block(nn.Module):
    def __init__(self, cin, mid, stride, bottleneck):
        super().__init__()
        cout = mid * (4 if bottleneck else 1)
        if bottleneck:
            layers = [nn.Conv2d(cin, mid, 1, bias=False), nn.BatchNorm2d(mid), nn.ReLU(),
                      nn.Conv2d(mid, mid, 3, stride, 1, bias=False), nn.BatchNorm2d(mid), nn.ReLU(),
                      nn.Conv2d(mid, cout, 1, bias=False), nn.BatchNorm2d(cout)]
        else:
            layers = [nn.Conv2d(cin, mid, 3, stride, 1, bias=False), nn.BatchNorm2d(mid), nn.ReLU(),
                      nn.Conv2d(mid, cout, 3, 1, 1, bias=False), nn.BatchNorm2d(cout)]
        self.body = nn.Sequential(*layers)
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))
        self.cout = cout

    def forward(self, x):
        s = x if self.down is None else self.down(x)
        return torch.relu(self.body(x) + s)


def encoder(depth, width, cin, outputs):
    counts, bott = {18: ([2, 2, 2, 2], False), 34: ([3, 4, 6, 3], False), 50: ([3, 4, 6, 3], True)}[depth]
    layers = [nn.Conv2d(cin, width, 7, 2, 3, bias=False), nn.BatchNorm2d(width), nn.ReLU(), nn.MaxPool2d(3, 2, 1)]
    c = width
    for stage, n in enumerate(counts):
        for i in range(n):
            b = Block(c, width << stage, 2 if i == 0 and stage > 0 else 1, bott)
            layers.append(b)
            c = b.cout
    layers += [nn.AdaptiveAvgPool2d(1), nn.Flatten(), nn.Linear(c, outputs)]
    return nn.Sequential(*layers)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--depth", type=int, default=50)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--size", type=int, default=224)
    ap.add_argument("--infer-batch", type=int, default=1)
    ap.add_argument("--infer-size", type=int, default=320)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--threads", type=int, default=0)
    a = ap.parse_args()
    if a.threads:
        torch.set_num_threads(a.threads)
    torch.manual_seed(1)
    net = encoder(a.depth, 64, 3, 26)
    opt = torch.optim.Adam(net.parameters(), lr=1e-4, weight_decay=1e-5)
    x = torch.randn(a.batch, 3, a.size, a.size)
    train = []
    net.train()
    for i in range(a.warmup + a.reps):
        t = time.perf_counter()
        opt.zero_grad()
        loss = net(x).pow(2).mean()
        loss.backward()
        opt.step()
        if i >= a.warmup:
            train.append(time.perf_counter() - t)
    net.eval()
    xi = torch.randn(a.infer_batch, 3, a.infer_size, a.infer_size)
    infer = []
    with torch.no_grad():
        for i in range(a.warmup + 2 * a.reps):
            t = time.perf_counter()
            net(xi)
            if i >= a.warmup:
                infer.append(time.perf_counter() - t)
    print(json.dumps({"framework": f"pytorch {torch.__version__}", "threads": torch.get_num_threads(), "depth": a.depth,
                      "train": {"batch": a.batch, "size": a.size, "seconds": train, "median": statistics.median(train)},
                      "inference": {"batch": a.infer_batch, "size": a.infer_size, "seconds": infer, "median": statistics.median(infer)}}))


if __name__ == "__main__":
    main()
