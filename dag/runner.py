"""Deciding what is stale and running it: status, run with -j, item-level tracking, atomic commits."""

from __future__ import annotations

import os
import posixpath
import shlex
import signal
import sys
import time
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import faults, fsutil
from . import graph as G
from . import params as P
from . import spec
from .codever import code_hash
from .errors import ExecutorLost, SpecError, StageFailed, UserError
from .failures import Failures
from .hashing import HashCache, PathHash
from .lockfile import Lockfile
from .progress import Console
from .spec import Item, Pipeline


@dataclass
class Options:
    """What `a2f run` was asked to do."""

    targets: list[str] = field(default_factory=list)
    force: bool = False
    single: bool = False
    downstream: bool = False
    dry_run: bool = False
    keep_going: bool = False
    jobs: int = 0  # CPUs to keep busy; 0: the executor's default (1 locally, the cluster's CPUs on Ray)
    overrides: list[str] = field(default_factory=list)
    prune: bool = False  # delete the outputs of items no longer in the pipeline even under --set
    executor: str | None = None  # local | ray (default: A2F_EXECUTOR, params.yaml `executor.kind`, else local)
    address: str | None = None  # a Ray cluster's address (default: A2F_RAY_ADDRESS, params `executor.address`)


@dataclass
class Parts:
    """An item's inputs as they are now: dep hashes, param values, code version."""

    deps: list[PathHash]
    params: dict[str, Any]
    code: str | None
    code_files: dict[str, str]


LOCK_REWRITE_S = 30.0  # the YAML lock is rewritten at least this often during a long stage (the journal holds the rest)


@dataclass
class Verdict:
    """Whether an item must run, and why."""

    item: Item
    reasons: list[str]
    parts: Parts | None
    maybe: bool = False  # stale only if an upstream stage changes its outputs


def resolve_targets(pipeline: Pipeline, targets: list[str]) -> tuple[list[str], dict[str, set[str]]]:
    """Split `stage` and `stage@item` targets; SpecError for unknown stages."""
    names: list[str] = []
    items: dict[str, set[str]] = {}
    for target in targets:
        name, sep, key = target.partition("@")
        if name not in pipeline.stages and pipeline.source == "dvc.yaml" and not sep and \
                posixpath.basename(name) == "dvc.yaml":  # all stages of one dvc.yaml, as `dvc repro FILE`
            from .dvcfile import file_of

            whole = [s for s in pipeline.stages if file_of(s) == posixpath.normpath(name)]
            if not whole:
                raise SpecError(f"{name}: no stages of a dvc.yaml there")
            names += [s for s in whole if s not in names]
            continue
        if name not in pipeline.stages:
            hint = P.closest(name, {s: None for s in pipeline.stages})
            raise SpecError(f"unknown stage '{name}'{hint} (stages: {', '.join(pipeline.stages)})")
        if name not in names:
            names.append(name)
        if sep:
            if pipeline.stages[name].foreach is None:
                raise SpecError(f"stage '{name}' has no foreach, so '{target}' names no item")
            items.setdefault(name, set()).add(key.rstrip("/"))
    return names, items


def current_parts(pipeline: Pipeline, item: Item, cache: HashCache) -> Parts:
    """Hash deps, read params and the code version of one item."""
    values = {}
    for key in item.params:
        if not P.has(pipeline.params, key):
            raise UserError(f"{item.id}: unknown param '{key}'{P.closest(key, pipeline.params)}", code=2)
        values[key] = P.get(pipeline.params, key)
    code, files = code_hash(item.call, pipeline.root) if item.call else (None, {})
    return Parts([cache.hash_path(d) for d in item.deps], values, code, files)


