"""Training one network for one actor: contiguous-run batches, Adam, early stopping, resumable checkpoints, DDP."""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from dataset.features.lpc import SUBFRAMES
from dataset.features.mfcc import FeatureParams
from dataset.shards.loader import ContiguousRuns, FrameWindows, TakeArrays, run_starts

from dag.errors import InputError, show

from . import checkpoint as ckpt
from . import tempo
from .inputs import inputs, reach, source, window
from .items import DEFAULT_HIDDEN
from .losses import total_loss
from .models.nets import build, start_from
from .start import start_weights

@dataclass
class TrainConfig:
    """One training run (a profile in params.yaml, plus the model)."""

    model: str = "bilstm_attn"
    hidden: int = 256
    epochs: int = 500
    lr: float = 1e-5
    batch_runs: int = 4  # runs per batch; batch_runs x run_length windows (paper: 100)
    run_length: int = 25
    w2: float = 0.1  # weight of the smoothness term
    w_vel: float = 0.0  # weight of the velocity term (losses.velocity; not in the paper: 0 is its loss)
    w_spread: float = 0.0  # weight of the spread term (losses.spread: a face that moves more, at a cost in RMSE)
    patience: int = 20  # epochs without validation improvement before stopping
    seed: int = 0
    threads: int = 2
    max_runs_per_epoch: int = 0  # 0: all
    dropout: float = 0.0  # between the BiLSTM layers and before the dense layers
    input_noise: float = 0.0  # std of Gaussian noise added to the standardised features while training
    active_std: float = -1.0  # >= 0: channels whose training std (0-1 scale) is at most this output their mean, unlearnt
    output_init: str = "none"  # "mean": the last layer's bias starts at the training mean pose
    window: int = 64  # feature frames per input window (the paper's 64, about 2.13 s), centred unless window_future
    window_future: int | None = None  # of them, after its frame (null: centred, the paper's; 0: low latency, see streaming)
    refit: bool = False  # after early stopping, train afresh on train + validation takes for the chosen epochs
    ensemble: int = 1  # networks trained alike from seeds seed, seed + 1, ...; the model averages them
    attention_std: float = 4.0  # frames: width of the attention's initial focus on the window's centre
    output_gain: str = "none"  # "validation": per-channel gain on the output's motion, fitted on the validation takes
    tempo: tuple[float, ...] | None = None  # training takes also train as copies this many times as long (training/tempo.py)
    motion: float = 0.0  # > 0: each take's predicted motion restored to this times the training spread (training/gain.py)


LATER_FIELDS = ("w_vel", "w_spread", "window_future", "tempo", "motion")  # TrainConfig fields added after checkpoints were first written
SET_ONLY = ("window_future", "tempo")  # fields a checkpoint records only when set: a model of their default is written as before


def settings_key(config: dict) -> dict:
    """A TrainConfig's fields as a run is matched by (resume, the pipeline's claim): fields added later that hold their
    default are left out, so a run killed before they existed resumes under the code that has them."""
    defaults = asdict(TrainConfig())
    return {k: v for k, v in config.items() if not (k in LATER_FIELDS and v == defaults[k])}


def recorded(cfg: TrainConfig) -> dict:
    """A TrainConfig as a checkpoint records it: its fields, those of SET_ONLY only when set."""
    return {k: v for k, v in asdict(cfg).items() if not (k in SET_ONLY and v is None)}


def config(kind: str, hidden: int | None, settings: dict) -> TrainConfig:
    """A TrainConfig for a network kind and size from a profile's settings (keys that are not its fields are ignored;
    a kind with a window of its own, training/inputs.py, keeps it whatever the settings say); ValueError in one line
    when window_future does not fit that window."""
    known = {f.name for f in fields(TrainConfig)} - {"model", "hidden"}
    size = hidden if hidden is not None else DEFAULT_HIDDEN.get(kind, TrainConfig.hidden)
    chosen = {k: v for k, v in settings.items() if k in known}
    if "tempo" in chosen:
        chosen["tempo"] = tempo.factors(chosen["tempo"])
    if "motion" in chosen:
        chosen["motion"] = motion_target(chosen["motion"])
    return kind_window(TrainConfig(model=kind, hidden=size, **chosen))


MAX_MOTION = 2.0  # a spread target above twice the actor's own is no restoration


class MotionError(InputError):
    """A `motion` setting that is not a number in [0, MAX_MOTION]."""


