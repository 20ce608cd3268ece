"""`a2f simulate`: the synthetic performer writing session folders directly (fixtures for tests and benchmarks)."""

from __future__ import annotations

import argparse
import fcntl
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from .session import SUBSETS


def _one(job: tuple[str, int, float, int, bool, str, bool]) -> tuple[str, float, float]:
    from dag import durable

    from .sim.export import write_take
    from .sim.faults import FaultConfig
    from .sim.performer import perform

    subset, index, seconds, seed, faults, out, video = job
    t0 = time.process_time()
    take = perform(subset, index, seconds, seed, FaultConfig() if faults else FaultConfig.none())
    with durable.replacing(Path(out) / subset / take.take_id, folder=True) as tmp:
        write_take(take, tmp, video=video)
    return f"{subset}/{take.take_id}", len(take.audio) / 48000, time.process_time() - t0


def cmd_simulate(args: argparse.Namespace) -> int:
    """Generate takes for the chosen subsets: about `minutes` of session each, in takes of `take_seconds`."""
    from dag.errors import UserError

    subsets = [s.strip() for s in args.subsets.split(",") if s.strip()]
    bad = [s for s in subsets if s not in SUBSETS]
    if bad:
        raise UserError(f"--subsets: unknown subset '{bad[0]}' (choose from {','.join(SUBSETS)})", code=2)
    if args.minutes <= 0 or args.take_seconds < 5:
        raise UserError("--minutes must be positive and --take-seconds at least 5", code=2)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = []
    for subset in subsets:
        n = max(1, round(args.minutes * 60 / args.take_seconds))
        seconds = args.minutes * 60 / n
        jobs += [(subset, i, seconds, args.seed, not args.no_faults, str(out), args.video == "rgbd") for i in range(n)]
    t0 = time.monotonic()
    done_s = 0.0
    cpu = 0.0
    with ProcessPoolExecutor(max(1, args.jobs)) as pool:
        for k, (name, secs, cpu_s) in enumerate(pool.map(_one, jobs), 1):
            done_s += secs
            cpu += cpu_s
            wall = time.monotonic() - t0
            eta = wall / k * (len(jobs) - k)
            print(f"simulate [{k}/{len(jobs)}] {name} {secs:.0f}s | {done_s / wall:.1f}x real time, ETA {eta:.0f}s",
                  file=sys.stderr)
    wall = time.monotonic() - t0
    print(f"wrote {len(jobs)} takes, {done_s / 60:.1f} min of session, to {out} in {wall:.1f}s "
          f"({done_s / max(cpu, 1e-9):.1f} session-min per CPU-min)")
    return 0


def _labels(args: argparse.Namespace) -> dict[str, str]:
    """session.json fields the capture flags set: subset, actor_id, take_id, face_region (checked as folder names)."""
    from dag.errors import UserError

    from .session import check_label

    labels = {}
    for flag, key in (("--subset", "subset"), ("--actor", "actor_id"), ("--take", "take_id")):
        value = getattr(args, key.split("_")[0], None)
        if value is not None:
            try:
                labels[key] = check_label(flag, value)
            except ValueError as exc:
                raise UserError(str(exc), code=2) from None
    if args.face_region:
        labels["face_region"] = args.face_region
    return labels


def _claim(out: Path) -> int:
    """Take `out` (absent or an empty folder) for this capture alone: an flock on the folder, held until the process
    ends, so a second capture of the same take started at the same moment is refused instead of writing into it."""
    from dag.errors import UserError

    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not an empty folder", code=2)
    out.mkdir(parents=True, exist_ok=True)
    fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise UserError(f"--out {out}: another a2f capture is writing this take", code=3) from None
    if any(out.iterdir()):
        os.close(fd)
        raise UserError(f"--out {out}: exists and is not an empty folder", code=2)
    return fd  # kept open (and locked) for the rest of the command


def _recover(folder: Path) -> int:
    """`a2f capture --recover`: finish a killed take, an OAK capture's or replay's, or a Live Link capture's."""
    from dag.errors import UserError

    from .livelink_live import SOURCE, recover_livelink
    from .replay import recover_take
    from .session import Session, SessionError
    from .wav import AudioError

    try:
        session = recover_livelink(folder) if Session.read(folder).source == SOURCE else recover_take(folder)
    except (SessionError, AudioError) as exc:
        raise UserError(str(exc), code=2) from None
    print(f"recovered {folder}: {session.counts.frames} frames, ends at {session.capture_end:.3f} s")
    return 0