def stale_reasons(item: Item, entry: dict[str, Any] | None, parts: Parts, cache: HashCache,
                  made: frozenset[str] = frozenset()) -> list[str]:
    """Why an item must rerun (empty: up to date); a never-run item names its missing deps that are not in `made`
    (the paths other stages write)."""
    if entry is None:
        return ["never run"] + [f"dep {dep.path} missing" for dep in parts.deps if dep.hash is None and dep.path not in made]
    reasons = []
    if entry.get("definition") != item.definition_hash():
        reasons.append("stage definition changed")
    if item.call and (entry.get("code") or {}).get("hash") != parts.code:
        old = (entry.get("code") or {}).get("files") or {}
        changed = sorted(f for f in set(old) | set(parts.code_files) if old.get(f) != parts.code_files.get(f))
        reasons.append("code changed: " + (", ".join(changed) if changed else item.call))
    old_params = entry.get("params") or {}
    for key, value in parts.params.items():
        if key not in old_params:
            reasons.append(f"param {key} added ({value!r})")
        elif old_params[key] != value:
            reasons.append(f"param {key} changed ({_changes(old_params[key], value)})")
    old_deps = {d.get("path"): d.get("hash") for d in entry.get("deps") or []}
    for dep in parts.deps:
        if dep.hash is None:
            reasons.append(f"dep {dep.path} missing")
        elif old_deps.get(dep.path) != dep.hash:
            reasons.append(f"dep {dep.path} changed")
    recorded = {o.get("path"): o.get("hash") for o in entry.get("outs") or []}
    for out in item.outs:
        now = cache.hash_path(out)
        if now.hash is None:
            reasons.append(f"out {out} missing")
        elif recorded.get(out) != now.hash:
            reasons.append(f"out {out} modified")
    return reasons


def _changes(old: Any, new: Any, prefix: str = "") -> str:
    """What differs between two param values: the changed sub-keys of mappings, else old -> new."""
    if not (isinstance(old, dict) and isinstance(new, dict)):
        return f"{prefix}{_short(old)} -> {_short(new)}"
    parts = []
    for k in list(old) + [k for k in new if k not in old]:
        if k not in new:
            parts.append(f"{prefix}{k} removed")
        elif k not in old:
            parts.append(f"{prefix}{k} added")
        elif old[k] != new[k]:
            parts.append(_changes(old[k], new[k], f"{prefix}{k}: " if not isinstance(old[k], dict) else f"{prefix}{k}."))
    text = ", ".join(parts)
    return text if len(text) <= 120 else text[:117] + "..."


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def removed_items(pipeline: Pipeline, lock: Lockfile, name: str, items: list[Item]) -> list[str]:
    """Keys of foreach items that are in the lock but no longer in the pipeline."""
    if pipeline.stages[name].foreach is None:
        return []
    current = {i.key for i in items}
    return sorted(k for k in lock.stages.get(name, {}) if k and k not in current)


def prunes(pipeline: Pipeline, opts: Options, name: str, item_filter: dict[str, set[str]]) -> bool:
    """Whether a run deletes the removed items of stage `name`: only when the whole stage is selected, and the
    removal is in the files themselves (no --set override) or --prune asks for it."""
    return name not in item_filter and (opts.prune or not pipeline.overrides)


def judge(pipeline: Pipeline, item: Item, lock: Lockfile, cache: HashCache, force: bool) -> Verdict:
    """An item's verdict now: its inputs and why it must rerun (no reasons: up to date)."""
    parts = current_parts(pipeline, item, cache)
    stage = pipeline.stages[item.stage]
    if stage.frozen:  # dvc.yaml `frozen: true`: never run, never stale
        return Verdict(item, [], parts)
    entry = lock.get(item.stage, item.key)
    made = frozenset() if entry is not None else frozenset(
        d for d in item.deps if any(G.overlap(d, o) for s in pipeline.stages.values() if s is not stage for o in s.outs))
    reasons = stale_reasons(item, entry, parts, cache, made)
    if stage.always_changed:
        reasons = reasons or ["always_changed"]
    if force:
        reasons = reasons or ["forced"]
    return Verdict(item, reasons, parts)