def motion_target(value: Any) -> float:
    """The `motion` setting as a float in [0, MAX_MOTION]; MotionError in one line naming params.yaml otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= MAX_MOTION:
        raise MotionError(f"params.yaml: train motion: {show(value)} is not a number from 0 (off) to {MAX_MOTION:g} "
                          "(the spread a take's prediction is restored to, as a fraction of the training takes')")
    return float(value)


def kind_window(cfg: TrainConfig) -> TrainConfig:
    """The config with the window its kind reads (training/inputs.py); ValueError in one line when window_future does
    not fit it."""
    cfg = replace(cfg, window=window(cfg.model, cfg.window))
    reach(cfg.model, cfg.window, cfg.window_future)
    return cfg


def network(cfg: TrainConfig, n_features: int, n_out: int) -> torch.nn.Module:
    """The untrained network a kind-windowed `cfg` describes, for `n_features` inputs and `n_out` channels."""
    return build(cfg.model, n_features, cfg.hidden, n_out, cfg.dropout, cfg.window, cfg.attention_std, future=cfg.window_future)


def mean_pose(takes: list[TakeArrays]) -> np.ndarray:
    """The takes' mean pose over their valid frames, on the 0-1 scale."""
    return np.concatenate([t.targets[t.valid] for t in takes]).mean(axis=0) / 100.0


def feature_stats(takes: list[TakeArrays]) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-feature mean and std over the training frames (stored in the checkpoint for inference)."""
    x = np.concatenate([t.features for t in takes]).astype(np.float64)
    return torch.tensor(x.mean(axis=0), dtype=torch.float32), torch.tensor(x.std(axis=0) + 1e-6, dtype=torch.float32)


def predict_takes(net: torch.nn.Module, takes: list[TakeArrays], mean: torch.Tensor, std: torch.Tensor,
                  batch: int = 512, window: int = 64, future: int | None = None) -> list[np.ndarray]:
    """(frames, channels) predictions on the 0-1 scale for every frame of each take (windows with `future` frames
    after their frame; None: centred)."""
    net.eval()
    out = []
    dev = mean.device
    with torch.no_grad():
        for t in takes:
            ds = FrameWindows([t], window=window, only_valid=False, future=future)
            preds = []
            for lo in range(0, len(ds), batch):
                x, _, _ = ds.__getitems__(list(range(lo, min(lo + batch, len(ds)))))
                preds.append(net((x.to(dev) - mean) / std).cpu())
            out.append(torch.cat(preds).numpy() if preds else np.zeros((0, t.targets.shape[1]), np.float32))
    net.train()
    return out


def rmse(preds: list[np.ndarray], takes: list[TakeArrays], channels: np.ndarray | None = None) -> float:
    """RMSE on the 0-1 scale over all valid frames and recorded channels (optionally only `channels`)."""
    se = 0.0
    n = 0
    for p, t in zip(preds, takes):
        m = t.mask & t.valid[:, None]
        if channels is not None:
            m = m & channels[None, :]
        d = (p - t.targets / 100.0)[m]
        se += float((d ** 2).sum())
        n += int(m.sum())
    return math.sqrt(se / n) if n else float("nan")


def truth_spread(takes: list[TakeArrays]) -> np.ndarray:
    """Per-channel std (0-1 scale) of the takes' recorded truth over their valid frames (what `motion` restores to)."""
    from .gain import spread

    y = np.concatenate([t.targets[t.valid] for t in takes]) / 100.0
    m = np.concatenate([np.broadcast_to(t.mask, t.targets.shape)[t.valid] for t in takes])
    return spread(y, m).astype(np.float32)


def _with_window(meta: dict | None, window: int, future: int | None = None) -> dict:
    """The checkpoint's metadata, its feature params saying the window the network reads (and its future, when set)."""
    meta = dict(meta or {})
    if "features" in meta:
        meta["features"] = {**meta["features"], "window_frames": window,
                            **({} if future is None else {"window_future": future})}
    return meta


