"""Mixture and quantile heads against the folds: does an output that models the uncertainty move the face without
losing RMSE?

Usage: python bench/heads.py [--folds 4] [--epochs 10] [--components 3] [--dir DIR]
The folds, takes and network are bench/motion.py's (FACEGOOD's non-test takes; ours-32, window 16, dropout and input
noise 0.3, lr 1e-3, 10 epochs, no early stopping). The network's last dense layer is replaced by a mixture density
head: per channel, K Gaussians (weights, means, widths of at least 0.01), trained by their negative log-likelihood
on the recorded, moving channels. Two outputs are scored, as bench/motion.py scores its variants: the mixture's mean
(what squared error asks for) and its mode (the mean of the most probable component: a face that commits to one
shape). A second network has a quantile head: per channel, the 0.1, 0.5 and 0.9 quantiles (linear outputs starting
at the training takes' quantiles) trained by the pinball loss, scored by its median (what absolute error asks for).
Writes bench/results/heads.json. Not a product setting: it stays a measurement unless it holds.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

MIN_WIDTH = 0.01  # the narrowest Gaussian (0-1 scale): a component may not collapse onto one frame's value
QUANTILES = (0.1, 0.5, 0.9)  # the quantile head's levels; its median is scored


def mixture_net(n_features: int, n_out: int, per_channel: int, dropout: float, window: int) -> torch.nn.Module:
    """The attention BiLSTM (hidden 32) with its last layer giving `per_channel` values per channel, unscaled."""
    from training.models.nets import build

    net = build("bilstm_attn", n_features, 32, n_out, dropout, window)
    net.out = torch.nn.Linear(net.out.in_features, n_out * per_channel)
    net.finish = lambda y: y  # no output prior: the head's values are the mixture's parameters
    return net


def params(raw: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(..., channels * 3K) to log-weights, means and widths, each (..., channels, K)."""
    raw = raw.reshape(*raw.shape[:-1], -1, 3, k)
    logw = torch.log_softmax(raw[..., 0, :], dim=-1)
    return logw, torch.sigmoid(raw[..., 1, :]), MIN_WIDTH + torch.nn.functional.softplus(raw[..., 2, :])


def nll(raw: torch.Tensor, y: torch.Tensor, m: torch.Tensor, k: int) -> torch.Tensor:
    """Mean negative log-likelihood of the targets under the mixtures, over the masked entries."""
    logw, mu, sd = params(raw, k)
    logp = logw - torch.log(sd) - 0.5 * ((y[..., None] - mu) / sd) ** 2
    per = -torch.logsumexp(logp, dim=-1)
    w = m.to(per.dtype)
    return (per * w).sum() / w.sum().clamp_min(1.0)


def pinball(raw: torch.Tensor, y: torch.Tensor, m: torch.Tensor, k: int = 0) -> torch.Tensor:
    """The quantile head's pinball loss at QUANTILES (linear outputs), summed over the levels and averaged over the
    masked entries."""
    q = raw.reshape(*raw.shape[:-1], -1, len(QUANTILES))
    tau = torch.tensor(QUANTILES, dtype=q.dtype)
    e = y[..., None] - q
    per = torch.maximum(tau * e, (tau - 1) * e).sum(-1)
    w = m.to(per.dtype)
    return (per * w).sum() / w.sum().clamp_min(1.0)


def fit(rest: list, k: int, epochs: int, seed: int = 0, head: str = "mixture"):
    """Train the mixture (K components) or quantile network on `rest`; returns it with its feature normalisation
    and the channels it learns."""
    from dataset.shards.loader import ContiguousRuns
    from training.trainer import feature_stats, target_prior

    torch.manual_seed(seed)
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    mean, std = feature_stats(rest)
    pose, fixed = target_prior(rest, 0.005)
    per_channel, loss_of = (3 * k, nll) if head == "mixture" else (len(QUANTILES), pinball)
    net = mixture_net(rest[0].features.shape[1], rest[0].targets.shape[1], per_channel, 0.3, 16)
    if head == "quantile":  # linear outputs starting at each channel's training quantiles (a sigmoid saturates at 0)
        y = np.concatenate([t.targets[t.valid] / 100.0 for t in rest])
        with torch.no_grad():
            net.out.bias.copy_(torch.from_numpy(np.quantile(y, QUANTILES, axis=0).T.reshape(-1).astype(np.float32)))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    runs = ContiguousRuns(rest, run_length=25, window=16, seed=seed)
    loader = torch.utils.data.DataLoader(runs, batch_size=4, num_workers=0)
    for epoch in range(epochs):
        runs.set_epoch(epoch)
        for x, y, m, v in loader:
            b, r = x.shape[:2]
            z = (x - mean) / std + 0.3 * torch.randn_like(x)
            raw = net(z.reshape(b * r, *x.shape[2:])).reshape(b, r, -1)
            loss = loss_of(raw, y, m & v[..., None] & ~fixed, k)
            opt.zero_grad()
            loss.backward()
            opt.step()
    return net, mean, std, pose.numpy(), fixed.numpy()


