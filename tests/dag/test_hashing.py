"""The hash cache: unchanged files are not re-read; changed content is always seen."""

from __future__ import annotations

import os

from dag.hashing import HashCache
from tests.conftest import a2f


def _make(root, n=20):
    (root / "d" / "sub").mkdir(parents=True)
    for i in range(n):
        (root / "d" / ("sub" if i % 2 else "") / f"f{i}.bin").write_bytes(os.urandom(1000))
    old = 1_600_000_000
    for p in (root / "d").rglob("*.bin"):
        os.utime(p, (old, old))


def test_warm_cache_reads_no_bytes(tmp_path):
    _make(tmp_path)
    cold = HashCache(tmp_path)
    first = cold.hash_path("d/")
    assert cold.hashed_bytes == 20_000
    cold.save()
    warm = HashCache(tmp_path)
    assert warm.hash_path("d/") == first
    assert warm.hashed_bytes == 0


def test_same_size_same_mtime_edit_is_seen_through_inode(tmp_path):
    _make(tmp_path)
    cache = HashCache(tmp_path)
    before = cache.hash_path("d/").hash
    cache.save()
    target = tmp_path / "d" / "f0.bin"
    st = target.stat()
    replacement = tmp_path / "new.bin"
    replacement.write_bytes(os.urandom(1000))
    os.utime(replacement, ns=(st.st_atime_ns, st.st_mtime_ns))
    os.replace(replacement, target)
    assert HashCache(tmp_path).hash_path("d/").hash != before


def test_folder_hash_depends_on_names_and_content(tmp_path):
    _make(tmp_path)
    cache = HashCache(tmp_path)
    h1 = cache.hash_path("d/").hash
    os.rename(tmp_path / "d" / "f0.bin", tmp_path / "d" / "renamed.bin")
    assert cache.hash_path("d/").hash != h1
    assert cache.hash_path("missing/").hash is None


def test_symlink_loop_is_one_line_not_eloop(ws):
    import os

    os.symlink("..", ws / "data" / "a" / "up")  # data/a/up -> data: a loop
    proc = a2f(ws, "status")
    assert proc.returncode == 2 and "data/a/up: a symlink loop (it leads back to data)" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_links_out_of_the_workspace_are_not_followed(ws, tmp_path_factory):
    import os

    outside = tmp_path_factory.mktemp("archive")
    (outside / "secret.txt").write_text("x")
    os.symlink(outside, ws / "data" / "a" / "archive")
    proc = a2f(ws, "status")
    assert proc.returncode == 2 and "data/a/archive: a symlink to" in proc.stderr and "outside the workspace" in proc.stderr


def test_unchanged_folder_is_known_from_its_listing_alone(tmp_path):
    _make(tmp_path)
    first = HashCache(tmp_path)
    recorded = first.hash_path("d/")
    first.save()
    (tmp_path / ".a2f" / "hashcache.json").unlink()  # the per-file entries gone: only the listing stamp is left
    again = HashCache(tmp_path)
    assert again.hash_path("d/") == recorded and again.hashed_bytes == 0


def test_in_place_edit_of_a_file_in_a_known_folder_is_seen(tmp_path):
    _make(tmp_path)
    cache = HashCache(tmp_path)
    before = cache.hash_path("d/")
    cache.save()
    target = tmp_path / "d" / "sub" / "f1.bin"
    with open(target, "r+b") as fh:  # same size, same inode, new bytes
        fh.write(b"x" * 10)
    os.utime(target, (1_600_000_100, 1_600_000_100))
    after = HashCache(tmp_path).hash_path("d/")
    assert after.hash != before.hash and (after.size, after.nfiles) == (before.size, before.nfiles)


def test_racy_files_are_not_remembered_by_stat(tmp_path):
    """A file written within the last 2 s could change again with the same mtime (coarse clocks): neither it nor its
    folder is trusted by stat next time, so an edit that keeps size, inode and mtime is still seen."""
    (tmp_path / "d").mkdir()
    fresh = tmp_path / "d" / "fresh.bin"
    fresh.write_bytes(b"a" * 100)
    single = tmp_path / "one.bin"
    single.write_bytes(b"b" * 100)
    cache = HashCache(tmp_path)
    before = cache.hash_path("d/").hash, cache.hash_path("one.bin").hash
    cache.save()
    for path, byte in ((fresh, b"c"), (single, b"d")):
        st = path.stat()
        with open(path, "r+b") as fh:
            fh.write(byte * 100)
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
    again = HashCache(tmp_path)
    after = again.hash_path("d/").hash, again.hash_path("one.bin").hash
    assert after[0] != before[0] and after[1] != before[1]


def test_mtimes_before_1970_and_after_2262_are_hashed_and_known(tmp_path):
    _make(tmp_path, n=4)
    far, early = 10_413_792_000 * 10**9, -315_619_200 * 10**9  # 2300-01-01 and 1960-01-01
    os.utime(tmp_path / "d" / "f0.bin", ns=(far, far))
    os.utime(tmp_path / "d" / "f2.bin", ns=(early, early))
    first = HashCache(tmp_path)
    recorded = first.hash_path("d/")
    first.save()
    again = HashCache(tmp_path)
    assert again.hash_path("d/") == recorded


def test_a_damaged_path_cache_only_misses(tmp_path):
    _make(tmp_path, n=4)
    first = HashCache(tmp_path)
    recorded = first.hash_path("d/")
    first.save()
    (tmp_path / ".a2f" / "pathcache.json").write_text('{"version": 1, "files": {"d/": ["x"], "d/f0.bin": 3}}')
    assert HashCache(tmp_path).hash_path("d/") == recorded