def target_prior(takes: list[TakeArrays], active_std: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Training mean pose (0-1) and the channels left out of learning (recorded nowhere, or not moving)."""
    y = np.concatenate([t.targets[t.valid] for t in takes]).astype(np.float64) / 100.0
    recorded = np.logical_or.reduce([t.mask.any(axis=0) for t in takes])
    fixed = ~recorded | ((y.std(axis=0) <= active_std) if active_std >= 0 else np.zeros(y.shape[1], bool))
    return torch.tensor(y.mean(axis=0), dtype=torch.float32), torch.from_numpy(fixed)


def _dist() -> tuple[int, int]:
    if int(os.environ.get("WORLD_SIZE", "1")) > 1:
        import torch.distributed as dist

        if not dist.is_initialized():
            dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def device_for(rank: int) -> torch.device:
    """CUDA (the rank's local GPU under torchrun) when present, else the CPU."""
    if torch.cuda.is_available():
        local = int(os.environ.get("LOCAL_RANK", rank)) % torch.cuda.device_count()
        torch.cuda.set_device(local)
        return torch.device("cuda", local)
    return torch.device("cpu")


@dataclass
class _Run:
    """A run's moving parts: the network (and its DDP wrapper), optimiser, batches, feature statistics and state."""

    cfg: TrainConfig
    net: torch.nn.Module
    model: torch.nn.Module  # `net`, or its DistributedDataParallel wrapper
    opt: torch.optim.Optimizer
    runs: ContiguousRuns
    loader: torch.utils.data.DataLoader
    device: torch.device
    mean: torch.Tensor  # feature statistics on the CPU (stored in checkpoints) and on the device (used)
    std: torch.Tensor
    mean_d: torch.Tensor
    std_d: torch.Tensor
    learnt_d: torch.Tensor  # channels that carry a loss
    recorded: np.ndarray
    truth_std: np.ndarray  # the training truth's spread per channel (stored in checkpoints for `motion`)
    rank: int
    world: int
    state: dict  # epoch, best_val, best_epoch, history: what a checkpoint resumes


def _setup(cfg: TrainConfig, train_takes: list[TakeArrays], last: Path, log: Callable[[str], None],
           copies: list[TakeArrays] | None = None, start: Path | None = None) -> _Run:
    """Seed, build the network and optimiser, and resume them from `last` when it exists, else start from the
    pretrained checkpoint `start` when given. The batches also draw on `copies` (tempo copies) at as many runs per
    epoch as `train_takes` alone give; statistics are the takes' own."""
    rank, world = _dist()
    device = device_for(rank)
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    if device.type == "cpu":
        torch.use_deterministic_algorithms(True)  # bit-identical resume; cuDNN LSTMs have no such mode
    dim = train_takes[0].features.shape[1]
    width = train_takes[0].targets.shape[1]
    net = network(cfg, dim, width)
    saved = ckpt.load(last) if last.is_file() else None
    if saved is None and start is not None:
        weights = start_weights(ckpt.load(start), asdict(cfg))
        left = start_from(net, weights)
        log(f"started from the pretrained {start.parent.name}: all weights but {', '.join(left) or 'none'}")
    mean, std = feature_stats(train_takes)
    pose, fixed = target_prior(train_takes, cfg.active_std)
    net.set_prior(pose, fixed if cfg.active_std >= 0 else torch.zeros_like(fixed), cfg.output_init == "mean")
    state = {"epoch": 0, "best_val": float("inf"), "best_epoch": -1, "history": {"train": [], "val": []}}
    if saved is not None:
        if settings_key(saved["config"]) != settings_key(asdict(cfg)):
            raise ckpt.CheckpointError(f"{last}: trained with other settings; remove it to start afresh")
        net.load_state_dict(saved["model"])
    net.to(device)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)  # made after the move, so its state lives on `device`
    if saved is not None:
        opt.load_state_dict(saved["optimizer"])
        torch.set_rng_state(saved["rng"])
        state = {k: saved[k] for k in state}
        log(f"resumed from {last} after epoch {state['epoch']}")
    model = net
    if world > 1:
        model = torch.nn.parallel.DistributedDataParallel(net, device_ids=[device.index] if device.type == "cuda" else None)
    runs = ContiguousRuns(list(train_takes) + list(copies or []), run_length=cfg.run_length, window=cfg.window, seed=cfg.seed,
                          future=cfg.window_future, per_epoch=run_count(train_takes, cfg.run_length) if copies else None)
    runs.shard(rank, world)
    loader = torch.utils.data.DataLoader(runs, batch_size=cfg.batch_runs, num_workers=0)
    recorded = np.logical_or.reduce([t.mask.any(axis=0) for t in train_takes])
    return _Run(cfg, net, model, opt, runs, loader, device, mean, std, mean.to(device), std.to(device),
                (~net.fixed).to(device), recorded, truth_spread(train_takes), rank, world, state)  # fixed channels carry no loss


def run_count(takes: list[TakeArrays], run_length: int) -> int:
    """How many runs of `run_length` frames an epoch over `takes` draws."""
    return sum(len(run_starts(len(t.valid), run_length)) for t in takes)


def tempo_copies(cfg: TrainConfig, takes: list[TakeArrays], meta: dict | None) -> list[TakeArrays]:
    """The takes' tempo copies (none unless cfg.tempo), derivative columns scaled by the layout of the shards' feature
    params in `meta` (FeatureParams' defaults where it has none; LPC columns are no derivatives)."""
    if not cfg.tempo or not takes:
        return []
    dim = takes[0].features.shape[1]
    if source(cfg.model).column == "lpc":  # rows of SUBFRAMES sub-frames, no derivatives
        return tempo.copies(takes, cfg.tempo, tempo.derivative_orders(dim, None, 0), SUBFRAMES)
    feats = (meta or {}).get("features") or {}  # a manifest records every FeatureParams field; else the defaults
    n_mfcc, deltas = int(feats.get("n_mfcc", FeatureParams.n_mfcc)), int(feats.get("deltas", FeatureParams.deltas))
    return tempo.copies(takes, cfg.tempo, tempo.derivative_orders(dim, n_mfcc, deltas))


def _run_epoch(run: _Run, epoch: int, progress: Callable[[dict], None] | None) -> tuple[list[float], int, float, int]:
    """One pass over the epoch's batches: the losses, the windows seen, the start time and the steps of an epoch."""
    cfg = run.cfg
    run.runs.set_epoch(epoch)
    losses = []
    n_windows = 0
    t0 = time.monotonic()
    total_steps = (len(run.runs.runs()) // run.world + cfg.batch_runs - 1) // cfg.batch_runs
    for step, (x, y, m, v) in enumerate(run.loader):
        if cfg.max_runs_per_epoch and step * cfg.batch_runs >= cfg.max_runs_per_epoch:
            break
        b, r = x.shape[:2]
        x, y, m, v = x.to(run.device), y.to(run.device), m.to(run.device), v.to(run.device)
        z = (x - run.mean_d) / run.std_d
        if cfg.input_noise > 0:
            z = z + cfg.input_noise * torch.randn_like(z)
        pred = run.model(z.reshape(b * r, *x.shape[2:])).reshape(b, r, -1)
        loss, _, _ = total_loss(pred, y, m & run.learnt_d, v, cfg.w2, cfg.w_vel, cfg.w_spread)
        run.opt.zero_grad()
        loss.backward()
        run.opt.step()
        losses.append(float(loss.detach()))
        n_windows += b * r
        if progress and step % 10 == 0:
            rate = n_windows / max(time.monotonic() - t0, 1e-9)
            left = (cfg.epochs - epoch - 1) * total_steps + (total_steps - step - 1)
            progress({"epoch": epoch + 1, "epochs": cfg.epochs, "step": step + 1, "steps": total_steps,
                      "loss": losses[-1], "windows_per_s": rate,
                      "eta_s": left * cfg.batch_runs * cfg.run_length / max(rate, 1e-9)})
    return losses, n_windows, t0, total_steps


def _save_epoch(run: _Run, epoch: int, losses: list[float], val: float, has_val: bool, keep_last: bool,
                out: Path, meta: dict | None) -> bool:
    """Record the epoch in the state and in last.pt (and best.pt when it improved); whether it improved."""
    state = run.state
    state["history"]["train"].append(float(np.mean(losses)) if losses else float("nan"))
    state["history"]["val"].append(float(val) if has_val else float("nan"))  # no validation: no curve
    state["epoch"] = epoch + 1
    improved = keep_last or val < state["best_val"]
    if improved:
        state["best_val"], state["best_epoch"] = float(val), epoch + 1
    cpu_state = {k: v.detach().cpu() for k, v in run.net.state_dict().items()}
    record = {"config": recorded(run.cfg), "kind": run.cfg.model, "model": cpu_state, "optimizer": run.opt.state_dict(),
              "rng": torch.get_rng_state(), "feat_mean": run.mean, "feat_std": run.std,
              "recorded": torch.from_numpy(run.recorded), "truth_std": torch.from_numpy(run.truth_std), **_with_window(meta, run.cfg.window, run.cfg.window_future),
              **state}
    if run.rank == 0:
        ckpt.save(out / "last.pt", record)
        if improved:
            ckpt.save(out / "best.pt", record)
    return improved


def train(cfg: TrainConfig, train_takes: list[TakeArrays], val_takes: list[TakeArrays], out: Path,
          progress: Callable[[dict], None] | None = None, log: Callable[[str], None] = print,
          stop_after_epochs: int | None = None, meta: dict | None = None, keep_last: bool = False,
          start: Path | None = None) -> dict:
    """Train (or resume from `out/last.pt`) and keep `best.pt` by validation RMSE; returns the summary.

    `last.pt` is written after every epoch with model, optimiser, RNG and epoch, so a killed run
    resumes where it was and ends as an uninterrupted one would (CPU, same seed). `meta` (the rig and
    the feature params of the shards) is stored in every checkpoint, for inference and export. With
    `keep_last` (a refit: no validation takes), best.pt is the last epoch's model. The network reads what its kind
    reads (training/inputs.py): the takes' MFCC, or their LPC for `facegood`. With cfg.tempo the batches also draw
    on tempo copies of the training takes (training/tempo.py), at the same number of steps per epoch. A fresh run
    starts from the pretrained checkpoint `start` when given (training/pretrain.py: all but the output layer).
    """
    train_takes, val_takes = inputs(train_takes, cfg.model), inputs(val_takes, cfg.model)
    cfg = kind_window(cfg)
    copies = tempo_copies(cfg, train_takes, meta)
    if copies:
        log(f"tempo copies at {', '.join(f'{f:g}x' for f in cfg.tempo)}: {len(copies)} more takes, as many steps per epoch")
    run = _setup(cfg, train_takes, out / "last.pt", log, copies, start)
    state = run.state
    t_start = time.monotonic()
    epochs_run = 0
    if not val_takes and not keep_last:
        log("no validation takes: early stopping and best.pt go by the training loss")
    while state["epoch"] < cfg.epochs:
        if state["epoch"] - max(state["best_epoch"], 0) >= cfg.patience:  # a resumed run that had stopped early
            break
        epoch = state["epoch"]
        losses, n_windows, t0, total_steps = _run_epoch(run, epoch, progress)
        val = (rmse(predict_takes(run.net, val_takes, run.mean_d, run.std_d, window=cfg.window,
                                  future=cfg.window_future), val_takes) if val_takes else float(np.mean(losses)))
        improved = _save_epoch(run, epoch, losses, val, bool(val_takes), keep_last, out, meta)
        rate = n_windows / max(time.monotonic() - t0, 1e-9)
        if progress and run.rank == 0:
            progress({"epoch": epoch + 1, "epochs": cfg.epochs, "step": total_steps, "steps": max(total_steps, 1),
                      "epoch_end": True, "train_loss": state["history"]["train"][-1],
                      "val_rmse": float(val) if val_takes else None, "lr": run.opt.param_groups[0]["lr"],
                      "windows_per_s": rate})
        log(f"epoch {epoch + 1}/{cfg.epochs}: train loss {state['history']['train'][-1]:.5f}, val RMSE {val:.4f}"
            f"{' (best)' if improved else ''}, {rate:.0f} windows/s")
        epochs_run += 1
        if epoch + 1 - max(state["best_epoch"], 0) >= cfg.patience:
            log(f"early stop: no validation improvement for {cfg.patience} epochs")
            break
        if stop_after_epochs is not None and epochs_run >= stop_after_epochs:
            break
    return _summary(run, epochs_run, t_start, bool(val_takes), keep_last, log)


def _summary(run: _Run, epochs_run: int, t_start: float, has_val: bool, keep_last: bool,
             log: Callable[[str], None]) -> dict:
    """The run's summary, with a digest of the final weights (equal for equal runs)."""
    import hashlib

    state = run.state
    digest = hashlib.sha256(b"".join(v.detach().cpu().numpy().tobytes()
                                     for v in run.net.state_dict().values())).hexdigest()[:16]
    selected = "last epoch" if keep_last else "validation RMSE" if has_val else "training loss (no validation takes)"
    log(f"trained {epochs_run} epoch(s) in {time.monotonic() - t_start:.1f} s")  # timings live in logs, not outputs
    return {"best_val": state["best_val"], "best_epoch": state["best_epoch"], "epochs": state["epoch"], "selected_by": selected,
            "rank": run.rank, "world": run.world, "weights_sha": digest}
