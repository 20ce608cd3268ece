"""The `tune` stage: per actor, an Optuna search over `tune.space`, scored by cross-validation by take.

Only the actor's non-test takes enter the folds. The search's outcome is `tuned/<actor>/best.json` (the
chosen settings and their cross-validated estimate) and `trials.csv`; the `train` stage reads best.json.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

from .folds import take_folds
from .items import DEFAULT_HIDDEN, actors, parse_item, profile
from .space import Dimension, parse_space, profile_point
from .start import checkpoint_for, missing_stage, provenance
from .tune_table import trials_csv

BEST = "best.json"
SCORING = ("motion",)  # the actor's own settings (never searched) that change what the folds score
TUNE_VERSION = 1
DEFAULTS = {"trials": 0, "folds": 4, "seed": 0, "model": None, "space": {}, "batch": 2,
            "pruner": {"startup_trials": 2, "warmup_epochs": 3}}
FEW_TAKES, FEW_MINUTES = 3, 5.0  # an estimate resting on less is flagged in every report


def tune_items(params: dict[str, Any], root: Path) -> list[str]:
    """Items of the tune stage: every actor the train stage would train."""
    return actors(root)


def options(params: dict[str, Any]) -> dict[str, Any]:
    """`tune` params over the defaults, checked (one line naming the field otherwise)."""
    raw = params.get("tune") or {}
    if not isinstance(raw, dict):
        raise ValueError("params.yaml: tune: expected a mapping (trials, folds, seed, model, space, pruner)")
    if not isinstance(params.get("train"), dict):
        raise ValueError("params.yaml: train: expected a mapping (profile, profiles, models, actors)")
    unknown = sorted(set(raw) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"params.yaml: tune.{unknown[0]}: unknown key ({', '.join(DEFAULTS)})")
    budget = profile(params).get("tune") or {}  # the profile's budget (trials, folds) over tune's own
    if not isinstance(budget, dict) or set(budget) - {"trials", "folds"}:
        raise ValueError(f"params.yaml: train.profiles.{params['train'].get('profile')}.tune: expected {{trials: N, folds: K}}")
    opts = {**DEFAULTS, **raw, **budget, "pruner": {**DEFAULTS["pruner"], **(raw.get("pruner") or {})}}
    for key in ("trials", "folds", "seed", "batch"):
        if isinstance(opts[key], bool) or not isinstance(opts[key], int) or opts[key] < 0:
            raise ValueError(f"params.yaml: tune.{key}: {opts[key]!r} is not a whole number >= 0")
    opts["dimensions"] = parse_space(opts["space"])
    return opts


def network(params: dict[str, Any], actor: str, model: str | None) -> tuple[str, int]:
    """The network the search is for: tune.model, else the profile's first network (ours before the LSTM)."""
    listed = [model] if model else [str(m) for m in profile(params).get("models") or []]
    for name in sorted(listed, key=lambda m: not str(m).startswith("bilstm_attn")):
        _, kind, hidden = parse_item(f"{actor}/{name}")
        if hidden is None:
            hidden = DEFAULT_HIDDEN.get(kind)
        if hidden is not None:
            return kind, hidden
    raise ValueError(f"params.yaml: tune.model: no network among {listed} (e.g. bilstm_attn_32 or facegood)")


def _sample(trial, dims: list[Dimension], fixed: dict[str, Any]) -> dict[str, Any]:
    return {d.name: d.suggest(trial) for d in dims if d.name not in fixed}


