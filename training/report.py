"""What people look at: the Markdown tables, the plots and the preview video of an evaluation."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dag.escape import file_part, md, plain_figure, plot_text, video_text
from dataset.shards.loader import TakeArrays

from .tables import MOTION_STD, PAPER_TABLE1, SETS, label, leads, row_order

PLOTTED_MOUTH = 3  # the most active mouth channels shown per held-out take
PLOTTED_SECONDS = 20.0  # of each held-out take, so that single syllables can be seen
PINNED = "\\*"  # after a take's name in the splits list: an escaped '*', never the start of emphasis


def _keys(models: dict) -> list[str]:
    return row_order(models)


def _cols(models: dict) -> list[str]:
    sets = {c for r in models.values() for c in r if c != "mean"}
    return ["mean"] + [s for s in SETS if s in sets] + sorted(sets - set(SETS))


def table(models: dict) -> list[str]:
    """Rows are models, columns Mean then the sets; best per column in bold."""
    cols, keys = _cols(models), _keys(models)
    best = {c: min((models[k][c] for k in keys if c in models[k]), default=None) for c in cols}
    lines = ["| Algorithm | " + " | ".join("Mean" if c == "mean" else md(c) for c in cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for k in keys:
        cells = []
        for c in cols:
            v = models[k].get(c)
            cells.append("-" if v is None else (f"**{v:.4f}**" if v == best[c] else f"{v:.4f}"))
        lines.append(f"| {md(label(k))} | " + " | ".join(cells) + " |")
    return lines


def _gain_lines(models: dict) -> list[str]:
    if "mean_pose" not in models:
        return []
    base = models["mean_pose"]["mean"]
    return ["", "Below the mean pose: " + ", ".join(f"{md(label(k))} {100 * (1 - r['mean'] / base):+.1f} %"
                                                   for k, r in sorted(models.items()) if k != "mean_pose") + "."]


def lead_lines(models: dict) -> list[str]:
    """Per set, ours against the best baseline on the held-out takes: which wins, and by how much."""
    rows = leads(models)
    if not rows:
        return []
    lines = ["", "| Set | ours | best baseline | who leads |", "|---|---|---|---|"]
    for r in rows:
        who = (f"ours, by {r['lead_pct']:.1f} %" if r["ours_wins"] else f"{md(label(r['rival']))}, by {r['lead_pct']:.1f} %")
        lines.append(f"| {'Mean' if r['set'] == 'mean' else md(r['set'])} | {md(label(r['ours']))} {r['ours_rmse']:.4f} | "
                     f"{md(label(r['rival']))} {r['rival_rmse']:.4f} | {who} |")
    return lines


def _num(v: float | None) -> str:
    return "-" if v is None else f"{v:.4f}"


def motion_lines(report: dict, models: dict) -> list[str]:
    """Per set of a table, each model's median r, std ratio and p99 ratio over the mouth channels that move (motion_summary)."""
    summary = report.get("motion_summary") or {}
    rows = [(s, k) for s in _cols(models)[1:] for k in _keys(models) if s in summary.get(k, {})]
    if not rows:
        return []
    lines = [f"### Does the face move? (medians over the mouth channels, the rig's lower face, with truth std > {MOTION_STD:g})", "",
             "| Algorithm | Set | Median r | Std ratio | P99 ratio | Channels |", "|---" * 6 + "|"]
    for s, k in rows:
        m = summary[k][s]
        lines.append(f"| {md(label(k))} | {md(s)} | {_num(m.get('r'))} | {_num(m.get('std_ratio'))} | "
                     f"{_num(m.get('p99_ratio'))} | {m.get('channels', '-')} |")
    return lines + ["", "A face that does not move scores r 0 and std ratio 0; the truth's own motion scores 1 and 1.", ""]


def _best_motion(report: dict, keys: list[str], subset: str) -> tuple[str, dict] | None:
    """The real-speech model with the best mean RMSE among `keys`, and its motion statistics on `subset`."""
    real = report.get("real") or {}
    scored = [k for k in keys if "mean" in real.get(k, {}) and subset in (report.get("motion") or {}).get(k, {})]
    if not scored:
        return None
    best = min(scored, key=lambda k: real[k]["mean"])
    return best, report["motion"][best][subset]


