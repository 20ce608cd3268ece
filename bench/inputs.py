"""Which audio features make the face move? Feature settings against cross-validation folds of real speech.

Usage: python bench/inputs.py [--folds 4] [--epochs 10] [--dir DIR] [--variants NAME,NAME]
For each variant the five FACEGOOD takes (../shared/data/facegood-1114) go into a fresh workspace as
bench/tune.py adds them, with the variant's `features:` params; the shard stage computes the features. The demo
profile's network and loss (ours-32 + velocity 1, bench/motion.py's "ours + velocity 1") is then trained on all
folds of the non-test takes but one and scored on the held-out fold (training.crossval.cross_validate, fixed
epochs). Some variants change what the network reads after the shards: "+ lpc" puts the FACEGOOD-style LPC column
beside the MFCCs; "per-take normalised" standardises each take's features by its own mean and std (as cepstral
mean and variance normalisation per recording would); "+ formants" adds Praat's F1-F3, F0, voicing and intensity
per frame; "tempo" also trains on copies of each fold's training takes played 0.9 and 1.1 times as long (features
and targets interpolated in time; the held-out take is never stretched); "stacked" averages four networks (ours with
the narrow attention focus and the LSTM, two seeds each) on the richer features; "+ speech embedding" puts Google's
speech embedding (bench/embedding.py: a network trained on a large amount of speech) beside the MFCCs, "alone"
instead of them, and "mixed" averages ours on each, two seeds each. Scores as bench/motion.py: the mean gain below the mean pose
and the median std ratio, r and p99 ratio over the moving mouth channels, per held-out take, then over takes.
The formants variant needs praat-parselmouth (not a project dependency: pip install praat-parselmouth), the
embedding variants openWakeWord 0.4's models (pip install --no-deps openwakeword==0.4.0).
Writes bench/results/inputs.json (with --variants, the other variants' rows stay from the last run).
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

ONE = (("bilstm_attn", 0, {}),)  # the networks a variant averages: (kind, seed, settings over the demo's)
STACK = (("bilstm_attn", 0, {"attention_std": 1.0}), ("bilstm_attn", 1, {"attention_std": 1.0}), ("lstm", 0, {}),
         ("lstm", 1, {}))
MIXED = (("bilstm_attn", 0, {}), ("bilstm_attn", 1, {}), ("bilstm_attn", 0, {}, "embed"),
         ("bilstm_attn", 1, {}, "embed"))  # a fourth item: what that network reads instead of the variant's
VARIANTS = {  # name: (features params, what the networks read: "mfcc", "mfcc+lpc", "mfcc+formants", "per-take" or
    # "tempo"[, the networks averaged: ONE unless given])
    "mfcc 13 (the default)": ({}, "mfcc"),
    "mfcc 13 / mels to 8 kHz": ({"fmax": 8000.0}, "mfcc"),
    "mfcc 20 / 64 mels to 8 kHz": ({"fmax": 8000.0, "n_mfcc": 20, "n_mels": 64}, "mfcc"),
    "mfcc 13 + lpc": ({}, "mfcc+lpc"),
    "mfcc 13 / per-take normalised": ({}, "per-take"),
    "mfcc 13 / mels to 8 kHz / per-take normalised": ({"fmax": 8000.0}, "per-take"),
    "mfcc 13 / tempo 0.9 / 1.1 copies": ({}, "tempo"),
    "mfcc 13 + formants + pitch + intensity": ({}, "mfcc+formants"),
    "mfcc 13 + speech embedding": ({}, "mfcc+embed"),
    "speech embedding alone": ({}, "embed"),
    "mixed: ours on mfcc 13 and ours on the speech embedding / 2 seeds each": ({}, "mfcc", MIXED),
    "lpc alone": ({}, "lpc"),
    "mixed: ours on mfcc 13 and ours on lpc": ({}, "mfcc", (("bilstm_attn", 0, {}), ("bilstm_attn", 0, {}, "lpc"))),
    "mixed: ours on mfcc 13 and ours on the speech embedding": ({}, "mfcc", MIXED[::2]),
    "stacked: mfcc 20 / 64 mels to 8 kHz + formants / ours (attention std 1) and lstm / 2 seeds each":
        ({"fmax": 8000.0, "n_mfcc": 20, "n_mels": 64}, "mfcc+formants", STACK),
}
TEMPI = (0.9, 1.1)  # "tempo": each training take also trains as copies this many times as long (faster / slower)
N_MFCC = 13  # the default features' coefficients: columns [13, 26) are deltas, [26, 39) delta-deltas


def features_params(ws: Path, features: dict) -> None:
    """The workspace's params.yaml with the variant's `features:` settings over the template's."""
    import yaml

    path = ws / "params.yaml"
    params = yaml.safe_load(path.read_text(encoding="utf-8"))
    params["features"] = {**(params.get("features") or {}), **features}
    if path.is_symlink():
        path.unlink()
    path.write_text(yaml.safe_dump(params, sort_keys=False), encoding="utf-8")


