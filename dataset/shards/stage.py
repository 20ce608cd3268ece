"""The `shard` stage: every take's features file into Hive-partitioned Parquet by subset and split, with a manifest."""

from __future__ import annotations

import json
import os
import re
import shutil
from collections import defaultdict
from dataclasses import asdict
from pathlib import Path

import pyarrow.parquet as pq

from dataset.features.mfcc import FeatureParams
from dataset.features.stage import FEATURES_FILE, FEATURES_SHA, TAKE_META, sha256_file
from dataset.schema import SHARD_VERSION
from dataset.shards import splits as S

# '_' keeps plain readers (pandas, pyarrow, DuckDB globbing *.parquet) from taking the manifest for data
MANIFEST = "_manifest.json"


def _take_infos(features_root: Path) -> dict[str, list[tuple[str, Path, dict]]]:
    """Feature files by subset, with what each take's record says (hidden and temporary folders skipped)."""
    by_subset: dict[str, list[tuple[str, Path, dict]]] = defaultdict(list)
    for f in sorted(features_root.glob(f"*/*/{FEATURES_FILE}")):
        if any(part.startswith(".") for part in f.relative_to(features_root).parts):
            continue
        raw = (pq.read_schema(f).metadata or {}).get(TAKE_META)
        if raw is None:
            raise ValueError(f"{f}: no take record (features written by an older a2f); rerun features")
        info = json.loads(raw)
        by_subset[info["subset"]].append((f"{f.parent.parent.name}/{f.parent.name}", f, info))
    return by_subset


def _subset_record(subset: str, takes: list[tuple[str, Path, dict]], rigs: dict) -> dict:
    """Actor, rig and face region shared by every take of a subset; ValueError names the take that differs."""
    first = takes[0][2]
    for take, _, info in takes:
        for key in ("actor", "face_region"):
            if info[key] != first[key]:
                raise ValueError(f"subset {subset}: take {take} has {key} '{info[key]}', take {takes[0][0]} '{first[key]}'")
        if info["rig"] != first["rig"]:
            raise ValueError(f"subset {subset}: take {take} has rig '{info['rig']['name']}', take {takes[0][0]} '{first['rig']['name']}' (one rig per subset)")
    name = first["rig"]["name"]
    if name in rigs and rigs[name] != first["rig"]:
        raise ValueError(f"subset {subset}: rig '{name}' differs from the rig of that name in another subset")
    rigs[name] = first["rig"]
    return {"actor": first["actor"], "rig": name, "face_region": first["face_region"],
            "simulated": all(info["simulated"] for _, _, info in takes)}


