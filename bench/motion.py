"""Does the face move? The loss terms against cross-validation folds of real speech: RMSE gain and motion.

Usage: python bench/motion.py [--folds 4] [--epochs 10] [--dir DIR] [--variants NAME,NAME] [--without TAKE,TAKE]
The five FACEGOOD takes (../shared/data/facegood-1114) go into a fresh workspace as bench/tune.py adds them; the
shard stage splits them, and only the non-test takes are used: each variant (a network and its loss weights:
velocity w_vel, spread w_spread, or other training settings such as tempo copies) is trained on all folds but one and scored on the held-out fold, for a fixed
number of epochs (no early stopping: the held-out fold chooses nothing), by training.crossval.cross_validate.
The "gain" variants scale each fold's predictions by a post-hoc per-channel output gain fitted on the other
folds' out-of-fold predictions (fold gain: output_gain's least-squares slope; spread gain: truth std over
prediction std); the "take spread T" variants put each held-out take's prediction through the training setting
`motion: T` (its own motion, around its own mean, restored to T times the training takes' spread). Per variant: the mean gain below the training takes' mean pose, and over the moving mouth
channels (the rig's lower face, truth std > 0.05) of each held-out take's predictions the median std ratio,
Pearson r and p99 ratio, then their medians over the takes (crossval.take_medians, as the tune stage reports
them). Writes bench/results/motion.json and motion.png (gain against std ratio); with --variants, the other
variants' rows stay from the last run on the same folds and epochs. For "ours + velocity 1" (the demo profile) the
row lists each held-out take's moving mouth channels: truth std, r, std ratio and p99 ratio, and the take's median
r with the prediction shifted by -6 to 6 frames (r_by_lag). --without leaves takes
out of the folds (ST1/take1 is FACEGOOD's 2_01, the demo's test take) and writes motion_without_<takes>.json/.png.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

DEMO = {"model": "bilstm_attn", "hidden": 32, "lr": 1e-3, "w2": 0.0, "threads": 1, "window": 16, "dropout": 0.3,
        "input_noise": 0.3, "active_std": 0.005, "output_init": "mean"}  # the demo profile's network and training
VARIANTS = {  # name: (kind, loss weights, then None, an output gain fitted on the other folds ("slope", "spread") or
    # "seeds": the mean of two networks' predictions, from seeds 0 and 1 (what the profile's `ensemble: 2` trains);
    # "lstm": the mean of the network's and an LSTM's (same loss, seed 0) predictions; "seed 1": the network from seed 1;
    # "smooth S": the predictions through a Gaussian of S frames along time ("seeds, smooth S": of the two seeds' mean);
    # "idle[, seed 1]": trained on idle_masked takes (per take, the channels the animator left still carry no loss)
    # "take spread T" (last step): each held-out take's prediction through the `motion: T` spread restoration
    "ours": ("bilstm_attn", {}, None),
    "ours + velocity 1": ("bilstm_attn", {"w_vel": 1.0}, None),
    "ours + velocity 1 + fold gain": ("bilstm_attn", {"w_vel": 1.0}, "slope"),
    "ours + velocity 1 + spread gain": ("bilstm_attn", {"w_vel": 1.0}, "spread"),
    "ours + velocity 1 + 2 seeds": ("bilstm_attn", {"w_vel": 1.0}, "seeds"),
    "ours + velocity 1 (seed 1)": ("bilstm_attn", {"w_vel": 1.0}, "seed 1"),
    "ours + velocity 1 + lstm + velocity 1 (mean)": ("bilstm_attn", {"w_vel": 1.0}, "lstm"),
    "ours + velocity 2": ("bilstm_attn", {"w_vel": 2.0}, None),
    "ours + velocity 1 + attention std 1": ("bilstm_attn", {"w_vel": 1.0, "attention_std": 1.0}, None),
    "ours + velocity 1 + spread 0.03": ("bilstm_attn", {"w_vel": 1.0, "w_spread": 0.03}, None),
    "ours + velocity 1 + spread 0.1": ("bilstm_attn", {"w_vel": 1.0, "w_spread": 0.1}, None),
    "lstm": ("lstm", {}, None),
    "lstm + velocity 1": ("lstm", {"w_vel": 1.0}, None),
    "ours + velocity 1 + tempo 0.9 / 1.1": ("bilstm_attn", {"w_vel": 1.0, "tempo": (0.9, 1.1)}, None),
    "ours + velocity 1 + tempo 0.8 / 1.2": ("bilstm_attn", {"w_vel": 1.0, "tempo": (0.8, 1.2)}, None),
    "ours + velocity 1 + tempo 0.8 / 0.9 / 1.1 / 1.2": ("bilstm_attn", {"w_vel": 1.0, "tempo": (0.8, 0.9, 1.1, 1.2)}, None),
    "ours + velocity 1 + tempo 0.9 / 1.1 (seed 1)": ("bilstm_attn", {"w_vel": 1.0, "tempo": (0.9, 1.1)}, "seed 1"),
    "ours + velocity 1 + tempo 0.8 / 0.9 / 1.1 / 1.2 (seed 1)": ("bilstm_attn", {"w_vel": 1.0, "tempo": (0.8, 0.9, 1.1, 1.2)},
                                                                "seed 1"),
    "ours + velocity 1 + tempo 0.9 / 1.1 + 2 seeds": ("bilstm_attn", {"w_vel": 1.0, "tempo": (0.9, 1.1)}, "seeds"),
    "lstm + velocity 1 + tempo 0.9 / 1.1": ("lstm", {"w_vel": 1.0, "tempo": (0.9, 1.1)}, None),
    "ours + velocity 1 + idle channels left out per take": ("bilstm_attn", {"w_vel": 1.0}, "idle"),
    "ours + velocity 1 + idle channels left out per take (seed 1)": ("bilstm_attn", {"w_vel": 1.0}, "idle, seed 1"),
    "ours + velocity 1 + smoothed (gaussian 1 frame)": ("bilstm_attn", {"w_vel": 1.0}, "smooth 1"),
    "ours + velocity 1 + smoothed (gaussian 2 frames)": ("bilstm_attn", {"w_vel": 1.0}, "smooth 2"),
    "ours + velocity 1 + 2 seeds + smoothed (gaussian 2 frames)": ("bilstm_attn", {"w_vel": 1.0}, "seeds, smooth 2"),
    "ours + velocity 1 + take spread 0.5": ("bilstm_attn", {"w_vel": 1.0}, "take spread 0.5"),
    "ours + velocity 1 + take spread 0.7": ("bilstm_attn", {"w_vel": 1.0}, "take spread 0.7"),
    "ours + velocity 1 + take spread 0.85": ("bilstm_attn", {"w_vel": 1.0}, "take spread 0.85"),
    "ours + velocity 1 + take spread 1.0": ("bilstm_attn", {"w_vel": 1.0}, "take spread 1.0"),
    "ours + velocity 1 + 2 seeds + take spread 0.7": ("bilstm_attn", {"w_vel": 1.0}, "seeds, take spread 0.7"),
    "ours + velocity 1 + 2 seeds + take spread 0.85": ("bilstm_attn", {"w_vel": 1.0}, "seeds, take spread 0.85"),
    "lstm + velocity 1 + take spread 0.7": ("lstm", {"w_vel": 1.0}, "take spread 0.7"),
    "ours-64 + velocity 1": ("bilstm_attn", {"w_vel": 1.0, "hidden": 64}, None),
}


def pool(shards: Path):
    """The non-test takes of the bench's subset, in take order."""
    from dataset.shards.loader import load_takes, read_manifest

    manifest = read_manifest(shards)
    test = set(manifest["splits"]["ST1"].get("test") or []) if "splits" in manifest else set()
    takes = [t for t in load_takes(shards, subsets=["ST1"]) if t.take not in test and t.take.split("/")[-1] not in test]
    return takes, sorted(test)