def cmd_capture(args: argparse.Namespace) -> int:
    """`a2f capture`: replay a recorded fixture, record from a camera or the Live Link Face app, or recover a killed take."""
    from dag.errors import UserError

    from .session import Session, SessionError

    if not (args.device or args.livelink or args.replay or args.recover):
        raise UserError("one of --device, --livelink, --replay or --recover is required", code=2)
    if args.device and (args.replay or args.recover):
        raise UserError(f"--device: not with {'--replay' if args.replay else '--recover'}", code=2)
    if args.subject is not None and not args.livelink:
        raise UserError("--subject: only with --livelink (the Live Link subject name to record)", code=2)
    if args.recover:
        return _recover(Path(args.recover))
    labels = _labels(args)
    if not args.out and not (args.subset and args.take):
        raise UserError("--out DIR (or --subset and --take, for raw/SUBSET/TAKE in the workspace) is required "
                        "with --replay, --device and --livelink", code=2)
    out = Path(args.out) if args.out else Path(args.C) / "raw" / args.subset / args.take
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise UserError(f"--out {out}: exists and is not an empty folder", code=2)
    if args.replay:
        from .replay import replay_take

        fixture = Path(args.replay)
        if not fixture.is_dir():
            raise UserError(f"--replay {fixture}: no such folder", code=2)
        try:
            Session.read(fixture)  # validate before anything is written
        except SessionError as exc:
            raise UserError(str(exc), code=2) from None
        _claim(out)
        try:
            session = replay_take(fixture, out, crash_safe=True, speed=1.0 if args.realtime else None, labels=labels)
        except SessionError as exc:
            if not any(p.name != "journal" for p in out.iterdir()):
                shutil.rmtree(out)
            raise UserError(str(exc), code=2) from None
        print(f"replayed {fixture} -> {out}: {session.counts.frames} frames, {session.counts.dropped_frames} dropped")
        return 0
    if args.livelink:
        return _capture_livelink(args, out, labels)
    from . import rig

    try:
        device = rig.find_device_or_fail()
    except RuntimeError as exc:
        raise UserError(str(exc)) from None
    from .live import capture_live

    if not args.subset:
        raise UserError("--subset is required for a live capture (the data set the take belongs to)", code=2)
    _claim(out)
    try:
        session = capture_live(out, device, seconds=args.seconds or 60.0, subset=labels["subset"],
                               actor=labels.get("actor_id", labels["subset"]), take=labels.get("take_id", out.name),
                               face_region=labels.get("face_region", "full"))
    except RuntimeError as exc:
        if not any(out.iterdir()):
            out.rmdir()
        raise UserError(f"{exc}" + (f"; what was recorded can be finished with: a2f capture --recover {out}"
                                    if (out / "session.json").exists() else "")) from None
    print(f"captured {out}: {session.counts.frames} frames, {session.counts.dropped_frames} dropped")
    return 0


def _capture_livelink(args: argparse.Namespace, out: Path, labels: dict[str, str]) -> int:
    """`a2f capture --livelink`: the app's stream and host audio until Ctrl-C, SIGTERM or --seconds."""
    import signal
    import threading

    from dag.errors import UserError, show

    from .livelink_live import NoFrames, capture_livelink
    from .session import SessionError

    if not args.subset:
        raise UserError("--subset is required for a live capture (the data set the take belongs to)", code=2)
    if not 0 < args.port < 65536:
        raise UserError(f"--port {args.port}: not a UDP port (1-65535)", code=2)
    if args.seconds is not None and not args.seconds > 0:
        raise UserError(f"--seconds {args.seconds:g}: must be positive", code=2)
    _claim(out)
    stop = threading.Event()
    saved = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        session = capture_livelink(out, labels["subset"], labels.get("actor_id", labels["subset"]),
                                   labels.get("take_id", out.name), port=args.port, bind=args.bind,
                                   seconds=args.seconds, stop=stop, subject=args.subject,
                                   device=None if args.device == "auto" else args.device)
    except (RuntimeError, SessionError) as exc:
        nothing = isinstance(exc, NoFrames) or not (out / "journal").is_dir() or not any((out / "journal").iterdir())
        if nothing:  # no frame arrived (or nothing was written): no take
            shutil.rmtree(out, ignore_errors=True)
        raise UserError(f"{exc}" + ("" if nothing else f"; what was received can be finished with: "
                                                        f"a2f capture --recover {out}"), code=2) from None
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)
    c = session.counts
    print(f"captured {out}: {c.frames} frames at {session.fps:g} fps from {show(session.camera.get('subject', ''))}; "
          f"{c.dropped_frames} dropped, {c.duplicated_packets} duplicated, {c.reordered_packets} reordered, "
          f"{c.refused_packets} refused (another device), {c.undecodable_packets} not Live Link packets; "
          f"audio from {session.audio.first_sample_time:.3f} s, curves shifted {session.solver_time_shift_s:+.3f} s")
    return 0


def cmd_preview(args: argparse.Namespace) -> int:
    """`a2f preview TAKE_DIR -o take.mp4`."""
    from dag import durable
    from dag.errors import UserError

    from .preview import render_preview
    from .session import SessionError
    from .wav import AudioError

    folder, out = Path(args.take), Path(args.o)
    if not folder.is_dir():
        raise UserError(f"{folder}: no such take folder", code=2)
    try:
        with durable.replacing(out) as tmp:
            n = render_preview(folder, tmp)
    except (SessionError, AudioError) as exc:
        raise UserError(str(exc), code=2) from None
    print(f"wrote {out}: {n} frames")
    return 0