def _place(src: Path, dest: Path) -> None:
    """The take's features file as its shard file: a hard link (no bytes rewritten), a copy across filesystems."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dest)
    except OSError:
        shutil.copyfile(src, dest)


def _sha(f: Path) -> str:
    side = f.with_name(FEATURES_SHA)
    if side.is_file():
        text = side.read_text(encoding="utf-8").strip()
        if len(text) == 64:
            return text
    return sha256_file(f)


def _recorded(previous: dict | None) -> dict[str, str]:
    """Split of every take a previous manifest placed."""
    prev = previous or {}
    return {t: role for sub in (prev.get("splits") or {}).values() for role, ts in sub.items() for t in ts}


def build_shards(features_root: Path, out: Path, split_params: dict, feature_params: FeatureParams,
                 progress=None, previous: dict | None = None, held_back: set[str] | None = None) -> dict:
    """Write the Hive-partitioned dataset `out/subset=S/split=P/take=<id>.parquet` (one file per take, linked
    from its features file, so adding a take writes one file plus the manifest) and return its manifest.

    `previous` is the manifest this one replaces: splits recorded there are kept (see `splits`). Takes in
    `held_back` (failed QA gates) are drawn a split like any other, so holding one back moves no other take,
    but get no file and no mention: the manifest is what training reads, and a held-back take changes none of it
    (qa/verdicts.json says why it is out).
    """
    by_subset = _take_infos(features_root)
    seed = int(split_params.get("seed", 0))
    recorded = _recorded(previous)
    held_back = held_back or set()
    manifest: dict = {"schema_version": SHARD_VERSION, "features": asdict(feature_params), "feature_dim": feature_params.dim,
                      "subsets": {}, "rigs": {}, "splits": {}, "pinned": [], "rows": {}, "files": {},
                      "split_params": split_params}
    for subset in sorted(by_subset):
        takes = by_subset[subset]
        pinned = {t: info["split"] for t, _, info in takes if info["split"]}
        roles = S.assign([t for t, _, _ in takes], seed, float(split_params.get("validation", 0.15)),
                         float(split_params.get("test", 0.15)), pinned=pinned, recorded=recorded)
        takes = [t for t in takes if t[0] not in held_back]
        if not takes:
            continue
        manifest["subsets"][subset] = _subset_record(subset, takes, manifest["rigs"])
        manifest["pinned"] += sorted(t for t in pinned if t not in held_back)
        for take, f, _ in takes:
            role = roles[take]
            rows = pq.read_metadata(f).num_rows  # the footer only
            manifest["splits"].setdefault(subset, {}).setdefault(role, []).append(take)
            manifest["rows"].setdefault(subset, {}).setdefault(role, 0)
            manifest["rows"][subset][role] += rows
            rel = f"subset={subset}/split={role}/take={take.split('/', 1)[1]}.parquet"
            _place(f, out / rel)
            manifest["files"][rel] = {"take": take, "split": role, "rig": manifest["subsets"][subset]["rig"],
                                      "sha256": _sha(f), "bytes": f.stat().st_size, "rows": rows}
        if progress:
            progress(subset)
    manifest["pinned"].sort()
    manifest["files"] = dict(sorted(manifest["files"].items()))
    (out / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    write_actor_views(out, manifest)
    return manifest


ACTORS = "_actors"  # shards/_actors/<actor>.json: one actor's part of the manifest (what its tune item depends on);
# the leading "_" keeps it out of a Parquet dataset read of shards/ (pyarrow skips "_" and "." names)
_ACTOR_FILE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$")


def actor_view(manifest: dict, actor: str) -> dict:
    """One actor's subsets, rig, feature params and files (with their sha256), from a manifest."""
    subsets = sorted(s for s, rec in manifest["subsets"].items() if rec["actor"] == actor)
    return {"schema_version": manifest["schema_version"], "actor": actor, "subsets": subsets,
            "rigs": sorted({manifest["subsets"][s]["rig"] for s in subsets}), "features": manifest["features"],
            "files": {rel: info for rel, info in manifest["files"].items()
                      if _partition_subset(rel) in subsets}}


def _partition_subset(rel: str) -> str:
    return rel.split("/", 1)[0].partition("=")[2]


def write_actor_views(out: Path, manifest: dict) -> None:
    """shards/_actors/<actor>.json for every actor whose name can be a file name (others cannot be trained)."""
    folder = out / ACTORS
    folder.mkdir(exist_ok=True)
    for actor in sorted({rec["actor"] for rec in manifest["subsets"].values()}):
        if _ACTOR_FILE.match(actor) and actor not in (".", ".."):
            (folder / f"{actor}.json").write_text(json.dumps(actor_view(manifest, actor), indent=2) + "\n", encoding="utf-8")


def run_shards(params: dict, ctx) -> None:
    """Pipeline stage: every take's features into one Parquet dataset with a manifest."""
    p = FeatureParams(**(params.get("features") or {}))
    committed = ctx.root / ctx.declared_outs[0] / MANIFEST
    previous = json.loads(committed.read_text(encoding="utf-8")) if committed.is_file() else None
    held = _held_back(ctx.deps[0], ctx.deps[1]) if len(ctx.deps) > 1 else set()
    manifest = build_shards(ctx.deps[0], ctx.outs[0], params.get("split") or {}, p, previous=previous, held_back=held)
    total = sum(sum(v.values()) for v in manifest["rows"].values())
    ctx.log.info("shards: %d rows in %d files; held back by QA: %s", total, len(manifest["files"]),
                 ", ".join(sorted(held)) or "none")


def _held_back(features_root: Path, qa_folder: Path) -> set[str]:
    """Takes whose QA verdict holds them back; ValueError for a featured take with no verdict."""
    from dataset.qa.stage import read_verdicts

    verdicts = read_verdicts(qa_folder)["takes"]
    held = set()
    for takes in _take_infos(features_root).values():
        for take, _, _ in takes:
            if take not in verdicts:
                raise ValueError(f"{qa_folder / 'verdicts.json'}: no QA verdict for take {take}; rerun qa")
            if not verdicts[take]["passed"]:
                held.add(take)
    return held