def mouth(shards: Path):
    """The lower-face mask of the bench subset's rig: the motion medians are over its moving channels."""
    import numpy as np

    from capture.rigs import Rig
    from dataset.shards.loader import read_manifest

    manifest = read_manifest(shards)
    return np.array(Rig.from_dict(manifest["rigs"][manifest["subsets"]["ST1"]["rig"]], "shards manifest").recorded("lower"), bool)


def channel_names(shards: Path) -> list[str]:
    """The bench subset's rig channels, in order."""
    from dataset.shards.loader import read_manifest

    manifest = read_manifest(shards)
    return list(manifest["rigs"][manifest["subsets"]["ST1"]["rig"]]["channels"])


def out_of_fold(kind: str, weights: dict, takes: list, folds: list[list[str]], epochs: int,
                start: Path | None = None) -> tuple[dict, dict]:
    """crossval.cross_validate of one network and loss (every fold's network starting from the pretrained checkpoint
    `start` when given): the folds' scores and every take's out-of-fold prediction."""
    from training.crossval import cross_validate
    from training.trainer import TrainConfig

    cfg = TrainConfig(**{**DEMO, "model": kind, "epochs": epochs, "patience": epochs, **weights})
    preds: dict = {}
    return cross_validate(cfg, takes, folds, keep=preds, start=start), preds