def per_channel_lines(report: dict, subset: str) -> list[str]:
    """Per-channel RMSE of the channels that move on a set's test takes, one column per model, then r and std ratio
    of the model with the best mean RMSE."""
    keys = [k for k in _keys(report["per_channel"]) if subset in report["per_channel"][k]]
    if not keys:
        return []
    chans = list(report["per_channel"][keys[0]][subset])
    best = _best_motion(report, keys, subset)
    extra = [f"r, {md(label(best[0]))}", f"std ratio, {md(label(best[0]))}"] if best else []
    lines = [f"### {md(subset)}: channels that move on the test takes", "",
             "| Channel | " + " | ".join([md(label(k)) for k in keys] + extra) + " |", "|---" * (len(keys) + len(extra) + 1) + "|"]
    for ch in chans:
        row = [report["per_channel"][k][subset].get(ch) for k in keys]
        lo = min(v for v in row if v is not None)
        cells = [("-" if v is None else f"**{v:.4f}**" if v == lo else f"{v:.4f}") for v in row]
        if best:
            cells += [_num(best[1].get(ch, {}).get("r")), _num(best[1].get(ch, {}).get("std_ratio"))]
        lines.append(f"| {md(ch)} | " + " | ".join(cells) + " |")
    return lines + [""]


def _gain(cv: dict | None) -> str:
    if not cv:
        return "-"
    return (f"{100 * cv['gain_mean']:.1f} % ± {100 * cv['ratio_std']:.1f} "
            f"({100 * cv['gain_min']:.1f} to {100 * cv['gain_max']:.1f}, {cv['folds']} folds)")


def _motion(cv: dict | None) -> str:
    """The out-of-fold predictions' median r and std ratio over the moving channels."""
    if not cv or cv.get("cv_r") is None:
        return "-"
    return f"{_num(cv['cv_r'])}, {_num(cv.get('cv_std_ratio'))}"


def estimate_lines(estimates: dict) -> list[str]:
    """The tune stage's cross-validated gains below the mean pose per actor, with what they rest on."""
    if not estimates:
        return []
    lines = ["## Cross-validated estimates (tune stage: folds of each actor's non-test takes, never a test take)", "",
             "| Actor | Network | Chosen settings | Their r, std ratio | Profile's settings | Trials (pruned) | Takes | Minutes |",
             "|---|---|---|---|---|---|---|---|"]
    notes = []
    for actor, e in sorted(estimates.items()):
        lines.append(f"| {md(actor)} | {md(e['model'])} | {_gain(e['cv'])} | {_motion(e['cv'])} | {_gain(e['default_cv'])} | "
                     f"{e['trials']} ({e['pruned']}) | {e['takes']} | {e['minutes']:.1f} |")
        notes += [f"- {md(actor)}: {md(w)}" for w in e["warnings"]]
        if e.get("pretrained"):
            notes.append(f"- {md(actor)}: every fold's network started from the pretrained {md(e['pretrained'])} "
                         "(the pretrain stage), as the actor's trained network of that kind and size did")
        if e["fixed_by_actor"]:
            notes.append(f"- {md(actor)}: set by train.actors.{md(actor)}, not searched: {md(', '.join(sorted(e['fixed_by_actor'])))}")
    return lines + [""] + notes + ["", "The chosen settings' figure is the best of the trials, so it leans optimistic; "
                                   "the test-take tables above are the held-out check. Their r and std ratio are "
                                   f"medians over the mouth channels with truth std > {MOTION_STD:g} of each held-out take's "
                                   "out-of-fold predictions, then the median over those takes.", ""]