def plan(root: Path, opts: Options, check_deps: bool = True) -> tuple[Pipeline, G.Graph, dict[str, set[str]], list[str]]:
    """The parsed pipeline, its graph, item targets and the selected stages in order."""
    pipeline = spec.load(root, opts.overrides)
    graph = G.build(pipeline, check_deps)
    names, item_filter = resolve_targets(pipeline, opts.targets)
    return pipeline, graph, item_filter, G.select(graph, names, opts.single, opts.downstream)


def status(root: Path, opts: Options, notes: list[str] | None = None) -> list[Verdict]:
    """Stale items of the selected stages, with reasons, without running anything (missing deps named, not refused);
    `notes` receives what the pipeline file declares that a2f keeps and ignores."""
    pipeline, graph, item_filter, order = plan(root, opts, check_deps=False)
    if notes is not None:
        notes.extend(pipeline.notes)
    lock = Lockfile(root)
    cache = HashCache(root)
    verdicts: list[Verdict] = []
    changing: set[str] = set()
    for name in order:
        items = spec.expand(pipeline, pipeline.stages[name])
        if name not in item_filter:
            deleting = prunes(pipeline, opts, name, item_filter)
            for key in removed_items(pipeline, lock, name, items):
                why = "item removed: its outputs will be deleted" if deleting else \
                    "item removed: its outputs are kept (a2f run --prune deletes them)"
                verdicts.append(Verdict(Item(name, key, None, None, (), (), ()), [why], None, maybe=not deleting))
                if deleting:
                    changing.add(name)
        ups = sorted(graph.upstream[name] & changing)
        for item in items:
            if name in item_filter and item.key not in item_filter[name]:
                continue
            verdict = judge(pipeline, item, lock, cache, opts.force)
            if verdict.reasons:
                verdicts.append(verdict)
                changing.add(name)
            elif ups:
                verdicts.append(Verdict(item, [f"upstream {', '.join(ups)} will rerun"], verdict.parts, maybe=True))
                changing.add(name)
    cache.save()
    return verdicts


class _Interrupted(Exception):
    pass


def _on_signal(signum, frame):  # noqa: ARG001
    raise _Interrupted(signal.Signals(signum).name)


