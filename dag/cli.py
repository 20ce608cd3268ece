"""The `a2f` command line: one entry point, every package imported lazily by the command that needs it."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .errors import InputError, UserError, one_line, printable

TEMPLATES = Path(__file__).parent / "templates"


def _workspace(args: argparse.Namespace) -> Path:
    root = Path(args.C).resolve()
    if not root.is_dir():
        raise UserError(f"-C {args.C}: no such folder", code=2)
    return root


def _run_opts(args: argparse.Namespace):
    from .runner import Options

    return Options(targets=list(getattr(args, "targets", []) or []), force=getattr(args, "force", False),
                   single=getattr(args, "single", False), downstream=getattr(args, "downstream", False),
                   dry_run=getattr(args, "dry_run", False), keep_going=getattr(args, "keep_going", False),
                   jobs=getattr(args, "jobs", 0) or 0, overrides=list(getattr(args, "set", []) or []),
                   prune=getattr(args, "prune", False), executor=getattr(args, "executor", None),
                   address=getattr(args, "address", None))


def cmd_init(args: argparse.Namespace) -> int:
    """Write a new workspace with the default pipelines.yaml and params.yaml."""
    target = Path(args.dir)
    if target.exists() and not target.is_dir():
        raise UserError(f"{target}: exists and is not a folder", code=2)
    name = "pipelines-nosim.yaml" if args.no_simulator else "pipelines.yaml"
    dest = target / "pipelines.yaml"
    if dest.exists() and not args.force:
        raise UserError(f"{dest}: already exists (use --force to overwrite)", code=2)
    target.mkdir(parents=True, exist_ok=True)
    for src, dst in ((name, "pipelines.yaml"), ("params.yaml", "params.yaml"), ("gitignore", ".gitignore")):
        text = (TEMPLATES / src).read_text(encoding="utf-8")
        (target / dst).write_text(text, encoding="utf-8")
    if args.no_simulator:
        (target / "raw").mkdir(exist_ok=True)
    how = "add takes with a2f add-take, then" if args.no_simulator else "next:"
    print(f"initialised workspace {target}; {how} a2f -C {target} run")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """Run stale stages and items."""
    from .progress import Console
    from .runner import run, status

    root = _workspace(args)
    opts = _run_opts(args)
    if opts.dry_run:
        _print_status(status(root, opts), "would run")
        return 0
    return run(root, opts, Console())


def _print_status(verdicts, verb: str) -> None:
    if not verdicts:
        print("Everything is up to date.")
        return
    for v in verdicts:
        tag = " (maybe)" if v.maybe else ""
        print(printable(f"{v.item.id}{tag}: {'; '.join(v.reasons)}"))  # names and paths escaped: one line each
    sure = sum(1 for v in verdicts if not v.maybe)
    print(f"{sure} item(s) {verb}, {len(verdicts) - sure} more if upstream outputs change")


def cmd_status(args: argparse.Namespace) -> int:
    """Say which stages and items are stale, and why."""
    from .runner import status

    notes: list[str] = []
    verdicts = status(_workspace(args), _run_opts(args), notes)
    for note in notes:
        print(printable(f"note: {note}"))
    _print_status(verdicts, "stale")
    return 0


def cmd_dag(args: argparse.Namespace) -> int:
    """Print the stage graph."""
    from . import graph as G
    from . import spec

    pipeline = spec.load(_workspace(args))
    graph = G.build(pipeline, check_deps=False)
    if args.items:
        text = G.render_items(pipeline, graph)
        if text:
            print(text)
    elif args.mermaid:
        print(G.render_mermaid(graph))
    elif args.dot:
        print(G.render_dot(graph))
    else:
        print(G.render_text(pipeline, graph))
    return 0


def cmd_params(args: argparse.Namespace) -> int:
    """Print the resolved params (with --set overrides applied)."""
    import yaml

    from . import spec
    from .credentials import masked

    pipeline = spec.load(_workspace(args), list(args.set or []))
    print(yaml.safe_dump(masked(pipeline.params), sort_keys=False).rstrip())  # credentials never printed
    return 0


def _plugin(module: str, func: str):
    """A command implemented by a stage package, imported only when invoked."""

    def handler(args: argparse.Namespace) -> int:
        import importlib

        return importlib.import_module(module).__dict__[func](args)

    return handler


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("a2f")
    except PackageNotFoundError:
        return "unknown (not installed)"


class _Version(argparse.Action):
    """--version, looked up only when asked for (reading the installed metadata costs 40 ms of every command)."""

    def __init__(self, option_strings, dest, **kwargs) -> None:
        super().__init__(option_strings, dest, nargs=0, help="show the version and exit")

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        print(f"a2f {_version()}")
        parser.exit(0)


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors on one line (the usage itself is one `-h` away)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} -h)\n")


def _run_flags(p: argparse.ArgumentParser) -> None:
    """The flags `run` and `status` share: targets and how far from them."""
    p.add_argument("targets", nargs="*", metavar="TARGET", help="stage or stage@item (default: all)")
    p.add_argument("--single", action="store_true", help="only the targets, not what they need")
    p.add_argument("--downstream", action="store_true", help="the targets and everything after them")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a param (recorded in the lock)")
    p.add_argument("--prune", action="store_true",
                   help="delete outputs of items no longer in the pipeline even under --set (status: say what that deletes)")


def _add_pipeline_parsers(sub) -> None:
    """init, run, status, dag, params: the workspace and its pipeline."""
    p = sub.add_parser("init", help="write a new workspace")
    p.add_argument("dir", help="the workspace folder to write (created if missing)")
    p.add_argument("--force", action="store_true", help="overwrite an existing pipelines.yaml")
    p.add_argument("--no-simulator", action="store_true", help="no simulated capture: bring your own takes (add-take)")
    p.set_defaults(func=cmd_init)

    p = sub.add_parser("run", help="run stale stages")
    _run_flags(p)
    p.add_argument("-f", "--force", action="store_true", help="rerun even if up to date")
    p.add_argument("-n", "--dry-run", action="store_true", help="say what would run")
    p.add_argument("-k", "--keep-going", action="store_true", help="after a failure, go on with what does not need it")
    p.add_argument("-j", "--jobs", type=int, default=0, metavar="N",
                   help="CPUs to keep busy (items at once, by their stages' resources); default 1 locally, the cluster's CPUs on Ray")
    p.add_argument("--executor", choices=["local", "ray"], help="where items run (default: A2F_EXECUTOR, params.yaml executor.kind, local)")
    p.add_argument("--address", metavar="ADDR", help="Ray cluster address, e.g. 10.0.0.5:6379 or auto (default: A2F_RAY_ADDRESS, "
                                                      "params.yaml executor.address; none starts Ray on this machine)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("status", help="what is stale and why")
    _run_flags(p)
    p.set_defaults(func=cmd_status)

    p = sub.add_parser("dag", help="print the stage graph")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--mermaid", action="store_true", help="as a Mermaid flowchart (renders on GitHub)")
    g.add_argument("--dot", action="store_true", help="as Graphviz dot")
    g.add_argument("--items", action="store_true", help="one line per item (stage@key) with the items it needs")
    p.set_defaults(func=cmd_dag)

    p = sub.add_parser("params", help="print resolved params")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a param, as run --set does")
    p.set_defaults(func=cmd_params)


def _add_capture_parsers(sub) -> None:
    """simulate, capture: sessions from the synthetic performer, a camera or the Live Link Face app."""
    p = sub.add_parser("simulate", help="synthetic performer: write simulated session folders")
    p.add_argument("out", help="folder to write SUBSET/sim-NNN session folders into (e.g. WORKSPACE/raw)")
    p.add_argument("--subsets", default="F1,F2,F3,F4,M1,M2", help="comma-separated subsets to simulate")
    p.add_argument("--minutes", type=float, default=1.0, help="minutes of session per subset")
    p.add_argument("--take-seconds", type=float, default=60.0, help="length of each take")
    p.add_argument("--seed", type=int, default=1, help="performer, scripts and rig faults follow from it")
    p.add_argument("--video", choices=["none", "rgbd"], default="rgbd", help="rgbd: record RGB-D through depthai; none: audio and solver only")
    p.add_argument("--no-faults", action="store_true", help="a perfect rig: no offset, drift, drops or dropouts")
    p.add_argument("-j", "--jobs", type=int, default=os.cpu_count() or 1, help="takes written at once (default: CPUs)")
    p.set_defaults(func=_plugin("capture.cli", "cmd_simulate"))

    p = sub.add_parser("capture", help="record a take from a camera or the Live Link Face app, or replay a recorded fixture")
    src = p.add_mutually_exclusive_group()  # one of --device, --livelink, --replay, --recover (capture.cli checks)
    p.add_argument("--device", metavar="auto|ID", help="an attached OAK camera; with --livelink: only this device id's packets")
    src.add_argument("--livelink", action="store_true", help="the Live Link Face app's stream (UDP) with host audio")
    src.add_argument("--replay", metavar="FIXTURE_DIR", help="a recorded take to replay through the capture pipeline")
    src.add_argument("--recover", metavar="TAKE_DIR", help="finish a take whose capture was killed")
    p.add_argument("--out", help="the session folder to write")
    p.add_argument("--seconds", type=float, help="live capture length (--device: 60; --livelink: until Ctrl-C)")
    p.add_argument("--port", type=int, default=11111, help="--livelink: UDP port the app streams to (default 11111)")
    p.add_argument("--bind", default="0.0.0.0", help="--livelink: address to listen on (default 0.0.0.0: every interface)")
    p.add_argument("--subject", metavar="NAME", help="--livelink: only the packets of this subject name (the app's)")
    p.add_argument("--realtime", action="store_true", help="replay at the recorded pace, as a live capture runs")
    p.add_argument("--subset", help="data set of the take (default: the fixture's; for --device, required with no --out)")
    p.add_argument("--actor", help="whose face (default: the fixture's, or the subset's name)")
    p.add_argument("--take", help="take name (default: the --out folder's name)")
    p.add_argument("--face-region", choices=["full", "lower", "upper"], help="which channels the solver will record")
    p.set_defaults(func=_plugin("capture.cli", "cmd_capture"))


def _add_take_parsers(sub) -> None:
    """add-take, add-takes: external exports as takes."""
    p = sub.add_parser("add-take", help="add an external export (Live Link Face, Faceshift, names + matrix...) with its audio as a take")
    p.add_argument("--solver", metavar="FILE", help="CSV (Faceshift-style, Live Link Face, or rig names as header), .npy or .npz")
    p.add_argument("--audio", metavar="FILE.wav", help="the take's audio (any rate; resampled to 44.1 kHz by align)")
    p.add_argument("--livelink", metavar="FOLDER_OR_ZIP", help="a Live Link Face take folder or export zip (instead of --solver/--audio)")
    p.add_argument("--subset", help="data set (declared in the catalog, or registered now; --livelink: default the slate)")
    p.add_argument("--take", help="take name (default: from the solver file name)")
    p.add_argument("--actor", help="whose face (default: the subset's actor, or the subset's name for a new subset)")
    p.add_argument("--rig", help="rig name: faceshift51, arkit52, one in the catalog, or a new one with --channel-names")
    p.add_argument("--channel-names", metavar="FILE", help="the rig's channel names: names .npy, text (one a line), JSON list or CSV header")
    p.add_argument("--mouth", metavar="A,B", help="a new rig's channels that open the mouth (for the audio sync check)")
    p.add_argument("--face-region", choices=["full", "lower", "upper"], help="which channels a new subset records")
    p.add_argument("--fps", type=float, help="frame rate of an export without timestamps (frame k covers [k/fps, (k+1)/fps) from the audio's start)")
    p.add_argument("--split", choices=["train", "validation", "test"], help="pin the take's split (default: drawn once, then kept)")
    p.add_argument("--audio-offset", type=float, default=0.0, metavar="S",
                   help="seconds from the export's first row to the audio's first sample (default 0: paired from the first row)")
    p.set_defaults(func=_plugin("dataset.ingest.addtake_cmd", "cmd_add_take"))

    p = sub.add_parser("add-takes", help="add every Live Link Face take folder and LiveLinkFace_*.zip under a folder")
    p.add_argument("dir", metavar="DIR", help="a day's export from the Live Link Face app")
    p.add_argument("--subset", help="data set of every take (default: each take's slate)")
    p.add_argument("--actor", help="whose face (default: the subset's actor, or the subset's name for a new subset)")
    p.add_argument("--split", choices=["train", "validation", "test"], help="pin every take's split")
    p.set_defaults(func=_plugin("dataset.ingest.livelink_take", "cmd_add_takes"))


def _add_record_parsers(sub) -> None:
    """metrics, takes, show, qa, push: what the records say, QA decisions, publishing."""
    p = sub.add_parser("metrics", help="held-out RMSE per model and set; diff against another run or git revision",
                       description="a2f metrics show [RUN]  |  a2f metrics diff OLD [NEW]: RUN, OLD and NEW are run folders "
                                   "(a workspace, or a folder holding rmse.json) or git revisions of the workspace "
                                   "(reports/rmse.json committed there); NEW defaults to the workspace. "
                                   "Example: a2f metrics diff ../yesterday --changed")
    p.add_argument("action", choices=["show", "diff"], help="show one run's figures, or diff two runs")
    p.add_argument("old", nargs="?", metavar="OLD", help="show: the run to show; diff: the run to compare with")
    p.add_argument("new", nargs="?", metavar="NEW", help="diff: the newer run (default: this workspace)")
    p.add_argument("--format", choices=["table", "md", "json"], default="table", help="output format (default: table)")
    p.add_argument("--changed", action="store_true", help="diff: only rows whose value changed")
    p.set_defaults(func=_plugin("training.metrics", "cmd_metrics"))

    p = sub.add_parser("takes", help="one row per take: rig, split, sync, QA and each stage's state, from the records",
                       description="One row per take, read from the records (never recomputed): subset, actor, rig, split, "
                                   "duration, frames, dropped frames, masked %, audio offset and its confidence z, drift, "
                                   "the QA verdict and each per-take stage's state (done, stale: why, failed: error, not run). "
                                   "Example: a2f takes --subset M1 --format csv > m1.csv")
    p.add_argument("--subset", help="only this subset's takes")
    p.add_argument("--held-back", action="store_true", help="only takes a QA gate keeps out of the shards")
    p.add_argument("--format", choices=["table", "json", "csv"], default="table", help="output format (default: table)")
    p.set_defaults(func=_plugin("dataset.views.takes", "cmd_takes"))

    p = sub.add_parser("show", help="everything known about one take (session, reports, QA, shard, models)",
                       description="Everything the records say about one take: session.json, the import and align "
                                   "reports, the QA verdict, its shard file and rows, the models trained on it and each "
                                   "stage's state; paths relative to the workspace. Example: a2f show M1/sim-003")
    p.add_argument("take", metavar="TAKE", help="SUBSET/TAKE, as `a2f takes` lists it")
    p.add_argument("--format", choices=["yaml", "json"], default="yaml", help="output format (default: yaml)")
    p.set_defaults(func=_plugin("dataset.views.show", "cmd_show"))

    p = sub.add_parser("qa", help="let a take through failed QA gates (accept) or undo that (revoke)",
                       description="a2f qa accept TAKE... --reason TEXT [--gate GATE]: record in params.yaml's qa.accept "
                                   "that these takes may pass the named gates (default: those they fail now); the next "
                                   "`a2f run` reruns qa and shard only. a2f qa revoke TAKE...: apply the gates again. "
                                   "Example: a2f qa accept F2/t07 --gate max_offset_s --reason 'offset checked by ear'")
    p.add_argument("action", choices=["accept", "revoke"], help="accept: let takes through; revoke: undo that")
    p.add_argument("takes", nargs="+", metavar="TAKE", help="SUBSET/TAKE, as `a2f takes` lists it")
    p.add_argument("--gate", action="append", help="a gate to let through (repeatable; all: every gate)")
    p.add_argument("--reason", help="why (required for accept; recorded with your user name and the date)")
    p.set_defaults(func=_plugin("dataset.qa.accept", "cmd_qa"))

    p = sub.add_parser("push", help="publish shards and models to an S3 remote (parts first, the manifest last)")
    p.add_argument("--remote", help="a remote of params.yaml's `remotes:` (default: A2F_REMOTE, else the first)")
    p.add_argument("--only", choices=["shards", "models"], help="push only these")
    p.set_defaults(func=_plugin("dataset.shards.remote", "cmd_push"))


def _add_attach_parser(sub) -> None:
    """attach-solver: a face solver's export onto a captured take."""
    p = sub.add_parser("attach-solver", help="attach a face solver's export to a captured take (live or replayed)")
    p.add_argument("take", metavar="TAKE_DIR", help="the take folder (e.g. raw/M2/t1)")
    p.add_argument("file", metavar="FILE", help="the export: Faceshift-style or Live Link CSV, .npy or .npz")
    p.add_argument("--clock", choices=["video", "capture"], default="video",
                   help="video: the export's first frame is the take's first video frame (a solver run on the recording); "
                        "capture: its times are capture-clock seconds already")
    p.add_argument("--offset", type=float, default=0.0, metavar="S", help="seconds added to the export's times after --clock")
    p.add_argument("--fps", type=float, help="frame rate of an export without timestamps (default: the take's)")
    p.add_argument("--rig", help="the export's rig (default: the take's)")
    p.add_argument("--channel-names", metavar="FILE", help="channel names of a matrix export (a rig of its own)")
    p.add_argument("--replace", action="store_true", help="swap an export the take already has")
    p.set_defaults(func=_plugin("dataset.ingest.attach", "cmd_attach_solver"))