def markdown(report: dict) -> str:
    """reports/rmse.md: the simulated Table 1, the real-speech table, per-channel figures, never-trained sets, the paper's."""
    lines = ["# Held-out RMSE (0-1 scale)", ""]
    if report["models"]:
        lines += ["## Simulated sessions (Table 1's shape)", ""] + table(report["models"]) + _gain_lines(report["models"])
        lines += lead_lines(report["models"])
        lines += ["", "F sets record the lower face, M sets the whole face; each set is scored on its recorded channels; "
                  "sets without test takes are left out.", ""] + motion_lines(report, report["models"])
    if report.get("real"):
        lines += ["## Real speech (held-out takes, all of each rig's channels)", ""] + table(report["real"])
        lines += _gain_lines(report["real"]) + lead_lines(report["real"]) + [""] + motion_lines(report, report["real"])
        for subset in sorted({s for r in report["real"].values() for s in r if s != "mean"}):
            lines += per_channel_lines(report, subset)
    lines += estimate_lines(report.get("estimates") or {})
    for subset, scores in (report.get("external") or {}).items():
        lines += ["", f"## {md(subset)}: takes never trained on (e.g. a real capture), lower-face channels shared with each model's rig", "",
                  "| Model | RMSE |", "|---|---|"]
        lines += [f"| {md(k)} | {v:.4f} |" for k, v in sorted(scores.items(), key=lambda kv: kv[1])]
    lines += ["", "## Splits (by take; pinned with add-take --split, otherwise drawn once and recorded in the shards' manifest)", ""]
    for subset, roles in sorted((report.get("splits") or {}).items()):
        parts = [f"{role} {', '.join(md(t.split('/', 1)[1]) + (PINNED if t in report.get('pinned', []) else '') for t in roles[role])}"
                 for role in ("train", "validation", "test") if role in roles]
        lines.append(f"- {md(subset)}: " + "; ".join(parts))
    lines += ["", f"{PINNED} pinned", "", "## The paper's Table 1 (their data; for reference, not comparable)", "",
              "| Algorithm | Mean | F1 | F2 | F3 | F4 | M1 | M2 |", "|---|---|---|---|---|---|---|---|"]
    for k, row in PAPER_TABLE1.items():
        name = "LSTM" if k == "lstm" else label(k)
        lines.append(f"| {name} | " + " | ".join(f"{row[c]:.4f}" for c in ("mean", *SETS)) + " |")
    return "\n".join(lines) + "\n"