class Run:
    """One `a2f run`: schedules stale items of the selected stages on an executor."""

    def __init__(self, root: Path, opts: Options, console: Console) -> None:
        self.root = root
        self.opts = opts
        self.console = console
        self.pipeline, self.graph, self.item_filter, self.order = plan(root, opts)
        self.lock = Lockfile(root)
        self.cache = HashCache(root)
        self.state = {name: "waiting" for name in self.order}
        self.queue: list[Verdict] = []
        self.inflight: dict[Future, tuple[Verdict, float]] = {}
        self.remaining: dict[str, int] = {}
        self.stage_failed: set[str] = set()
        self.failures: list[str] = []
        self.failed_record = Failures(root)
        self.stopping = False
        self.executor = None

    def _executor(self):
        if self.executor is None:
            from .executors import make_executor

            self.executor = make_executor(self.opts, self.pipeline.params, self._progress, self.console.info)
        return self.executor

    def _fits(self, verdict: Verdict) -> bool:
        """Whether the item's CPUs fit beside those in flight (an item asking for more than the budget runs alone)."""
        if not self.inflight:
            return True
        budget = self._executor().capacity()
        need = min(verdict.item.resources.cpus, budget)
        busy = sum(min(v.item.resources.cpus, budget) for v, _ in self.inflight.values())
        return busy + need <= budget + 1e-9

    def _progress(self, item_id: str, event: dict[str, Any]) -> None:
        self.console.item_progress(item_id.split("@")[0], item_id, event)

    def recover(self) -> None:
        """Undo leftovers (temp outs, set-aside outs) of an interrupted or killed run."""
        self.lock.settle(list(self.pipeline.stages))
        for name in self.pipeline.stages:
            stage = self.pipeline.stages[name]
            outs: set[str] = set()
            for entry in self.lock.stages.get(name, {}).values():
                outs.update(o.get("path") for o in entry.get("outs") or []
                            if isinstance(o.get("path"), str) and spec.lock_out_ok(stage, o["path"]))
            if stage.foreach is None or stage.foreach.kind != "glob":
                for item in spec.expand(self.pipeline, stage):
                    outs.update(item.outs)
            for template in stage.outs:  # items never locked (a new take killed mid-stage) leave temp siblings too
                if "${" in template:
                    outs.update(fsutil.leftovers(self.root, template))
            for out in sorted(outs):
                if fsutil.inside(self.root, out):
                    did = fsutil.recover(self.root, out)
                    if did:
                        self.console.info(f"recovered {out}: {did}")

    def start_stage(self, name: str) -> None:
        """Expand a stage's items now, drop removed ones, queue the stale ones."""
        stage = self.pipeline.stages[name]
        items = spec.expand(self.pipeline, stage)
        removed = []
        if prunes(self.pipeline, self.opts, name, self.item_filter):
            for key in removed_items(self.pipeline, self.lock, name, items):
                for out in self.lock.get(name, key).get("outs") or []:
                    path = out.get("path")
                    if isinstance(path, str) and fsutil.inside(self.root, path) and spec.lock_out_ok(stage, path):
                        fsutil.remove(self.root / path.rstrip("/"))
                        self.cache.forget(path)
                self.lock.drop(name, key)
                removed.append(key)
            if removed:
                self.lock.save(list(self.pipeline.stages))
        stale = []
        for item in items:
            if name in self.item_filter and item.key not in self.item_filter[name]:
                continue
            try:
                verdict = judge(self.pipeline, item, self.lock, self.cache, self.opts.force)
            except UserError as exc:
                self._fail_item(name, item.id, str(exc))
                continue
            if verdict.reasons:
                stale.append(verdict)
        self.console.stage_begin(name, len(stale), len(items), len(removed))
        if not stale:
            self._finish_stage(name)
            return
        self.state[name] = "running"
        self.remaining[name] = len(stale)
        self.queue.extend(stale)

    def _fail_item(self, name: str, item_id: str, error: str) -> None:
        self.stage_failed.add(name)
        self.failures.append(f"{item_id}: {error}")
        if not self.opts.keep_going:
            self.stopping = True

    def _finish_stage(self, name: str) -> None:
        self.state[name] = "failed" if name in self.stage_failed else "done"
        self.console.stage_end(name)
        if self.lock.pending:
            self.lock.save(list(self.pipeline.stages))
        self.cache.save()

    def submit(self, verdict: Verdict) -> None:
        """Prepare temp or set-aside outs and hand the item to the executor."""
        item = verdict.item
        for out in item.outs:
            if not fsutil.inside(self.root, out):
                self._item_done(verdict, False, f"out {out} resolves outside the workspace (a link?)")
                return
        if item.call:
            outs = [str(fsutil.prepare_tmp_out(self.root, o)) for o in item.outs]
            argv = None
        else:
            for out in item.outs:
                (fsutil.keep_aside if out in item.persist else fsutil.set_aside)(self.root, out)
                (self.root / out.rstrip("/")).parent.mkdir(parents=True, exist_ok=True)
            outs = [str(self.root / o.rstrip("/")) for o in item.outs]
            argv = shlex.split(item.cmd)
        from .worker import Task

        task = Task(item.id, item.stage, item.key, str(self.root), str(self.root / "logs" / item.log_name),
                    call=item.call, argv=argv, params=P.select(self.pipeline.params, list(item.params)),
                    deps=[str(self.root / d.rstrip("/")) for d in item.deps], outs=outs,
                    declared_outs=list(item.outs), jobs=max(1, self.opts.jobs),
                    resources=item.resources.as_dict())
        self.console.item_begin(item.stage, item.id, "; ".join(verdict.reasons))
        self.inflight[self._executor().submit(task)] = (verdict, time.monotonic())

    def _item_done(self, verdict: Verdict, ok: bool, error: str, started: float | None = None,
                   peak_rss_mb: float = 0.0) -> None:
        item = verdict.item
        retried = getattr(self.executor, "retried", {}).get(item.id, 0)
        if retried and item.stage in self.console.stats:
            self.console.stats[item.stage].retried += retried
        if ok:
            error = self._commit(verdict, started or time.monotonic())
            ok = not error
        if not ok:
            self._discard(item)
            self._fail_item(item.stage, item.id, error)
            self.failed_record.failed(item.stage, item.key, error, f"logs/{item.log_name}")
        else:
            self.failed_record.succeeded(item.stage, item.key)
        log = os.path.relpath(self.root / "logs" / item.log_name, Path.cwd()) if not ok else ""
        self.console.item_end(item.stage, item.id, ok, error, log, peak_rss_mb)
        self.remaining[item.stage] -= 1
        if self.remaining[item.stage] == 0:
            self._finish_stage(item.stage)

    def _commit(self, verdict: Verdict, started: float) -> str:
        item = verdict.item
        if item.call:
            missing = [o for o in item.outs if not fsutil.sibling(self.root, o, fsutil.TMP).exists()]
            if missing:
                return f"stage did not write out {missing[0]}"
            for out in item.outs:
                fsutil.commit_out(self.root, out)
        else:
            missing = [o for o in item.outs if not (self.root / o.rstrip("/")).exists()]
            if missing:
                return f"command did not write out {missing[0]}"
            for out in item.outs:
                fsutil.sync_out(self.root, out)
                fsutil.discard_aside(self.root, out)
        faults.point("commit")
        parts = verdict.parts
        entry: dict[str, Any] = {"definition": item.definition_hash()}
        entry["call" if item.call else "cmd"] = item.call or item.cmd
        if item.call:
            entry["code"] = {"hash": parts.code, "files": parts.code_files}
        if parts.params:
            entry["params"] = parts.params
        overridden = {k: v for k, v in self.pipeline.overrides.items() if k in parts.params}
        if overridden:
            entry["overrides"] = overridden
        entry["deps"] = [d.as_dict() for d in parts.deps]
        entry["outs"] = [self.cache.hash_path(o).as_dict() for o in item.outs]
        entry["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S")
        entry["duration_s"] = round(time.monotonic() - started, 3)
        if not self.lock.record(item.stage, item.key, entry, self.pipeline.stages[item.stage].foreach is not None) \
                or time.monotonic() - self.lock.saved_at > LOCK_REWRITE_S:
            self.lock.save(list(self.pipeline.stages))
        faults.point("locked")
        return ""

    def _discard(self, item: Item) -> None:
        for out in item.outs:
            if item.call:
                fsutil.remove(fsutil.sibling(self.root, out, fsutil.TMP))
            else:
                fsutil.restore(self.root, out)
            fsutil.prune_empty_parents(self.root, out)

    def loop(self) -> None:
        """Start stages as their upstream finishes; keep up to `jobs` items in flight."""
        selected = set(self.order)
        while True:
            for name in self.order:
                if self.state[name] != "waiting" or self.stopping:
                    continue
                ups = self.graph.upstream[name] & selected
                if any(self.state[u] in ("failed", "blocked") for u in ups):
                    self.state[name] = "blocked"
                    self.console.info(f"stage {name}: not run (upstream {', '.join(sorted(u for u in ups if self.state[u] != 'done'))} failed)")
                elif all(self.state[u] == "done" for u in ups):
                    self.start_stage(name)
            if self.stopping:
                self.queue.clear()
            while self.queue and self._fits(self.queue[0]):
                self.submit(self.queue.pop(0))
            if not self.inflight and not self.queue:
                if self.stopping or all(s != "waiting" for s in self.state.values()):
                    return
                continue
            if not self.inflight:
                continue
            done, _ = wait(list(self.inflight), timeout=0.5, return_when=FIRST_COMPLETED)
            for fut in done:  # finished before a loss was seen: kept
                verdict, started = self.inflight.pop(fut)
                outcome = fut.result()
                self._item_done(verdict, outcome.ok, outcome.error, started, getattr(outcome, "peak_rss_mb", 0.0))
            if getattr(self.executor, "lost", None):
                raise ExecutorLost(self.executor.lost)

    def abort(self) -> int:
        """Kill running items and put their previous outputs back."""
        n = len(self.inflight)
        if self.executor is not None:
            self.executor.shutdown(cancel=True)
            self.executor = None
        for verdict, _ in self.inflight.values():
            self._discard(verdict.item)
        self.inflight.clear()
        return n


