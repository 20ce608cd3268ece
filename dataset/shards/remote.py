"""Shards and models on an S3-compatible store: `a2f push` publishes them, and readers take `s3://bucket/prefix` URIs.

Shard parts are stored by content, `shards/objects/<sha256>.parquet`, and never overwritten; the manifest
(`shards/_manifest.json`, naming each part's sha256, marked `remote_layout: 2`) is written last. A version is thus
whole from the moment its manifest lands, a push killed at any point leaves the previous manifest and every part it
names untouched, and of two pushes at once the one whose manifest lands last wins, whole. Whether a part must be sent
is decided from the remote's own object (its size and ETag, else a checked read), never from the remote manifest, so
a push also repairs a part that was deleted, truncated or edited there.

A remote is `remotes: {NAME: {url: s3://bucket/prefix, endpoint: http://host:port}}` in params.yaml (the first
is the default, or `A2F_REMOTE`); credentials come from the environment (AWS_ACCESS_KEY_ID,
AWS_SECRET_ACCESS_KEY) or the remote's `access_key`/`secret_key`, are never written to the lock nor printed, and are
refused inside a URL. A reader's URI can carry the endpoint: `s3://bucket/prefix/shards?endpoint_override=host:port&scheme=http`.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlparse

from dag import credentials, faults
from dag.errors import InputError, printable
from dag.mutex import holding_workspace

MANIFEST = "_manifest.json"
MODELS_INDEX = "_index.json"
OBJECTS = "objects"
LAYOUT_FIELD, LAYOUT = "remote_layout", 2  # manifests without the field name their parts by path (older a2f)
PART_SIZE = 10 << 20  # pyarrow's multipart part size: the ETag of an object it uploaded whole


class RemoteError(InputError):
    """A remote that cannot be reached, read or written; the message names it."""


@dataclass(frozen=True)
class Remote:
    """Where a workspace publishes: bucket and prefix, endpoint, credentials."""

    name: str
    bucket: str
    prefix: str
    endpoint: str | None = None
    access_key: str | None = field(default=None, repr=False)
    secret_key: str | None = field(default=None, repr=False)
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
        raise RemoteError(f"params.yaml: remotes.{printable(name)}: not declared (declared: {', '.join(map(printable, block))})")
    for key in ("url", "endpoint"):
        if cfg.get(key) and credentials.in_uri(str(cfg[key])):
            raise RemoteError(credentials.refusal(str(cfg[key]), f"params.yaml: remotes.{printable(name)}.{key}"))
    url = urlparse(str(cfg.get("url", "")))
    if url.scheme != "s3" or not url.netloc:
        raise RemoteError(f"params.yaml: remotes.{printable(name)}.url: {printable(repr(cfg.get('url')))} is not s3://bucket/prefix")
    return Remote(name, url.netloc, url.path.strip("/"), cfg.get("endpoint"), cfg.get("access_key"),
                  cfg.get("secret_key"), str(cfg.get("region", "us-east-1")))


def object_key(sha: object) -> str:
    """Where a shard part of this sha256 lives under a remote's shards/ (ValueError for anything but 64 hex digits)."""
    if not isinstance(sha, str) or not re.fullmatch(r"[0-9a-f]{64}", sha):
        raise ValueError(f"sha256 {printable(repr(sha))[:80]} is not 64 hex digits")
    return f"{OBJECTS}/{sha}.parquet"


def _fail(remote: Remote, exc: BaseException) -> RemoteError:
    text = " ".join(str(exc).split())[:200] or type(exc).__name__
    return RemoteError(f"remote {remote.name} ({remote.uri()}): {text}")


def _put(fs, data: bytes, dest: str) -> None:
    """One object written whole: its bytes, then the close that makes it visible (`push-mid` lies between)."""
    with fs.open_output_stream(dest) as out:
        out.write(data)
        faults.point("push-mid")


def _etags(data: bytes) -> set[str]:
    """The ETags an S3 store gives `data` uploaded in one PUT, or by pyarrow in PART_SIZE parts."""
    parts = [hashlib.md5(data[i:i + PART_SIZE]).digest() for i in range(0, max(len(data), 1), PART_SIZE)]
    return {hashlib.md5(data).hexdigest(), f"{hashlib.md5(b''.join(parts)).hexdigest()}-{len(parts)}"}


def _holds(fs, path: str, size: int | None, data: bytes) -> bool:
    """Whether the remote object at `path` (listed with `size`, None when absent) holds exactly `data`: its size and
    ETag when the ETag is one `data` gets, else a read of the object compared byte for byte."""
    if size != len(data):
        return False
    with fs.open_input_file(path) as fh:
        etag = (fh.metadata().get("ETag") or b"").decode("ascii", "replace").strip('"')
        if etag in _etags(data):
            return True
        return fh.read(len(data) + 1) == data


def _objects(fs, remote: Remote) -> dict[str, int]:
    """Key (relative to shards/) -> size of every object the remote holds under shards/objects/."""
    from pyarrow import fs as pafs

    base = remote.path("shards", OBJECTS)
    infos = fs.get_file_info(pafs.FileSelector(base, recursive=False, allow_not_found=True))
    return {f"{OBJECTS}/{i.base_name}": i.size for i in infos if i.type == pafs.FileType.File}