def mean_of(got: list[dict]) -> dict:
    """Per take, the mean of several networks' out-of-fold predictions."""
    return {t: sum(g[t] for g in got) / len(got) for t in got[0]}


def members(kind: str, post: str | None) -> list[tuple[str, int]]:
    """The (kind, seed) networks whose out-of-fold predictions a variant averages."""
    post = (post or "").removeprefix("idle").strip(" ,").split(",")[0] or None
    return {"seeds": [(kind, 0), (kind, 1)], "lstm": [(kind, 0), ("lstm", 0)], "seed 1": [(kind, 1)]}.get(post, [(kind, 0)])


IDLE_STD = 0.005  # "idle": a channel whose std over a training take is at most this carries no loss in that take


def idle_masked(takes: list) -> list:
    """The takes with each channel the animator left still in a take (std over its valid frames <= IDLE_STD) out of
    that take's mask: the network is not taught that a control the animator did not use there stays at rest. Only
    training reads these masks; scores are on the takes as recorded."""
    from dataclasses import replace

    return [replace(t, mask=t.mask & (t.targets[t.valid].std(axis=0) / 100.0 > IDLE_STD)[None, :]) for t in takes]


def smoothed(preds: dict, post: str | None) -> dict:
    """With a post step "smooth S" (last of the variant's comma-separated steps), every take's prediction through a
    Gaussian of S frames' std along time (edges repeated); else the predictions."""
    from scipy.ndimage import gaussian_filter1d

    last = (post or "").split(",")[-1].strip()
    if not last.startswith("smooth "):
        return preds
    sigma = float(last.split()[1])
    return {t: gaussian_filter1d(p.astype("float64"), sigma, axis=0, mode="nearest").astype(p.dtype) for t, p in preds.items()}


def spread_gains(preds, truths, masks, mean):
    """Per channel, truth std over prediction std around the mean pose, in [1, MAX_GAIN]: the face moves as much."""
    import numpy as np

    from training.gain import MAX_GAIN, spread

    p, t, m = (np.concatenate(a).astype(np.float64) for a in (preds, truths, masks))
    sd = [spread(x, m) for x in (p, t)]
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(sd[0] > 1e-6, sd[1] / np.maximum(sd[0], 1e-12), 1.0)
    return np.clip(g, 1.0, MAX_GAIN)


def respread(preds: dict, takes: list, folds: list[list[str]], post: str | None) -> dict:
    """With a post step "take spread T" (last of the variant's steps), each held-out take's prediction through the
    training setting `motion: T` (training/gain.py: its motion around its own mean restored to T times the spread
    of its fold's training takes), as the tune stage's folds and the evaluate stage apply it; else the predictions."""
    import numpy as np

    from training.gain import restore_spread
    from training.trainer import truth_spread

    last = (post or "").split(",")[-1].strip()
    if not last.startswith("take spread "):
        return preds
    target, out = float(last.split()[-1]), {}
    for fold in folds:
        spread = truth_spread([t for t in takes if t.take not in fold]).astype(np.float64)
        out.update({t: restore_spread(np.clip(preds[t], 0, 1), spread, target) for t in fold})
    return out


def regained(preds: dict, takes: list, folds: list[list[str]], rule: str) -> dict:
    """Each fold's predictions through an output gain fitted on the other folds' out-of-fold predictions."""
    import numpy as np

    from training.gain import apply_gains, fit_gains
    from training.trainer import mean_pose

    by = {t.take: t for t in takes}
    out = {}
    for fold in folds:
        others = [by[t] for f in folds if f is not fold for t in f]
        mean = mean_pose([t for t in takes if t.take not in fold])
        args = ([np.clip(preds[t.take][t.valid], 0, 1) for t in others], [t.targets[t.valid] / 100.0 for t in others],
                [t.mask[t.valid] for t in others], mean)
        gains = fit_gains(*args) if rule == "slope" else spread_gains(*args)
        out.update({t: apply_gains(preds[t], mean, gains) for t in fold})
    return out