def _check_frozen(pipeline: Pipeline, order: list[str]) -> None:
    """A frozen stage (dvc.yaml) is never run, so its outs must be there, as `dvc repro` requires."""
    for name in order:
        if pipeline.stages[name].frozen:
            for item in spec.expand(pipeline, pipeline.stages[name]):
                missing = [o for o in item.outs if not (pipeline.root / o.rstrip("/")).exists()]
                if missing:
                    raise StageFailed(f"stage '{item.id}' is frozen but its out {missing[0]} is missing "
                                      "(unfreeze it to rebuild it)")


def run(root: Path, opts: Options, console: Console) -> int:
    """Run stale items of the selected stages; returns the exit code (raises UserError on failure)."""
    from .mutex import RecordsLock, WorkspaceMutex

    started = time.monotonic()
    if opts.dry_run:
        plan(root, opts)
        return 0
    pipeline, _, _, order = plan(root, opts)  # a bad pipelines.yaml is reported before the workspace is taken
    _check_frozen(pipeline, order)
    mutex = WorkspaceMutex(root)
    mutex.acquire(" ".join(["a2f", "run", *sys.argv[2:]]) if sys.argv else "a2f run")
    if mutex.took_over:
        console.info(f"note: took over the workspace lock of pid {mutex.took_over.get('pid')}, which is no longer running")
    try:  # the lock and hash cache are read only now, under the mutex: never a state another run has since changed
        with RecordsLock(root, "a2f run"):  # params, spec and take list read whole, never mid-way through a record command
            job = Run(root, opts, console)
    except BaseException:
        mutex.release()
        raise
    old_int = signal.signal(signal.SIGINT, _on_signal)
    old_term = signal.signal(signal.SIGTERM, _on_signal)
    try:
        job.recover()
        job.loop()
    except (_Interrupted, KeyboardInterrupt) as exc:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        n = job.abort()
        raise UserError(f"interrupted ({exc or 'SIGINT'}): stopped {n} running item(s); previous outputs and lock kept", code=130) from None
    except ExecutorLost as exc:
        n = job.abort()
        raise ExecutorLost(f"{exc}: stopped {n} running item(s); finished items and the lock kept, previous outputs "
                           "of the others put back; run again when the cluster is back (or with --executor local)") from None
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
        if job.executor is not None:
            job.executor.shutdown()
        if job.lock.pending:
            job.lock.save(list(job.pipeline.stages))
        job.cache.save()
        mutex.release()
    if any(st.ran or st.failed or st.removed for st in console.stats.values()):
        console.block(console.table(job.order, time.monotonic() - started))
    elif not job.failures:  # an item refused before it started (a dep that cannot be hashed) is not "up to date"
        console.info("Everything is up to date.")
    if job.failures:
        first = job.failures[0]
        more = f" (+{len(job.failures) - 1} more)" if len(job.failures) > 1 else ""
        raise StageFailed(f"failed: {first}{more}; logs in {os.path.relpath(root / 'logs', Path.cwd())}/")
    return 0