def search(takes, folds, base: dict[str, Any], kind: str, hidden: int, opts: dict, fixed: dict, log,
           lower=None, features: dict | None = None, start: Path | None = None) -> tuple[dict, list]:
    """Run the study: the profile's own settings first (the baseline every trial is compared with), then TPE; every
    fold's network starts from the pretrained checkpoint `start` when given."""
    import optuna

    from .crossval import cross_validate
    from .trainer import config

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    dims = [d for d in opts["dimensions"] if d.name not in fixed]
    pr = opts["pruner"]
    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=opts["seed"]),
                                pruner=optuna.pruners.MedianPruner(n_startup_trials=int(pr["startup_trials"]),
                                                                   n_warmup_steps=int(pr["warmup_epochs"])))
    default = profile_point(kind, hidden, base, dims)
    if default is not None:
        study.enqueue_trial(default)
    else:
        own = asdict(config(kind, hidden, base))
        outside = sorted(d.name for d in dims if not d.holds(own[d.name]))
        log(f"the profile's {', '.join(outside)} lie(s) outside tune.space: trial 0 is the sampler's, not the profile's")
    results: list[dict] = []

    def objective(trial) -> float:
        chosen = _sample(trial, dims, fixed)
        cfg = config(kind, hidden, {**base, **chosen, **fixed})
        last = {"step": -1}

        def on_epoch(fold: int, epoch: int, ratio: float) -> None:
            if fold == 0:  # only the first fold's per-epoch curve is reported (and pruned on)
                trial.report(ratio, epoch)
                last["step"] = epoch
                if trial.should_prune():
                    raise optuna.TrialPruned()

        def on_fold(fold: int, score: dict) -> None:
            log(f"trial {trial.number}: fold {fold + 1}/{len(folds)} held out {', '.join(score['held_out'])}: "
                f"{100 * (1 - score['ratio']):.1f} % below the mean pose")

        record = {"number": trial.number, "params": chosen, "state": "pruned", "cv": None}
        results.append(record)
        try:
            cv = cross_validate(cfg, takes, folds, on_epoch=on_epoch, on_fold=on_fold, lower=lower, features=features,
                                start=start)
        except optuna.TrialPruned:
            log(f"trial {trial.number}: pruned after epoch {last['step']} of the first fold")
            raise
        record.update(state="complete", cv=cv)
        per_fold = ", ".join(f"{100 * (1 - s['ratio']):.1f}" for s in cv["folds"])
        log(f"trial {trial.number}: {100 * cv['gain_mean']:.1f} % below the mean pose (folds {per_fold}) with {chosen}")
        return cv["ratio_mean"]

    study.optimize(objective, n_trials=opts["trials"], catch=())
    done = [r for r in results if r["state"] == "complete"]
    best = min(done, key=lambda r: (r["cv"]["ratio_mean"], r["number"])) if done else None
    return best or {}, results


def on_ray() -> bool:
    """Whether this item runs as a task of the Ray executor (Ray is then already imported and connected)."""
    import sys

    ray = sys.modules.get("ray")
    return bool(ray is not None and ray.is_initialized())


def _minutes(takes) -> float:
    return round(sum(int(t.valid.sum()) for t in takes) / 30.0 / 60.0, 3)


def _actor_takes(view_path: Path, actor: str):
    """The actor's non-test takes (train and validation) from the shards its view file sits in."""
    from dataset.shards.loader import load_takes

    from .items import take_cache

    from dag.yamlio import read_bounded

    shards = view_path.parent.parent
    view = json.loads(read_bounded(view_path, str(view_path)))
    if view.get("actor") != actor:
        raise ValueError(f"{view_path}: describes actor {view.get('actor')!r}, not {actor!r}")
    cache = take_cache(shards.parent)
    takes = load_takes(shards, view["subsets"], "train", cache) + load_takes(shards, view["subsets"], "validation", cache)
    return sorted(takes, key=lambda t: t.take), view


def _mouth(manifest: dict, view: dict):
    """The lower-face (mouth and jaw) mask of the rig of the actor's subsets (in the shards' manifest); None when they
    are on several rigs."""
    import numpy as np

    from capture.rigs import Rig

    rigs = {manifest["subsets"][s]["rig"] for s in view["subsets"] if s in manifest["subsets"]}
    if len(rigs) != 1:
        return None
    return np.array(Rig.from_dict(manifest["rigs"][rigs.pop()], "shards manifest").recorded("lower"), bool)


def explicit(params: dict[str, Any], actor: str) -> dict[str, Any]:
    """The actor's own settings (train.actors.ACTOR): they win over the search."""
    return dict(((params.get("train") or {}).get("actors") or {}).get(actor) or {})