def outputs(net, held: list, mean, std, pose: np.ndarray, fixed: np.ndarray, k: int) -> tuple[list, list]:
    """The mixture's mean and mode per held-out take, (frames, channels); fixed channels keep the training mean."""
    from training.trainer import predict_takes

    means, modes = [], []
    for raw in predict_takes(net, held, mean, std, window=16):
        logw, mu, _ = params(torch.from_numpy(raw), k)
        w = logw.exp()
        mixed = (w * mu).sum(-1).numpy()
        mode = torch.gather(mu, -1, logw.argmax(-1, keepdim=True)).squeeze(-1).numpy()
        means.append(np.where(fixed, pose, mixed))
        modes.append(np.where(fixed, pose, mode))
    return means, modes


def medians(net, held: list, mean, std, pose: np.ndarray, fixed: np.ndarray) -> list:
    """The quantile head's median per held-out take, (frames, channels); fixed channels keep the training mean."""
    from training.trainer import predict_takes

    mid = QUANTILES.index(0.5)
    out = []
    for raw in predict_takes(net, held, mean, std, window=16):
        q = np.clip(raw.reshape(*raw.shape[:-1], -1, len(QUANTILES))[..., mid], 0.0, 1.0)
        out.append(np.where(fixed, pose, q))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--folds", type=int, default=4)
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--components", type=int, default=3)
    ap.add_argument("--dir", help="workspace parent (default: a temporary folder)")
    args = ap.parse_args()
    import tempfile

    import motion as bench_motion
    import tune as bench_tune

    from training.folds import take_folds

    if not (bench_tune.FG / "bs_name.npy").is_file():
        raise SystemExit(f"{bench_tune.FG}: the FACEGOOD takes are not there")
    ws = Path(args.dir or tempfile.mkdtemp(prefix="a2f-heads-")) / "ws"
    if not (ws / "shards" / "_manifest.json").is_file():
        bench_tune.workspace(ws)
        bench_tune.a2f(ws, "run", "shard", "-j", "2")
    takes, test = bench_motion.pool(ws / "shards")
    lower = bench_motion.mouth(ws / "shards")
    folds = take_folds([t.take for t in takes], args.folds)
    t0 = time.monotonic()
    got: dict[str, dict] = {"mixture mean": {}, "mixture mode": {}, "quantile median": {}}
    for fold in folds:
        held, rest = [t for t in takes if t.take in fold], [t for t in takes if t.take not in fold]
        net, mean, std, pose, fixed = fit(rest, args.components, args.epochs)
        means, modes = outputs(net, held, mean, std, pose, fixed, args.components)
        got["mixture mean"].update({t.take: p for t, p in zip(held, means)})
        got["mixture mode"].update({t.take: p for t, p in zip(held, modes)})
        net, mean, std, pose, fixed = fit(rest, args.components, args.epochs, head="quantile")
        got["quantile median"].update({t.take: p for t, p in zip(held, medians(net, held, mean, std, pose, fixed))})
        print(f"fold {fold}: trained ({round(time.monotonic() - t0)} s)", flush=True)
    rows = {name: bench_motion.score(preds, takes, folds, lower) for name, preds in got.items()}
    for name, r in rows.items():
        print(f"{name:>15}: {100 * r['gain']:5.1f} % below the mean pose, std ratio {r['std_ratio']:.2f}, r {r['r']:.2f}, "
              f"p99 ratio {r['p99_ratio']:.2f}")
    result = {"command": "python bench/heads.py" + (f" --folds {args.folds}" if args.folds != 4 else "")
              + (f" --epochs {args.epochs}" if args.epochs != 10 else "")
              + (f" --components {args.components}" if args.components != 3 else ""),
              "folds": folds, "test_takes": test, "components": args.components, "seconds": round(time.monotonic() - t0),
              "variants": rows}
    (REPO / "bench" / "results" / "heads.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print("wrote bench/results/heads.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
