"""The `a2f infer` command: a checkpoint animates an audio file, offline or streamed, or live to Unreal."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from dataset.rates import SAMPLE_RATE

from .infer import WRITERS, Animator, Streamer, infer_offline, load_audio_44k


def check_args(args) -> None:
    """The flags checked before anything is loaded or streamed; UserError in one line naming the flag."""
    from dag.errors import UserError, printable

    live = args.livelink_udp
    if live and not args.stream:
        raise UserError("--livelink-udp streams: add --stream", code=2)
    if args.mic != (args.audio is None) or (args.mic and not live):
        raise UserError("give AUDIO, or --mic with --livelink-udp (not both)", code=2)
    if not args.o and not live:
        raise UserError("-o OUT: the animation file to write is required (optional only with --livelink-udp)", code=2)
    ms = args.chunk_ms
    if ms is not None and not (math.isfinite(ms) and ms / 1000 * SAMPLE_RATE >= 1):
        raise UserError(f"--chunk-ms {ms:g}: expected a positive number of milliseconds (at least one sample, "
                        f"{1000 / SAMPLE_RATE:.3f} ms)", code=2)
    if args.o and not Path(args.o).absolute().parent.is_dir():
        raise UserError(f"-o {printable(args.o)}: no folder {printable(Path(args.o).absolute().parent)} to write "
                        f"it in", code=2)


def cmd_infer(args) -> int:
    """`a2f infer AUDIO --checkpoint CKPT -o OUT [--format faceshift|livelink|json] [--stream]`; with
    `--stream --livelink-udp HOST:PORT [--subject NAME] [--mic]` the frames go live to Unreal (livelink_stream.py)."""
    from dag import durable
    from dag.errors import UserError, printable
    from dataset.audio import AudioError

    from .checkpoint import CheckpointError

    check_args(args)
    live = args.livelink_udp
    try:
        animator = Animator.load(Path(args.checkpoint))
        note = animator.use_precision(args.precision)
        if note:
            print(f"a2f infer: {note}", file=sys.stderr)
        audio = None if args.mic else load_audio_44k(Path(args.audio))
    except (CheckpointError, AudioError) as exc:
        raise UserError(str(exc), code=2) from None
    t0 = time.perf_counter()
    if (live or args.stream) and animator.restores:
        print(f"streamed frames are the network's own: the spread restoration (motion {animator.motion:g}) needs "
              "the whole take, so only offline inference applies it")
    if live:
        from .livelink_stream import cmd_livelink

        values = cmd_livelink(args, animator, audio)
        if not args.o:
            return 0
    elif args.stream:
        try:
            s = Streamer(animator)
        except ValueError as exc:
            raise UserError(str(exc), code=2) from None
        chunk_ms = 100.0 if args.chunk_ms is None else args.chunk_ms
        chunk = int(chunk_ms / 1000 * SAMPLE_RATE)
        parts = [s.push(audio[i:i + chunk], final=i + chunk >= len(audio)) for i in range(0, len(audio), chunk)]
        values = np.concatenate([p for p in parts if len(p)]) if parts else np.zeros((0, animator.rig.width))
        print(f"streamed {len(values)} frames in {chunk_ms:.0f} ms chunks; lookahead {s.lookahead_frames} frames "
              f"({s.lookahead_frames / 30:.3f} s); compute {1000 * float(np.mean(s.compute_s)):.3f} ms per frame")
    else:
        values = infer_offline(animator, audio)
        dt = time.perf_counter() - t0
        print(f"{len(values)} frames in {dt:.2f} s ({1000 * dt / max(len(values), 1):.3f} ms per frame)")
    out = Path(args.o)
    try:
        with durable.replacing(out) as tmp:
            WRITERS[args.format](tmp, values, animator.rig)
    except ValueError as exc:
        raise UserError(str(exc), code=2) from None
    print(f"wrote {printable(out)} ({args.format})")
    return 0