def score(preds: dict, takes: list, folds: list[list[str]], lower) -> dict:
    """Gain below each fold's training mean pose and motion medians (per held-out take, then over takes)."""
    import numpy as np

    from training import crossval
    from training.trainer import rmse

    by = {t.take: t for t in takes}
    ratios = []
    for fold in folds:
        held = [by[t] for t in fold]
        ratios.append(rmse([preds[t] for t in fold], held) / crossval.mean_pose_rmse([t for t in takes if t.take not in fold], held))
    held_all = [by[t] for f in folds for t in f]
    return {"gain": round(float(1 - np.mean(ratios)), 4), "fold_gains": [round(1 - r, 4) for r in ratios],
            **crossval.take_medians([crossval.motion_of([preds[t.take]], [t], lower) for t in held_all])}


def commit() -> str:
    """The checkout's commit (with '+' when its tracked files differ from it), or '' outside git."""
    import subprocess

    try:
        head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "diff", "--quiet", "HEAD", "--", "."], timeout=30).returncode
    except (OSError, subprocess.SubprocessError):
        return ""
    return head + ("+" if head and dirty else "")


def command(prefix: str, args: argparse.Namespace) -> str:
    """The command line that reproduces a run (its non-default options)."""
    return (prefix + (f" --folds {args.folds}" if args.folds != 4 else "") + (f" --epochs {args.epochs}" if args.epochs != 10 else "")
            + (f" --variants '{args.variants}'" if args.variants else "") + (f" --without {args.without}" if getattr(args, "without", None) else ""))


def merged(path: Path, setup: dict, rows: dict, cmd: str, known: dict) -> dict:
    """The results file's content after a run: each row names the command and commit that measured it; the rows of
    variants not run this time stay when the earlier file was measured on the same folds and epochs and the variant is
    still `known`."""
    measured_at = commit()
    rows = {name: {**row, "command": cmd, "commit": measured_at} for name, row in rows.items()}
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        old = {}
    same = isinstance(old, dict) and all(old.get(k) == v for k, v in setup.items()) and isinstance(old.get("variants"), dict)
    kept = {name: row for name, row in old["variants"].items() if name not in rows and name in known} if same else {}
    every = {**kept, **rows}
    return {**setup, "variants": {name: every[name] for name in known if name in every}}  # in the bench's order


CHANNELS_OF = "ours + velocity 1"  # the variant (the demo profile's network and loss) whose channels are listed


def channel_rows(preds: dict, takes: list, lower, names: list[str]) -> dict:
    """Per held-out take, each moving mouth channel's truth std, r, std ratio and p99 ratio (what sets the median)."""
    from training import motion
    from training.tables import MOTION_STD

    out = {}
    for t in takes:
        rows = {}
        for j, name in enumerate(names):
            sd = motion.truth_std([t], j)
            if lower[j] and sd > MOTION_STD:
                rows[name] = motion.rounded({"truth_std": sd, **motion.channel_stats([preds[t.take]], [t], j)})
        out[t.take] = rows
    return out


LAGS = range(-6, 7)  # frames the prediction is shifted by against the truth (positive: the prediction later)


def lag_profile(preds: dict, takes: list, lower) -> dict:
    """Per held-out take, the median r over its moving mouth channels with the prediction shifted by each of LAGS
    frames: where it peaks tells whether the curves and the audio are in step."""
    import numpy as np

    from training import motion
    from training.tables import MOTION_STD

    out = {}
    for t in takes:
        y, p, v = t.targets / 100.0, preds[t.take], t.valid
        chans = [j for j in range(y.shape[1]) if lower[j] and motion.truth_std([t], j) > MOTION_STD]
        row = {}
        for lag in LAGS:
            a, b = (p[lag:], y[: len(y) - lag]) if lag >= 0 else (p[:lag], y[-lag:])
            ok = v[lag:] & v[: len(v) - lag] if lag >= 0 else v[:lag] & v[-lag:]
            row[str(lag)] = round(float(np.median([np.corrcoef(a[ok, j], b[ok, j])[0, 1] for j in chans])), 3) if chans else None
        out[t.take] = row
    return out


