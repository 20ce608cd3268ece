"""The `a2f add-take` command: one external export with its audio, or a Live Link Face take (livelink_take.py)."""

from __future__ import annotations

import argparse
from pathlib import Path

from capture.rigs import RigError

from dataset.ingest.addtake import TakeSpec, add_take
from dataset.audio import AudioError
from dataset.ingest.names import ImportError_


def cmd_add_take(args: argparse.Namespace) -> int:
    """CLI entry of `a2f add-take`."""
    from dag.errors import UserError

    if getattr(args, "livelink", None):
        from dataset.ingest.livelink_take import cmd_add_livelink

        return cmd_add_livelink(args)
    root = Path(args.C).resolve()
    if not (root / "pipelines.yaml").is_file():
        raise UserError(f"{root}: no pipelines.yaml here (use -C WORKSPACE, or 'a2f init DIR --no-simulator')", code=2)
    for flag, value in (("--solver", args.solver), ("--audio", args.audio), ("--subset", args.subset)):
        if value is None:
            raise UserError(f"{flag}: required (or --livelink FOLDER_OR_ZIP for a Live Link Face take)", code=2)
    for flag, path in (("--solver", args.solver), ("--audio", args.audio), ("--channel-names", args.channel_names)):
        if path is not None and not Path(path).is_file():
            raise UserError(f"{flag} {path}: no such file", code=2)
    spec = TakeSpec(Path(args.solver), Path(args.audio), args.subset, args.take, args.actor, args.rig,
                    Path(args.channel_names) if args.channel_names else None,
                    tuple(m.strip() for m in (args.mouth or "").split(",") if m.strip()), args.face_region,
                    args.fps, args.split, args.audio_offset)
    try:
        folder = add_take(root, spec)
    except (ImportError_, AudioError, RigError, ValueError) as exc:
        raise UserError(str(exc), code=2) from None
    except OSError as exc:
        raise UserError(f"{exc.filename2 or exc.filename or root}: {exc.strerror or exc}; nothing was added", code=2) from None
    print(f"added {folder.relative_to(root)}; `a2f -C {args.C} run` processes it")
    return 0
