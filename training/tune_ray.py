"""The tune stage's search on a Ray cluster: Ray Tune runs each trial as a task on the cluster, Optuna's TPE suggests.

Used when the stage itself runs under the Ray executor. Trials are suggested in batches of `tune.batch`
(run at once where the cluster has the CPUs), and every batch finishes before the next is suggested, so
the study sees the same results in the same order on any cluster. Within TPE's random start-up trials
(the first 10) and without pruning, that is the local search's outcome. Per-epoch pruning is left to the
local search (on a cluster it would depend on which trial reports first).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from .crossval import cross_validate
from .space import SEARCHABLE, Dimension, profile_point
from .trainer import config


def _ray_space(dims: list[Dimension]) -> dict[str, Any]:
    from ray import tune

    out = {}
    for d in dims:
        if d.choices is not None:
            out[d.name] = tune.choice(list(d.choices))
        elif SEARCHABLE[d.name] is int:
            out[d.name] = (tune.lograndint if d.log else tune.randint)(int(d.low), int(d.high) + 1)
        else:
            out[d.name] = (tune.loguniform if d.log else tune.uniform)(float(d.low), float(d.high))
    return out


def _trial(chosen: dict[str, Any], takes=None, folds=None, base=None, kind=None, hidden=None, fixed=None, lower=None,
           features=None, start=None) -> None:
    """One trial, on whichever node Ray placed it (the workspace's filesystem shared): the folds' scores as the
    trial's result."""
    from ray import tune

    cfg = config(kind, hidden, {**base, **chosen, **fixed})
    cv = cross_validate(cfg, takes, folds, lower=lower, features=features, start=start)
    tune.report({"ratio": cv["ratio_mean"], "cv": json.dumps(cv), "pid": os.getpid()})


def search_on_ray(takes, folds, base: dict[str, Any], kind: str, hidden: int, opts: dict, fixed: dict, log,
                  lower=None, features: dict | None = None, start: Path | None = None) -> tuple[dict, list]:
    """Run the study through Ray Tune; returns (best record, records in trial order) like the local search."""
    from ray import tune
    from ray.tune.search import ConcurrencyLimiter
    from ray.tune.search.optuna import OptunaSearch

    dims = [d for d in opts["dimensions"] if d.name not in fixed]
    default = profile_point(kind, hidden, base, dims)
    threads = int(base.get("threads", 1) or 1)
    width = max(1, min(int(opts["batch"]), int(opts["trials"])))  # declared, never the cluster's free CPUs: same results anywhere
    searcher = OptunaSearch(metric="ratio", mode="min", seed=opts["seed"],
                            points_to_evaluate=[default] if default is not None else None)
    searcher = ConcurrencyLimiter(searcher, max_concurrent=width, batch=True)
    trainable = tune.with_resources(tune.with_parameters(_trial, takes=takes, folds=folds, base=base, kind=kind,
                                                         hidden=hidden, fixed=fixed, lower=lower, features=features,
                                                         start=start),
                                 {"cpu": threads})
    log(f"Ray Tune: {opts['trials']} trial(s) in batches of {width} on the cluster")
    with tempfile.TemporaryDirectory(prefix="a2f-raytune-") as tmp:
        tuner = tune.Tuner(trainable, param_space=_ray_space(dims), tune_config=tune.TuneConfig(search_alg=searcher, num_samples=opts["trials"]),
                           run_config=tune.RunConfig(storage_path=tmp, name="tune", verbose=0))
        grid = tuner.fit()
        results = []
        for r in grid:  # in the order the trials were made, which is the order the searcher suggested them
            if r.error is not None:
                raise RuntimeError(f"Ray Tune trial {r.metrics.get('trial_id')}: {r.error}")
            cv = json.loads(r.metrics["cv"])
            number = len(results)
            results.append({"number": number, "params": {d.name: r.config[d.name] for d in dims}, "state": "complete", "cv": cv})
            log(f"trial {number}: {100 * cv['gain_mean']:.1f} % below the mean pose, ran as a Ray task in pid "
                f"{r.metrics['pid']} with {results[-1]['params']}")
    best = min(results, key=lambda r: (r["cv"]["ratio_mean"], r["number"])) if results else {}
    return best, results