def plot(rows: dict, path: Path) -> None:
    """Gain below the mean pose against the median std ratio, one numbered point per variant, named in the legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dag.escape import plot_text

    fig, ax = plt.subplots(figsize=(12, max(4.6, 0.16 * len(rows) + 1.0)))  # tall enough for the legend's lines
    for i, (name, r) in enumerate(rows.items(), 1):
        ax.scatter(r["std_ratio"], 100 * r["gain"], color="tab:blue" if r["model"] == "bilstm_attn" else "tab:orange",
                   label=plot_text(f"{i}: {name} (r {r['r']:.2f})"))
        ax.annotate(str(i), (r["std_ratio"], 100 * r["gain"]), fontsize=8, xytext=(4, 3), textcoords="offset points")
    ax.set_xlabel("median std ratio over moving mouth channels (1: moves as much as the actor)")
    ax.set_ylabel("cross-validated gain below the mean pose (%)")
    ax.set_title("FACEGOOD folds of non-test takes: RMSE against motion")
    ax.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=7, frameon=False)
    fig.savefig(path, dpi=110, bbox_inches="tight")


def fold_cli(doc: str, variants: dict, without: bool = False) -> tuple[argparse.Namespace, list[str]]:
    """The fold benches' options (--folds, --epochs, --dir, --variants, and --without where the bench takes it) and
    the variants chosen; exits in one line when the FACEGOOD takes are missing or a variant is unknown."""
    import tune as bench_tune

    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--folds", type=int, default=4)
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--dir", help="workspace parent (default: a temporary folder)")
    ap.add_argument("--variants", help=f"comma-separated subset of: {', '.join(variants)}")
    if without:
        ap.add_argument("--without", help="comma-separated take ids left out of the folds (e.g. ST1/take1, 2_01: the "
                        "demo's test take); results go to a file named for them")
    args = ap.parse_args()
    if not (bench_tune.FG / "bs_name.npy").is_file():
        raise SystemExit(f"{bench_tune.FG}: the FACEGOOD takes are not there")
    chosen = [v.strip() for v in args.variants.split(",")] if args.variants else list(variants)
    unknown = [v for v in chosen if v not in variants]
    if unknown:
        raise SystemExit(f"--variants: unknown {unknown[0]!r} (one of: {', '.join(variants)})")
    return args, chosen


def main() -> int:
    args, chosen = fold_cli(__doc__, VARIANTS, without=True)
    import tune as bench_tune

    from training.folds import take_folds
    from training.tables import MOTION_STD

    ws = Path(args.dir or tempfile.mkdtemp(prefix="a2f-motion-")) / "ws"
    bench_tune.workspace(ws)
    bench_tune.a2f(ws, "run", "shard", "-j", "2")
    takes, test = pool(ws / "shards")
    left_out = [t.strip() for t in args.without.split(",")] if args.without else []
    takes = [t for t in takes if t.take not in left_out]
    lower = mouth(ws / "shards")
    folds = take_folds([t.take for t in takes], args.folds)
    rows, trained = {}, {}
    for name in chosen:
        t0 = time.monotonic()
        kind, weights, post = VARIANTS[name]
        got = []
        fed = idle_masked(takes) if (post or "").startswith("idle") else takes
        for member, seed in members(kind, post):
            key = (member, seed, tuple(sorted(weights.items())), fed is takes)
            if key not in trained:  # a post-hoc variant reuses its networks' out-of-fold predictions
                trained[key] = out_of_fold(member, {**weights, "seed": seed}, fed, folds, args.epochs)[1]
            got.append(trained[key])
        preds = mean_of(got)
        preds = regained(preds, takes, folds, post) if post in ("slope", "spread") else respread(smoothed(preds, post), takes, folds, post)
        rows[name] = {"model": kind, **weights, **({"post": post} if post else {}), **score(preds, takes, folds, lower),
                      "seconds": round(time.monotonic() - t0)}
        if name == CHANNELS_OF:
            rows[name]["channels"] = channel_rows(preds, takes, lower, channel_names(ws / "shards"))
            rows[name]["r_by_lag"] = lag_profile(preds, takes, lower)
        r = rows[name]
        print(f"{name:>34}: {100 * r['gain']:5.1f} % below the mean pose, std ratio {r['std_ratio']:.2f}, "
              f"r {r['r']:.2f}, p99 ratio {r['p99_ratio']:.2f} ({r['seconds']} s)", flush=True)
    out = REPO / "bench" / "results"
    stem = "motion" + "".join(f"_without_{t.replace('/', '_')}" for t in left_out)
    setup = {"folds": folds, "test_takes": test, "left_out": left_out, "epochs": args.epochs, "moving_std": MOTION_STD}
    if not left_out:
        del setup["left_out"]
    result = merged(out / f"{stem}.json", setup, rows, command("python bench/motion.py", args), VARIANTS)
    (out / f"{stem}.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    plot(result["variants"], out / f"{stem}.png")
    print(f"wrote bench/results/{stem}.json and {stem}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
