"""Shards and models on an S3-compatible store: `a2f push` publishes them (parts first, the manifest last, so a
reader never sees a manifest naming parts that are not there), and readers take `s3://bucket/prefix` URIs.

A remote is `remotes: {NAME: {url: s3://bucket/prefix, endpoint: http://host:port}}` in params.yaml (the first
is the default, or `A2F_REMOTE`); credentials come from the environment (AWS_ACCESS_KEY_ID,
AWS_SECRET_ACCESS_KEY) or the remote's `access_key`/`secret_key`, and are never written to the lock. A reader's
URI can carry the endpoint: `s3://bucket/prefix/shards?endpoint_override=host:port&scheme=http`.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlparse

from dag import faults
from dag.errors import InputError

MANIFEST = "_manifest.json"
MODELS_INDEX = "_index.json"


class RemoteError(InputError):
    """A remote that cannot be reached, read or written; the message names it."""


@dataclass(frozen=True)
class Remote:
    """Where a workspace publishes: bucket and prefix, endpoint, credentials."""

    name: str
    bucket: str
    prefix: str
    endpoint: str | None = None
    access_key: str | None = None
    secret_key: str | None = None
    region: str = "us-east-1"

    def filesystem(self):
        """A pyarrow S3FileSystem for this remote."""
        from pyarrow import fs

        kwargs = {"region": self.region, "connect_timeout": 5, "request_timeout": 30,
                  "retry_strategy": fs.AwsStandardS3RetryStrategy(max_attempts=2)}
        if self.endpoint:
            parsed = urlparse(self.endpoint if "://" in self.endpoint else f"http://{self.endpoint}")
            kwargs.update(endpoint_override=parsed.netloc, scheme=parsed.scheme or "http")
        key = self.access_key or os.environ.get("AWS_ACCESS_KEY_ID")
        secret = self.secret_key or os.environ.get("AWS_SECRET_ACCESS_KEY")
        if key and secret:
            kwargs.update(access_key=key, secret_key=secret)
        return fs.S3FileSystem(**kwargs)

    def path(self, *parts: str) -> str:
        """bucket/prefix/parts... as the filesystem names it."""
        return "/".join(p.strip("/") for p in (self.bucket, self.prefix, *parts) if p.strip("/"))

    def uri(self, *parts: str) -> str:
        """The s3:// URI of a path on this remote, with its endpoint, for readers."""
        base = f"s3://{self.path(*parts)}"
        if not self.endpoint:
            return base
        parsed = urlparse(self.endpoint if "://" in self.endpoint else f"http://{self.endpoint}")
        return f"{base}?endpoint_override={parsed.netloc}&scheme={parsed.scheme or 'http'}"


def from_params(params: dict, name: str | None = None) -> Remote:
    """The remote called `name` (default: A2F_REMOTE, else the first declared); RemoteError names what is missing."""
    block = params.get("remotes") or {}
    if not isinstance(block, dict) or not block:
        raise RemoteError("params.yaml: remotes: none declared (remotes: {NAME: {url: s3://bucket/prefix, endpoint: ...}})")
    name = name or os.environ.get("A2F_REMOTE") or next(iter(block))
    cfg = block.get(name)
    if not isinstance(cfg, dict):
        raise RemoteError(f"params.yaml: remotes.{name}: not declared (declared: {', '.join(map(str, block))})")
    url = urlparse(str(cfg.get("url", "")))
    if url.scheme != "s3" or not url.netloc:
        raise RemoteError(f"params.yaml: remotes.{name}.url: {cfg.get('url')!r} is not s3://bucket/prefix")
    return Remote(name, url.netloc, url.path.strip("/"), cfg.get("endpoint"), cfg.get("access_key"),
                  cfg.get("secret_key"), str(cfg.get("region", "us-east-1")))


def _fail(remote: Remote, exc: BaseException) -> RemoteError:
    text = " ".join(str(exc).split())[:200] or type(exc).__name__
    return RemoteError(f"remote {remote.name} ({remote.uri()}): {text}")


def _upload(fs, src: Path, dest: str) -> None:
    with open(src, "rb") as fh, fs.open_output_stream(dest) as out:
        while chunk := fh.read(1 << 22):
            out.write(chunk)


def _remote_json(fs, path: str) -> dict | None:
    from pyarrow import fs as pafs

    if fs.get_file_info(path).type != pafs.FileType.File:
        return None
    with fs.open_input_stream(path) as fh:
        try:
            return json.loads(fh.read())
        except ValueError:
            return None


def push_shards(root: Path, remote: Remote, say=print) -> tuple[int, int]:
    """Upload the workspace's shards: parts whose sha256 the remote manifest lacks, then the manifest.
    Returns (parts uploaded, parts already there)."""
    shards = root / "shards"
    manifest_path = shards / MANIFEST
    if not manifest_path.is_file():
        raise RemoteError(f"{manifest_path}: missing (run `a2f run shard` first)")
    manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
    fs = remote.filesystem()
    try:
        there = (_remote_json(fs, remote.path("shards", MANIFEST)) or {}).get("files") or {}
        sent = kept = 0
        for rel, info in sorted((manifest.get("files") or {}).items()):
            if (there.get(rel) or {}).get("sha256") == info["sha256"]:
                kept += 1
                continue
            _upload(fs, shards / rel, remote.path("shards", rel))
            sent += 1
            say(f"  shards/{rel} ({info['bytes'] / 1e6:.1f} MB)")
            faults.point("push")
        _upload(fs, manifest_path, remote.path("shards", MANIFEST))  # last: the switch to the new version
    except OSError as exc:
        raise _fail(remote, exc) from None
    return sent, kept


def push_models(root: Path, remote: Remote, say=print) -> int:
    """Upload every file under models/, then an index of them (name, bytes) last; returns files uploaded."""
    models = root / "models"
    files = sorted(p for p in models.rglob("*") if p.is_file() and not any(s.startswith(".") for s in p.relative_to(models).parts)) \
        if models.is_dir() else []
    fs = remote.filesystem()
    try:
        for p in files:
            _upload(fs, p, remote.path("models", p.relative_to(models).as_posix()))
            faults.point("push")
        index = {p.relative_to(models).as_posix(): p.stat().st_size for p in files}
        with fs.open_output_stream(remote.path("models", MODELS_INDEX)) as out:
            out.write((json.dumps(index, indent=1) + "\n").encode())
    except OSError as exc:
        raise _fail(remote, exc) from None
    say(f"  models/: {len(files)} files")
    return len(files)


def cmd_push(args) -> int:
    """`a2f push [--remote NAME] [--only shards|models]`."""
    from dag import spec
    from dag.errors import UserError

    root = Path(args.C).resolve()
    pipeline = spec.load(root)
    try:
        remote = from_params(pipeline.params, args.remote)
        if args.only in (None, "shards"):
            sent, kept = push_shards(root, remote)
            print(f"shards -> {remote.uri('shards')}: {sent} parts uploaded, {kept} already there, manifest replaced")
        if args.only in (None, "models"):
            n = push_models(root, remote)
            print(f"models -> {remote.uri('models')}: {n} files")
    except RemoteError as exc:
        raise UserError(str(exc), code=2) from None
    return 0