def _add_model_parsers(sub) -> None:
    """train, infer, export: the networks; preview: a take as video."""
    p = sub.add_parser("train", help="train one network on the workspace's shards (resumable)")
    p.add_argument("--model", choices=["bilstm_attn", "lstm", "facegood"], default="bilstm_attn",
                   help="network kind (default: the paper's; facegood reads the shards' lpc column)")
    p.add_argument("--hidden", type=int, default=256,
                   help="LSTM width per direction (the paper: 128, 256, 512); facegood: its dense width (FACEGOOD's: 150)")
    p.add_argument("--subsets", default="F1,F2,F3,F4", help="comma-separated subsets of one actor to train on")
    p.add_argument("--profile", help="training profile in params.yaml (default: train.profile)")
    p.add_argument("--shards", help="shard dataset (default: WORKSPACE/shards)")
    p.add_argument("--out", help="checkpoint folder (default: models/<actor>/<model>_<hidden>)")
    p.add_argument("--epochs", type=int, help="override the profile's epochs")
    p.add_argument("--lr", type=float, help="override the profile's Adam learning rate")
    p.add_argument("--threads", type=int, help="torch CPU threads")
    p.add_argument("--seed", type=int, help="override the profile's seed")
    p.add_argument("--max-runs", type=int, help="runs per epoch (0: all)")
    p.set_defaults(func=_plugin("training.cli", "cmd_train"))

    p = sub.add_parser("infer", help="animate from audio alone with a trained checkpoint")
    p.add_argument("audio", metavar="AUDIO", nargs="?", help="a WAV file of speech (none with --mic)")
    p.add_argument("--checkpoint", required=True, metavar="CKPT", help="a trained model (models/ACTOR/MODEL/best.pt)")
    p.add_argument("-o", metavar="OUT", help="the animation file to write (optional with --livelink-udp)")
    p.add_argument("--format", choices=["faceshift", "livelink", "csv", "json"], default="faceshift",
                   help="faceshift: Faceshift-style CSV with the rig's names (0-100); livelink: Live Link Face CSV (ARKit rigs); "
                        "csv: the rig's names as header, its own scale; json")
    p.add_argument("--stream", action="store_true", help="chunks in, frames out, as live audio would arrive")
    p.add_argument("--chunk-ms", type=float, help="--stream: audio per chunk (default 100; 10 with --livelink-udp)")
    p.add_argument("--livelink-udp", metavar="HOST:PORT", help="--stream: send the frames live to Unreal's Live Link "
                   "plugin (Live Link Face packets, 60 FPS, paced by the audio clock; ARKit rigs)")
    p.add_argument("--subject", default="a2f", help="--livelink-udp: the subject name Unreal lists (default a2f)")
    p.add_argument("--mic", action="store_true", help="--livelink-udp: the microphone instead of AUDIO (Ctrl-C stops)")
    p.add_argument("--precision", choices=["fp32", "bf16"], default="fp32",
                   help="bf16: the network under bfloat16 autocast (about 1.6x faster on CPUs with AMX or AVX-512 "
                        "BF16; RMSE within 1e-5 on held-out takes, bench/inference.py; a CPU without AVX-512 runs fp32, saying so)")
    p.set_defaults(func=_plugin("training.infer_cmd", "cmd_infer"))

    p = sub.add_parser("export", help="export a bilstm_attn checkpoint to ONNX (checked with onnxruntime)")
    p.add_argument("--checkpoint", required=True, metavar="CKPT", help="a trained bilstm_attn checkpoint")
    p.add_argument("-o", required=True, metavar="OUT.onnx", help="the ONNX file to write")
    p.set_defaults(func=_plugin("training.export", "cmd_export"))

    p = sub.add_parser("preview", help="render a take as video: RGB, depth, curves, audio")
    p.add_argument("take", metavar="TAKE_DIR", help="a session folder (raw/SUBSET/TAKE) or an aligned take")
    p.add_argument("-o", required=True, metavar="OUT.mp4", help="the video to write")
    p.set_defaults(func=_plugin("capture.cli", "cmd_preview"))


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = _Parser(prog="a2f", description="Facial-capture sessions to speech-driven face animation.",
                     formatter_class=argparse.RawDescriptionHelpFormatter,
                     epilog="exit codes: 0 done; 1 a stage failed; 2 bad input or usage (nothing ran); 3 the workspace is "
                            "held by another run;\n  130 interrupted (previous outputs kept)\n"
                            "example:\n  a2f init studio && a2f -C studio run -j 2 && a2f -C studio takes")
    parser.add_argument("-C", metavar="WORKSPACE", default=".", help="workspace folder (default: current folder)")
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in (_add_pipeline_parsers, _add_capture_parsers, _add_take_parsers, _add_record_parsers, _add_attach_parser,
                _add_model_parsers):
        add(sub)
    _examples(sub)
    return parser