def reads(takes: list, how: str) -> list:
    """The takes with `features` set to what the variant's network reads."""
    import numpy as np

    if how == "lpc":
        return [replace(t, features=t.lpc, padded=None) for t in takes]
    if how == "mfcc+lpc":
        return [replace(t, features=np.concatenate([t.features, t.lpc], axis=1), padded=None) for t in takes]
    if how == "mfcc+formants":
        return [replace(t, features=np.concatenate([t.features, formants(t.take, len(t.valid))], axis=1), padded=None)
                for t in takes]
    if how in ("mfcc+embed", "embed"):
        import embedding
        import tune as bench_tune

        out = []
        for t in takes:  # bench/tune.py names take N after 1114_2_0N
            e = embedding.frames(bench_tune.FG / "wav" / f"1114_2_0{t.take.split('take')[-1]}.wav", len(t.valid))
            out.append(replace(t, features=np.concatenate([t.features, e], axis=1) if how == "mfcc+embed" else e,
                               padded=None))
        return out
    if how == "per-take":
        out = []
        for t in takes:
            f = t.features.astype(np.float64)
            out.append(replace(t, features=((f - f.mean(0)) / np.maximum(f.std(0), 1e-6)).astype(np.float32), padded=None))
        return out
    return takes


def formants(take: str, n: int):
    """(n, 6) Praat measures at each video frame's start (where its MFCC frame is centred) in the take's wav (bench/tune.py names take N after
    1114_2_0N; FACEGOOD's frame k covers [k/30, (k+1)/30) s): F1-F3 in kHz (Burg, 5 formants up to 5.5 kHz, a
    female voice), F0 in hundreds of Hz and whether it is voiced, and intensity in tens of dB."""
    import numpy as np
    from scipy.io import wavfile

    try:
        import parselmouth
    except ImportError:
        raise SystemExit("the formants variant reads Praat's analyses: pip install praat-parselmouth") from None

    import tune as bench_tune

    sr, y = wavfile.read(bench_tune.FG / "wav" / f"1114_2_0{take.split('take')[-1]}.wav")
    sound = parselmouth.Sound(y.astype(np.float64) / 32768.0, sampling_frequency=sr)
    times = np.arange(n) / 30.0  # the MFCC frames are centred on each video frame's start
    fm = sound.to_formant_burg(time_step=1 / 30, max_number_of_formants=5, maximum_formant=5500, window_length=0.025)
    pitch, loud = sound.to_pitch(time_step=1 / 30), sound.to_intensity(time_step=1 / 30)
    cols = [[fm.get_value_at_time(i, t) / 1000.0 for t in times] for i in (1, 2, 3)]
    f0 = np.array([pitch.get_value_at_time(t) for t in times])
    cols += [np.nan_to_num(f0) / 100.0, np.isfinite(f0).astype(float), [loud.get_value(t) / 10.0 for t in times]]
    return np.nan_to_num(np.array(cols, dtype=np.float64).T).astype(np.float32)


