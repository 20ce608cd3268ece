"""`a2f simulate`: the synthetic performer writing session folders directly (fixtures for tests and benchmarks)."""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from .session import SUBSETS


def _one(job: tuple[str, int, float, int, bool, str, bool]) -> tuple[str, float, float]:
    from .sim.export import write_take
    from .sim.faults import FaultConfig
    from .sim.performer import perform

    subset, index, seconds, seed, faults, out, video = job
    t0 = time.process_time()
    take = perform(subset, index, seconds, seed, FaultConfig() if faults else FaultConfig.none())
    final = Path(out) / subset / take.take_id
    tmp = final.with_name(f".{take.take_id}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    write_take(take, tmp, video=video)
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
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


def cmd_capture(args: argparse.Namespace) -> int:
    """`a2f capture`: replay a recorded fixture (or, with a camera attached, record live) into a session folder."""
    from dag.errors import UserError

    from .session import SessionError

    out = Path(args.out)
    if out.exists() and any(out.iterdir()):
        raise UserError(f"--out {out}: exists and is not empty", code=2)
    if args.replay:
        fixture = Path(args.replay)
        if not fixture.is_dir():
            raise UserError(f"--replay {fixture}: no such folder", code=2)
        tmp = out.with_name(f".{out.name}.tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        try:
            from .replay import replay_take

            session = replay_take(fixture, tmp)
        except SessionError as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            raise UserError(str(exc), code=2) from None
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        if out.exists():
            out.rmdir()
        os.replace(tmp, out)
        print(f"replayed {fixture} -> {out}: {session.counts.frames} frames, {session.counts.dropped_frames} dropped")
        return 0
    from . import rig

    try:
        device = rig.find_device_or_fail()
    except RuntimeError as exc:
        raise UserError(str(exc)) from None
    raise UserError(f"found camera {device.getDeviceId()}, but the live capture pipeline is not built yet; "
                    "use --replay FIXTURE_DIR")


def cmd_preview(args: argparse.Namespace) -> int:
    """`a2f preview TAKE_DIR -o take.mp4`."""
    from dag.errors import UserError

    from .preview import render_preview
    from .session import SessionError

    folder, out = Path(args.take), Path(args.o)
    if not folder.is_dir():
        raise UserError(f"{folder}: no such take folder", code=2)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    try:
        n = render_preview(folder, tmp)
    except SessionError as exc:
        tmp.unlink(missing_ok=True)
        raise UserError(str(exc), code=2) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, out)
    print(f"wrote {out}: {n} frames")
    return 0