EXAMPLES = {  # one per command, shown at the end of its --help
    "init": "a2f init studio && cd studio && a2f run -j 2",
    "run": "a2f run -j 2                 # everything stale, two CPUs\n  a2f run align@M1/t07 --single  # one item",
    "status": "a2f status shard             # what would rerun up to the shards, and why",
    "dag": "a2f dag --mermaid > pipeline.mmd",
    "params": "a2f params --set align.max_gap_frames=5",
    "simulate": "a2f simulate raw --subsets F1,M1 --minutes 2 --video none",
    "capture": "a2f capture --replay fixtures/F1/sim-000 --out raw/F1/sim-000",
    "add-take": "a2f add-take --solver take07.csv --audio take07.wav --subset M1 --take t07",
    "add-takes": "a2f add-takes ~/Downloads/LiveLinkFace-2026-12-19",
    "metrics": "a2f metrics diff HEAD~1 --changed",
    "takes": "a2f takes --subset M1 --format csv > m1.csv",
    "show": "a2f show M1/sim-003",
    "qa": "a2f qa accept F2/t07 --gate max_offset_s --reason 'offset checked by ear'",
    "push": "a2f push --remote team --only shards",
    "attach-solver": "a2f attach-solver raw/M2/t1 solver_export.csv --clock video",
    "train": "a2f train --subsets M1,M2 --hidden 256 --profile paper",
    "infer": "a2f infer speech.wav --checkpoint models/M/bilstm_attn_256/best.pt -o speech.csv",
    "export": "a2f export --checkpoint models/M/bilstm_attn_256/best.pt -o m256.onnx",
    "preview": "a2f preview raw/F1/sim-000 -o f1.mp4",
}


def _examples(sub) -> None:
    import textwrap

    for name, parser in sub.choices.items():
        parser.formatter_class = argparse.RawDescriptionHelpFormatter
        if parser.description:
            parser.description = textwrap.fill(parser.description, 100)
        parser.epilog = f"example:\n  {EXAMPLES[name]}"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `a2f` console script."""
    parser = build_parser()
    if "_ARGCOMPLETE" in os.environ:  # shell completion (pip install argcomplete; see docs/reference/index.md)
        try:
            import argcomplete

            argcomplete.autocomplete(parser)
        except ImportError:
            pass
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except UserError as exc:
        print(f"a2f: error: {one_line(exc)}", file=sys.stderr)
        return exc.code
    except InputError as exc:  # bad input found by a package's reader: named in one line
        print(f"a2f: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("a2f: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == "__main__":
    sys.exit(main())