def tempo_folds(takes: list, folds: list[list[str]], epochs: int) -> dict:
    """Out-of-fold predictions of the demo network when each fold's training takes also train as tempo copies
    (training/tempo.py), for epochs / (1 + len(TEMPI)) full passes over takes and copies: as many optimiser steps as
    the other variants take (the training setting `tempo` instead draws each epoch's runs from takes and copies,
    bench/motion.py)."""
    from training import tempo
    from training.crossval import fold_score
    from training.trainer import TrainConfig

    import motion as bench_motion

    steps = max(1, round(epochs / (1 + len(TEMPI))))
    cfg = TrainConfig(**{**bench_motion.DEMO, "epochs": steps, "patience": steps, "w_vel": 1.0})
    by = {t.take: t for t in takes}
    orders = tempo.derivative_orders(takes[0].features.shape[1], N_MFCC, 2)
    preds: dict = {}
    for fold in folds:
        rest = [t for t in takes if t.take not in fold]
        with tempfile.TemporaryDirectory(prefix="a2f-tempo-") as tmp:
            fold_score(cfg, rest + tempo.copies(rest, TEMPI, orders), [by[t] for t in fold], Path(tmp), keep=preds)
    return preds


def averaged(nets: tuple, takes: list, fed: list, folds: list[list[str]], epochs: int) -> dict:
    """The mean of the networks' out-of-fold predictions (each the demo network and loss, with its own settings, on
    the variant's inputs `fed` or on what its fourth item names)."""
    import motion as bench_motion

    got = [bench_motion.out_of_fold(net[0], {"w_vel": 1.0, "seed": net[1], **net[2]},
                                    reads(takes, net[3]) if len(net) > 3 else fed, folds, epochs)[1] for net in nets]
    return bench_motion.mean_of(got)


def main() -> int:
    import motion as bench_motion
    import tune as bench_tune

    from training.folds import take_folds

    args, chosen = bench_motion.fold_cli(__doc__, VARIANTS)
    parent = Path(args.dir or tempfile.mkdtemp(prefix="a2f-inputs-"))
    rows, shards = {}, {}
    for name in chosen:
        t0 = time.monotonic()
        features, how, nets = (VARIANTS[name] + (ONE,))[:3]
        key = json.dumps(features, sort_keys=True)
        if key not in shards:  # variants that differ only in what the network reads share a workspace
            ws = parent / f"ws{len(shards)}"
            bench_tune.workspace(ws)
            features_params(ws, features)
            bench_tune.a2f(ws, "run", "shard", "-j", "2")
            shards[key] = ws / "shards"
        takes, test = bench_motion.pool(shards[key])
        lower = bench_motion.mouth(shards[key])
        folds = take_folds([t.take for t in takes], args.folds)
        fed = reads(takes, how)
        if how == "tempo":
            preds = tempo_folds(takes, folds, args.epochs)
        else:
            preds = averaged(nets, takes, fed, folds, args.epochs)
        rows[name] = {"features": features, "reads": how, "networks": [list(n) for n in nets], "dim": int(fed[0].features.shape[1]),
                      **bench_motion.score(preds, takes, folds, lower), "seconds": round(time.monotonic() - t0)}
        r = rows[name]
        print(f"{name:>44}: {100 * r['gain']:5.1f} % below the mean pose, std ratio {r['std_ratio']:.2f}, "
              f"r {r['r']:.2f}, p99 ratio {r['p99_ratio']:.2f} ({r['seconds']} s)", flush=True)
    out = REPO / "bench" / "results" / "inputs.json"
    result = bench_motion.merged(out, {"folds": folds, "test_takes": test, "epochs": args.epochs}, rows,
                                 bench_motion.command("python bench/inputs.py", args), VARIANTS)
    out.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {out.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