def _open_regular(path: Path):
    """A regular file opened for reading without following a link (RemoteError for a link or special file)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise RemoteError(f"{path}: cannot be read ({exc.strerror}; a link is never pushed)") from None
    fh = os.fdopen(fd, "rb")
    if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
        fh.close()
        raise RemoteError(f"{path}: not a regular file; only regular files are pushed")
    return fh


def _read_regular(path: Path, limit: int) -> bytes:
    """At most `limit` + 1 bytes of a regular file (see _open_regular)."""
    with _open_regular(path) as fh:
        return fh.read(min(limit, os.fstat(fh.fileno()).st_size) + 1)


def _local_parts(shards: Path) -> tuple[dict, list[tuple[str, str, int]]]:
    """The workspace's shard manifest and its parts as (relative path, sha256, bytes), one per sha256, checked to lie
    inside shards/ (RemoteError naming the manifest's field otherwise)."""
    manifest_path = shards / MANIFEST
    if not manifest_path.is_file():
        raise RemoteError(f"{manifest_path}: missing (run `a2f run shard` first)")
    try:
        manifest = json.loads(_read_regular(manifest_path, 64 << 20))
        files = manifest["files"]
        parts = {str(info["sha256"]): (rel, str(info["sha256"]), int(info["bytes"])) for rel, info in sorted(files.items())}
        for rel, sha, _ in parts.values():
            object_key(sha)
            if rel.startswith("/") or any(p in ("", ".", "..") for p in rel.split("/")):
                raise ValueError(f"{printable(rel)} leaves shards/")
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise RemoteError(f"{manifest_path}: files: not a shard manifest ({printable(exc)[:120]}; rerun shard)") from None
    return manifest, sorted(parts.values())


def _checked_part(shards: Path, rel: str, sha: str, size: int) -> bytes:
    """A local part's bytes, equal in size and sha256 to the manifest's (the bytes that are then uploaded)."""
    data = _read_regular(shards / rel, size)
    if len(data) != size or hashlib.sha256(data).hexdigest() != sha:
        raise RemoteError(f"{shards / rel}: sha256 differs from {shards / MANIFEST}: edited since shard wrote it "
                          "(rerun shard); the remote keeps its version")
    return data


def push_shards(root: Path, remote: Remote, say=print) -> tuple[int, int]:
    """Upload the workspace's shards: every part the remote does not hold whole, by content, then the manifest.
    Returns (parts uploaded, parts already there)."""
    shards = root / "shards"
    manifest, parts = _local_parts(shards)
    fs = remote.filesystem()
    try:
        there = _objects(fs, remote)
        sent = kept = 0
        for rel, sha, size in parts:
            data = _checked_part(shards, rel, sha, size)
            key = object_key(sha)
            if _holds(fs, remote.path("shards", key), there.get(key), data):
                kept += 1
                continue
            _put(fs, data, remote.path("shards", key))
            sent += 1
            damaged = " (its remote copy was damaged)" if key in there else ""
            say(f"  shards/{printable(rel)} ({size / 1e6:.1f} MB){damaged}")
            faults.point("push")
        body = json.dumps({**manifest, LAYOUT_FIELD: LAYOUT}, indent=1) + "\n"
        _put(fs, body.encode(), remote.path("shards", MANIFEST))  # last: the switch to the new version
    except OSError as exc:
        raise _fail(remote, exc) from None
    return sent, kept


def _model_files(models: Path, say=print) -> list[Path]:
    """The regular files under models/ (hidden names left out); a link or other special file is skipped with a note."""
    files = []
    for here, dirs, names in os.walk(models, followlinks=False):
        base = Path(here)
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for name in sorted(names) + [d for d in dirs if (base / d).is_symlink()]:
            path = base / name
            if name.startswith("."):
                continue
            mode = os.lstat(path).st_mode
            if stat.S_ISREG(mode):
                files.append(path)
            else:
                kind = "a link" if stat.S_ISLNK(mode) else "not a regular file"
                say(f"  models/{printable(path.relative_to(models).as_posix())}: {kind}, not pushed (only regular files are)")
    return files


def push_models(root: Path, remote: Remote, say=print) -> int:
    """Upload every regular file under models/, then an index of them (name, bytes) last; returns files uploaded."""
    models = root / "models"
    if models.is_symlink():
        say("  models: a link, not pushed (only regular files inside the workspace are)")
    files = _model_files(models, say) if models.is_dir() and not models.is_symlink() else []
    fs = remote.filesystem()
    index = {}
    try:
        for p in files:
            rel = p.relative_to(models).as_posix()
            index[rel] = 0
            with _open_regular(p) as fh, fs.open_output_stream(remote.path("models", rel)) as out:
                while chunk := fh.read(1 << 22):
                    out.write(chunk)
                    index[rel] += len(chunk)
            faults.point("push")
        _put(fs, (json.dumps(index, indent=1) + "\n").encode(), remote.path("models", MODELS_INDEX))
    except OSError as exc:
        raise _fail(remote, exc) from None
    say(f"  models/: {len(files)} files")
    return len(files)


@holding_workspace("a2f push")  # reads what `a2f run` writes: no run and no other push meanwhile (exit 3)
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