def outcome(actor: str, kind: str, hidden: int, opts: dict, best: dict, results: list, folds, takes, fixed: dict) -> dict:
    """best.json: the chosen settings, their cross-validated estimate and what it rests on."""
    n, minutes = len(takes), _minutes(takes)
    warn = [] if n >= FEW_TAKES and minutes >= FEW_MINUTES else [
        f"the estimate rests on {n} take(s) and {minutes:.1f} min (fewer than {FEW_TAKES} takes or under {FEW_MINUTES:.0f} min)"]
    fewest = n - max((len(f) for f in folds), default=0)
    if folds and fewest < FEW_TAKES:
        warn.append(f"a fold trains on {fewest} take(s) of {n}: the estimate is pessimistic (more folds: the profile's tune.folds)")
    default = results[0] if results and results[0]["number"] == 0 else None
    return {"tune_version": TUNE_VERSION, "actor": actor, "model": f"{kind}_{hidden}", "searched": bool(results),
            "settings": dict(best.get("params") or {}), "fixed_by_actor": fixed, "cv": best.get("cv"),
            "default_cv": default["cv"] if default and default["state"] == "complete" else None,
            "folds": folds, "takes": n, "minutes": minutes, "warnings": warn,
            "trials": len(results), "pruned": sum(r["state"] == "pruned" for r in results),
            "space": {d.name: (list(d.choices) if d.choices is not None else [d.low, d.high, "log" if d.log else "linear"])
                      for d in opts["dimensions"]}}


def run(params: dict[str, Any], ctx) -> None:
    """Pipeline stage: search one actor's network settings by cross-validation by take."""
    actor, opts = ctx.item, options(params)
    kind, hidden = network(params, actor, opts["model"])
    takes, view = _actor_takes(ctx.deps[0], actor)
    fixed = {k: v for k, v in explicit(params, actor).items() if any(d.name == k for d in opts["dimensions"])}
    if fixed:
        ctx.log.info("%s: train.actors.%s sets %s: not searched", actor, actor, ", ".join(sorted(fixed)))
    best, results, folds, start = {}, [], [], None
    pretrained = ctx.deps[1] if len(ctx.deps) > 1 else None
    note = missing_stage(params, pretrained)
    if note:
        ctx.log.info(note)
    if opts["trials"] and len(takes) >= 2 and [d for d in opts["dimensions"] if d.name not in fixed]:
        folds = take_folds([t.take for t in takes], opts["folds"], opts["seed"])
        ctx.log.info("%s: %d trial(s) of %s_%d over %d folds of %d non-test takes", actor, opts["trials"], kind, hidden,
                     len(folds), len(takes))
        how = search
        if on_ray():
            from .tune_ray import search_on_ray as how
        from dataset.shards.loader import read_manifest

        manifest = read_manifest(ctx.deps[0].parent.parent)  # the shards the actor's view file sits in
        start = checkpoint_for(pretrained, kind, hidden)
        if start is not None:
            ctx.log.info("%s: every fold starts from the pretrained %s_%d", actor, kind, hidden)
        scored = {k: v for k, v in explicit(params, actor).items() if k in SCORING}  # what the folds score, as shipped
        best, results = how(takes, folds, {**profile(params), **scored}, kind, hidden, opts, fixed, ctx.log.info, _mouth(manifest, view),
                            dict(manifest["features"]), start)  # the features' layout: tempo copies scale its deltas
    elif opts["trials"]:
        ctx.log.info("%s: nothing to search (%d non-test take(s); space %s)", actor, len(takes),
                     "all set by the actor" if fixed else "empty")
    doc = outcome(actor, kind, hidden, opts, best, results, folds, takes, fixed)
    if start is not None:
        doc["pretrained"] = provenance(start)  # the start every fold's network came from
    out = ctx.outs[0]
    (out / BEST).write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    (out / "trials.csv").write_text(trials_csv(results, [d.name for d in opts["dimensions"]]), encoding="utf-8")
    ctx.log.info("%s: chose %s", actor, doc["settings"] or "the profile's settings")


def chosen(tuned: Path | None, actor: str) -> dict[str, Any]:
    """The settings the search chose for an actor (empty when it did not search or there is no tuned/ folder)."""
    path = (tuned / actor / BEST) if tuned is not None else None
    if path is None or not path.is_file():
        return {}
    from dag.yamlio import read_bounded

    doc = json.loads(read_bounded(path, str(path), 1 << 20))
    return dict(doc.get("settings") or {})