def _bars(res: dict, path: Path, title: str) -> Path:
    import matplotlib.pyplot as plt

    keys, sets = _keys(res), _cols(res)[1:]
    cols = sets + (["mean"] if len(sets) > 1 else [])  # one set: its mean is itself
    fig, ax = plt.subplots(figsize=(9, 4))
    width = 0.8 / max(len(keys), 1)
    for i, k in enumerate(keys):
        xs = [j + i * width for j, c in enumerate(cols) if c in res[k]]
        ax.bar(xs, [res[k][c] for c in cols if c in res[k]], width, label=plot_text(label(k)))
    ax.set_xticks([j + 0.4 - width / 2 for j in range(len(cols))], ["Mean" if c == "mean" else plot_text(c) for c in cols])
    ax.set_ylabel("RMSE (0-1)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    plain_figure(fig)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def mouth_channels(take: TakeArrays, rig, n: int = PLOTTED_MOUTH) -> list[int]:
    """The `n` lower-face channels of a take that move most (truth std), most active first."""
    std = np.where(take.mask.any(axis=0) & (np.array(rig.regions) == "lower"), (take.targets[take.valid] / 100).std(axis=0), -1)
    return [int(j) for j in np.argsort(-std, kind="stable")[:n] if std[j] > 0]


def _curves(subset: str, info: dict, path: Path) -> Path:
    import matplotlib.pyplot as plt

    take: TakeArrays = info["take"]
    chans = mouth_channels(take, info["rig"]) or [0]
    fig, axes = plt.subplots(len(chans), 1, figsize=(10, 2.4 * len(chans) + 0.8), sharex=True, squeeze=False)
    n = min(len(take.valid), int(PLOTTED_SECONDS * 30))
    t = np.arange(n) / 30
    for ax, j in zip(axes[:, 0], chans):
        ax.set_ylabel(plot_text(info["rig"].channels[j]), fontsize=8)
        ax.plot(t, take.targets[:n, j] / 100, color="black", lw=1.5, label="truth")
        for k, p in info["preds"].items():
            ax.plot(t, p[:n, j], lw=0.9, label=plot_text(label(k)))
    axes[0, 0].legend(fontsize=7, ncol=5)
    axes[0, 0].set_title(f"{plot_text(take.take)} (held out, first {t[-1] + 1 / 30:.0f} s): truth and each model, "
                         f"the {len(chans)} most active mouth channels")
    axes[-1, 0].set_xlabel("s")
    plain_figure(fig)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _loss_curves(models: Path, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    from . import checkpoint as ckpt

    written = []
    (out / "curves").mkdir(exist_ok=True)
    for best in sorted(models.glob("*/*/best.pt")):
        hist = ckpt.load(best)["history"]
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot(range(1, len(hist["train"]) + 1), hist["train"], label="train loss")
        ax2 = ax.twinx()
        ax2.plot(range(1, len(hist["val"]) + 1), hist["val"], color="C1", label="validation RMSE")
        ax.set_xlabel("epoch")
        ax.set_title(plot_text(f"{best.parent.parent.name}/{best.parent.name}"))
        fig.legend(fontsize=8)
        plain_figure(fig)
        fig.tight_layout()
        path = out / "curves" / f"{best.parent.parent.name}_{best.parent.name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written


def plots(report: dict, kept: dict, models: Path, out: Path) -> list[Path]:
    """rmse.png (and rmse_real.png), per-set curve plots of one held-out take, and loss curves per trained network."""
    import matplotlib

    matplotlib.use("Agg")
    written = []
    if report["models"]:
        written.append(_bars(report["models"], out / "rmse.png", "Held-out RMSE per set (simulated sessions)"))
    if report.get("real"):
        written.append(_bars(report["real"], out / "rmse_real.png", "Held-out RMSE per set (real speech)"))
    for subset, info in kept.items():
        written.append(_curves(subset, info, out / f"curves_{file_part(subset)}.png"))
    return written + _loss_curves(models, out)


def preview(kept: dict, report: dict, aligned: Path, out: Path, seconds: float = 20.0) -> Path | None:
    """A held-out take of a Faceshift-rig set rendered twice, truth beside the best model, with its audio muxed."""
    import tempfile

    import cv2
    import imageio_ffmpeg

    from capture.sim.render import render_rgb
    from dataset.audio import read_mono, write_pcm16

    tables = {**report.get("real", {}), **report["models"]}
    order = [s for s in ("M1", "M2", "F1", "F2", "F3", "F4") if s in kept] + sorted(s for s in kept if s not in SETS)
    subset = next((s for s in order if kept[s]["rig"].name == "faceshift51"), None)  # the renderer draws Faceshift's 51
    if subset is None:
        return None
    info = kept[subset]
    best = min((k for k in info["preds"] if subset in tables.get(k, {})), key=lambda k: tables[k][subset])
    take: TakeArrays = info["take"]
    n = min(len(take.valid), int(seconds * 30))
    audio, rate = read_mono(aligned / take.take / "audio.wav")
    path = out / "preview.mp4"
    head = np.zeros(6, np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        wav = Path(tmp) / "a.wav"
        write_pcm16(wav, audio[: n * 1470], rate)
        writer = imageio_ffmpeg.write_frames(str(path), (640, 240), fps=30, audio_path=str(wav), audio_codec="aac",
                                             macro_block_size=8, quality=7)
        writer.send(None)
        for k in range(n):
            truth = render_rgb(take.targets[k], head)
            pred = render_rgb(info["preds"][best][k] * 100, head)
            cv2.putText(truth, "truth", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
            cv2.putText(pred, video_text(label(best)), (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
            writer.send(np.ascontiguousarray(np.concatenate([truth, pred], axis=1)[:, :, ::-1]))
        writer.close()
    return path
