"""The hostile-names campaign: names with '/', '..', '$', '|', ',', quotes, markup, control and bidi characters put
where a2f takes a name (rig channels, subsets, actors, takes, QA reasons, stage names and item keys), each ending
refused in one line (non-zero exit, no traceback, the workspace unchanged) or carried intact through every output:
CSV (read back with the csv module and a2f's importer), JSON, Markdown (rendered, its tables' cells read back),
HTML (html.parser), the PNG written and the log. bench/hostile_names.py runs it all; the tests a short version.
"""

from __future__ import annotations

import csv
import hashlib
import html.parser
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dag.escape import file_part, visible
from tests.conftest import a2f
from tests.rig_takes import NAMES, write_take

HOSTILE = {
    "slash": "a/b", "dotdot": "..", "up_path": "../../outside/x", "math": "$\\frac{1}$", "dollars": "a$b$c",
    "pipe": "a|b", "comma": "a,b", "dquote": 'say "hi"', "squote": "it's", "script": "<script>alert(1)</script>",
    "markdown": "*b* _i_ `c` [l](u) ~~s~~ # h", "entity": "&amp;lt;", "backslash": "a\\b\\|", "newline": "a\nb",
    "cr": "a\rb", "tab": "a\tb", "nul": "a\x00b", "del": "a\x7fb", "bidi": "abc\u202edef", "line_sep": "a\u2028b",
    "unicode": "Mund_ö_口", "space": "a b", "dash": "-rf", "shell": "$(touch pwned)",
}
KEEP = ("markdown", "script", "math", "pipe", "comma", "bidi", "newline", "slash")  # the short version's names
TAGS_OURS = {"h1", "h2", "h3", "p", "table", "thead", "tbody", "tr", "th", "td", "strong", "ul", "li"}  # rmse.md's markup


@dataclass
class Outcome:
    """One name at one place: refused, carried (intact in every output) or broken (what broke)."""

    place: str
    case: str
    result: str
    detail: str = ""


def snapshot(root: Path) -> dict[str, str]:
    """Every path under `root` with its content's hash (folders and links too) but a2f's own state folder (.a2f/:
    locks, caches): to tell that a command changed nothing."""
    out = {}
    for dirpath, dirs, files in os.walk(root):
        dirs[:] = [d for d in dirs if d != ".a2f"]
        for name in dirs + files:
            p = Path(dirpath) / name
            rel = p.relative_to(root).as_posix()
            if p.is_symlink():
                out[rel] = "link:" + os.readlink(p)
            elif p.is_file():
                out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
            else:
                out[rel] = "dir"
    return out


def refusal_problem(proc, before: dict, after: dict) -> str | None:
    """Why a refused command was not a clean one-line refusal (None when it was)."""
    err = proc.stderr.strip()
    if proc.returncode == 0:
        return "exit 0"
    if "Traceback" in err or len(err.splitlines()) != 1 or not err.startswith("a2f") or "error:" not in err:
        return f"not one a2f line: {err[-200:]!r}"
    if not err.isprintable():
        return f"unprintable characters in the message: {err!r}"
    if before != after:
        changed = sorted(set(before.items()) ^ set(after.items()))
        return f"partial output: {changed[:3]}"
    return None


class Page(html.parser.HTMLParser):
    """An HTML document's tables (rows of (tag, text, attrs) cells), every start tag and every script's text."""

    def __init__(self, text: str) -> None:
        super().__init__(convert_charrefs=True)
        self.tables: list[list[list[tuple[str, str, dict]]]] = []
        self.tags: list[str] = []
        self.scripts: list[str] = []
        self._cell: list | None = None
        self._in_script = False
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        if tag == "table":
            self.tables.append([])
        elif tag == "tr" and self.tables:
            self.tables[-1].append([])
        elif tag in ("td", "th") and self.tables and self.tables[-1]:
            self._cell = [tag, "", dict(attrs)]
        elif tag == "script":
            self._in_script = True
            self.scripts.append("")

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append(tuple(self._cell))
            self._cell = None
        elif tag == "script":
            self._in_script = False

    def handle_data(self, data):
        if self._in_script:
            self.scripts[-1] += data
        elif self._cell is not None:
            self._cell[1] += data

    def column(self, table: int, col: int = 0) -> list[str]:
        """The text of one column's cells (headers included), whitespace-trimmed."""
        return [row[col][1].strip() for row in self.tables[table] if len(row) > col]

    def table(self, first_header: str) -> int:
        """The index of the first table whose first header cell reads `first_header`."""
        return next(i for i, t in enumerate(self.tables) if t and t[0] and t[0][0][1].strip() == first_header)


def markdown_page(text: str) -> Page:
    """rmse.md rendered as GitHub renders tables (markdown-it, CommonMark + tables), parsed back."""
    from markdown_it import MarkdownIt

    return Page(MarkdownIt("commonmark").enable(["table", "strikethrough"]).render(text))


def table_problems(page: Page) -> list[str]:
    """Rows whose cell count differs from their table's header."""
    bad = []
    for i, table in enumerate(page.tables):
        widths = {len(r) for r in table}
        if len(widths) > 1:
            bad.append(f"table {i + 1}: rows of {sorted(widths)} cells")
    return bad


def csv_problems(path: Path, header: list[str]) -> list[str]:
    """A CSV whose header, read back with the csv module, is not `header`, or whose rows differ from it in length."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    bad = [] if rows and rows[0] == header else [f"{path.name}: header read back as {rows[0][:4] if rows else None}..."]
    widths = {len(r) for r in rows}
    return bad + ([f"{path.name}: rows of {sorted(widths)} fields"] if len(widths) > 1 else [])


def png_problems(path: Path) -> list[str]:
    """A plot that is missing or does not decode as a drawn PNG."""
    from PIL import Image

    if not path.is_file():
        return [f"{path.name}: not written"]
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        px = np.asarray(im.convert("L"))
    return [] if px.std() > 5 else [f"{path.name}: blank"]


# ---- places where a name comes from the command line ----------------------------------------------------------------

def _add_take(ws: Path, src: Path, subset: str, take: str, rig: str, extra: tuple[str, ...] = ()):
    return a2f(ws, "add-take", "--solver", str(src / "values.npy"), "--channel-names", str(src / "names.npy"),
               "--audio", str(src / "audio.wav"), "--rig", rig, "--fps", "30", f"--subset={subset}", f"--take={take}", *extra)


def label_cases(tmp: Path, names: dict[str, str]) -> list[Outcome]:
    """--subset, --actor and --take of add-take: refused in one line (a name is one folder name), or a take placed
    whose session.json holds the name exactly."""
    ws = tmp / "labels"
    a2f(tmp, "init", str(ws), "--no-simulator", check=True)
    src = tmp / "labels-src"
    write_take(src, 0)
    out = []
    for i, (case, name) in enumerate(names.items()):
        if "\x00" in name:  # no command line can hold a NUL
            continue
        for flag in ("--subset", "--actor", "--take"):
            vals = {"--subset": f"S{i}", "--actor": f"A{i}", "--take": "t"} | {flag: name}
            before = snapshot(ws)
            proc = _add_take(ws, src, vals["--subset"], vals["--take"], "toy6", (f"--actor={vals['--actor']}",))
            if proc.returncode != 0:
                why = refusal_problem(proc, before, snapshot(ws))
                out.append(Outcome(f"add-take {flag}", case, "broken" if why else "refused", why or proc.stderr.strip()))
                continue
            doc = json.loads((ws / "raw" / vals["--subset"] / vals["--take"] / "session.json").read_text())
            key = {"--subset": "subset", "--actor": "actor", "--take": "take_id"}[flag]
            ok = doc.get(key) == name
            out.append(Outcome(f"add-take {flag}", case, "carried" if ok else "broken", "" if ok else f"session.json {key}={doc.get(key)!r}"))
    return out


def channel_cases(tmp: Path, names: dict[str, str]) -> tuple[list[Outcome], list[str]]:
    """A rig channel named hostilely (add-take --channel-names): refused in one line, or kept exactly in the take's
    rig.json; returns the outcomes and the names accepted."""
    ws = tmp / "channels"
    a2f(tmp, "init", str(ws), "--no-simulator", check=True)
    out, kept = [], []
    for i, (case, name) in enumerate(names.items()):
        chans = [NAMES[0], name, *NAMES[2:]]
        src = tmp / f"chan-src{i}"
        write_take(src, i, names=chans)
        before = snapshot(ws)
        proc = _add_take(ws, src, f"C{i}", "t", f"rig{i}")
        if proc.returncode != 0:
            why = refusal_problem(proc, before, snapshot(ws))
            out.append(Outcome("rig channel (add-take)", case, "broken" if why else "refused", why or proc.stderr.strip()))
            continue
        rig = json.loads((ws / "raw" / f"C{i}" / "t" / "rig.json").read_text())
        stored = rig["channels"][1] if len(rig["channels"]) == len(chans) else None
        ok = stored == name.strip()
        out.append(Outcome("rig channel (add-take)", case, "carried" if ok else "broken", "" if ok else f"rig.json has {stored!r}"))
        if ok:
            kept.append(name.strip())
    return out, kept


def reason_cases(tmp: Path, names: dict[str, str]) -> list[Outcome]:
    """`a2f qa accept TAKE --reason R`: refused in one line, or recorded in params.yaml exactly (read back with YAML)."""
    import yaml

    ws = tmp / "reasons"
    a2f(tmp, "init", str(ws), "--no-simulator", check=True)
    src = tmp / "reason-src"
    write_take(src, 0)
    _add_take(ws, src, "R1", "t", "toy6").check_returncode()
    out = []
    for case, reason in names.items():
        if "\x00" in reason:  # no command line can hold a NUL
            continue
        before = snapshot(ws)
        proc = a2f(ws, "qa", "accept", "R1/t", "--gate", "all", f"--reason={reason}")
        if proc.returncode != 0:
            why = refusal_problem(proc, before, snapshot(ws))
            out.append(Outcome("qa accept --reason", case, "broken" if why else "refused", why or proc.stderr.strip()))
            continue
        try:
            doc = yaml.safe_load((ws / "params.yaml").read_text(encoding="utf-8"))
            got = ((doc.get("qa") or {}).get("accept") or {}).get("R1/t", {}).get("reason")
        except Exception as exc:  # noqa: BLE001 - whatever breaks the read-back is the finding
            got = f"<params.yaml unreadable: {type(exc).__name__}>"
        again = a2f(ws, "qa", "revoke", "R1/t")  # the next command still reads the file
        ok = got == reason and again.returncode == 0
        out.append(Outcome("qa accept --reason", case, "carried" if ok else "broken",
                           "" if ok else f"read back {got!r}; revoke exit {again.returncode}: {again.stderr.strip()[-120:]}"))
    return out


def stage_cases(tmp: Path, names: dict[str, str]) -> list[Outcome]:
    """A dvc.yaml stage named hostilely and a foreach item key: refused in one line, or run with its log inside logs/
    and nothing written outside the workspace."""
    out = []
    for i, (case, name) in enumerate(names.items()):
        for what in ("stage", "item key"):
            box = tmp / f"stage{i}-{'s' if what == 'stage' else 'k'}"
            ws = box / "a" / "b" / "ws"
            ws.mkdir(parents=True)
            (ws / ".dvc").mkdir()
            if what == "stage":
                doc = {"stages": {name: {"cmd": "echo ran > ran.txt", "outs": ["ran.txt"]}}}
            else:
                doc = {"stages": {"s": {"foreach": [name], "do": {"cmd": "echo ran > ran.txt", "outs": ["ran.txt"]}}}}
            (ws / "dvc.yaml").write_text(json.dumps(doc), encoding="utf-8")  # JSON is YAML: every character as given
            before = snapshot(box)
            proc = a2f(ws, "run", timeout=120)
            after = snapshot(box)
            outside = sorted(p for p in after if p not in before and p != "a/b/ws" and not p.startswith("a/b/ws/"))
            if proc.returncode != 0:
                snap_ws = {k: v for k, v in before.items() if k.startswith("a/b/ws")}
                why = refusal_problem(proc, snap_ws, {k: v for k, v in after.items() if k.startswith("a/b/ws")})
                if outside:
                    why = f"wrote outside the workspace: {outside}"
                out.append(Outcome(f"dvc.yaml {what}", case, "broken" if why else "refused", why or proc.stderr.strip()))
                continue
            logs = [p[len("a/b/ws/logs/"):] for p in after if p.startswith("a/b/ws/logs/") and p not in before]
            status = a2f(ws, "status", timeout=60)
            said = proc.stdout + proc.stderr + status.stdout + status.stderr
            bad = [f"wrote outside the workspace: {outside}"] if outside else []
            bad += [] if any(p.endswith(".log") for p in logs) else ["no log under logs/"]
            bad += [f"log path {p!r} is not one file name in logs/" for p in logs if "/" in p or not p.isprintable()]
            bad += [] if said.replace("\n", "").isprintable() else ["raw control or bidi characters in run/status output"]
            bad += [] if visible(name) in said else ["the name is not shown as itself in run/status output"]
            bad += [] if (ws / "ran.txt").is_file() else ["the stage's output is missing"]
            out.append(Outcome(f"dvc.yaml {what}", case, "broken" if bad else "carried", "; ".join(bad)))
    return out


# ---- the outputs a name reaches: reports (Markdown, HTML, plots) and a2f infer's files -------------------------------

def _report(labels: list[str], channels: list[str]) -> tuple[dict, dict, dict]:
    """An evaluation report in evaluate()'s shape whose subsets, takes, model keys and channels are the names given,
    with its shards manifest and QA verdicts."""
    subsets = [f"S{i}{n}" for i, n in enumerate(labels)]
    takes = [f"{s}/{n}" for s, n in zip(subsets, labels)]
    real = {"mean_pose": {s: 0.2 + 0.001 * i for i, s in enumerate(subsets)}, "bilstm_attn_32": {s: 0.1 for s in subsets}}
    for row in real.values():
        row["mean"] = float(np.mean(list(row.values())))
    per_channel = {k: {subsets[0]: {c: 0.5 - 0.01 * j for j, c in enumerate(channels)}} for k in real}  # the page's 12: the first
    manifest = {"rows": {s: {"train": 300, "test": 300} for s in subsets}, "subsets": {s: {"actor": n, "rig": n}
                                                                                      for s, n in zip(subsets, labels)},
                "files": {f"f{i}": {"take": t, "split": "test"} for i, t in enumerate(takes)}}
    measures = {"frames": 300, "masked_fraction": 0.5, "dropped_fraction": 0.0, "offset_s": 0.01, "offset_z": 9.0, "drift_ppm": 3.0}
    qa_doc = {"gates": {}, "takes": {t: {"passed": i % 2 == 0, "measures": measures,
                                         "failed": [{"gate": "max_masked_fraction", "reason": labels[i], "accepted": i % 2 == 0}],
                                         "accepted": {"gates": ["all"], "reason": labels[i]} if i % 2 == 0 else None}
                                     for i, t in enumerate(takes)}}
    report = {"models": {}, "real": real, "per_channel": per_channel, "splits": {s: {"test": [t]} for s, t in zip(subsets, takes)},
              "pinned": takes[:1], "external": {subsets[0]: {f"{labels[0]}/mean_pose": 0.3}}}
    return report, manifest, qa_doc


def _kept(subset: str, take: str, channels: list[str]) -> dict:
    from capture.rigs import make
    from dataset.shards.loader import TakeArrays

    rng = np.random.default_rng(0)
    n, w = 120, len(channels)
    targets = (50 + 40 * np.sin(np.arange(n)[:, None] / 7 + np.arange(w))).astype(np.float32)
    take_arrays = TakeArrays(take, subset, rng.normal(size=(n, 39)).astype(np.float32), targets, np.ones((n, w), bool),
                             np.ones(n, bool))
    rig = make("hostile", channels, regions=["lower"] * w)
    return {subset: {"take": take_arrays, "rig": rig, "preds": {"mean_pose": np.full((n, w), 0.5, np.float32)}}}


def report_cases(tmp: Path, names: dict[str, str], channels: list[str]) -> list[Outcome]:
    """rmse.md, index.html and the plots of a report holding the names (as subsets, takes, actors, models' actors, QA
    reasons) and the accepted channel names: each read back and compared."""
    from training import report as R, site

    out_dir = tmp / "reports"
    out_dir.mkdir()
    labels = list(names.values())
    report, manifest, qa_doc = _report(labels, channels)
    subsets = list(report["real"]["mean_pose"])[:-1]
    takes = [f"{s}/{n}" for s, n in zip(subsets, labels)]
    out = []
    try:
        md = markdown_page(R.markdown(report))
        R.plots(report, _kept(subsets[0], takes[0], channels), out_dir / "no-models", out_dir)
        page_text = site.page(out_dir, report, manifest, qa_doc)
        page = Page(page_text)
    except Exception as exc:  # noqa: BLE001 - a writer that fails on a name is the finding
        return [Outcome("reports", "all", "broken", f"{type(exc).__name__}: {str(exc)[:200]}")]
    md_bad, page_bad = table_problems(md), table_problems(page)
    md_bad += [f"markup from a name: <{t}>" for t in sorted(set(md.tags) - TAGS_OURS)]
    page_bad += [f"{len(page.scripts)} scripts"] if len(page.scripts) != 1 or page.scripts[0] != site.SORT_JS else []
    page_bad += [] if page_text.replace("\n", "").isprintable() else ["raw control or bidi characters in the page"]
    png_bad = png_problems(out_dir / "rmse_real.png") + png_problems(out_dir / f"curves_{file_part(subsets[0])}.png")
    md_heads = [c[1].strip() for c in md.tables[0][0]]  # the real-speech table: a column per set
    chan_md = [c for i in range(len(md.tables)) for c in md.column(i)]
    first = [c for i in range(len(page.tables)) for c in page.column(i)]
    overview, qa_table = page.table("subset"), page.table("take")
    actors, titles = page.column(overview, 1), [row[3][2].get("title", "") for row in page.tables[qa_table][1:]]
    for i, (case, name) in enumerate(names.items()):
        v = visible(name)
        miss = [] if visible(subsets[i]) in md_heads else ["rmse.md: set column"]
        miss += [] if visible(subsets[i]) in first else ["index.html: subset row"]
        miss += [] if v in actors else ["index.html: actor cell"]
        miss += [] if visible(takes[i]) in first else ["index.html: take row"]
        miss += [] if (f"{v}; accepted: {v}" if i % 2 == 0 else v) in titles else ["index.html: QA reasons"]
        bad = md_bad + page_bad + png_bad + miss
        out.append(Outcome("reports (rmse.md, index.html, plots)", case, "broken" if bad else "carried", "; ".join(bad)))
    for j, c in enumerate(channels):
        case = next((k for k, n in names.items() if n.strip() == c), c)
        bad = [] if visible(c) in chan_md else ["rmse.md: channel row"]
        bad += [] if j >= 12 or visible(c) in first else ["index.html: channel row"]
        out.append(Outcome("channel in reports", case, "broken" if bad else "carried", "; ".join(bad)))
    return out


def checkpoint(path: Path, channels: list[str]) -> Path:
    """An untrained LSTM checkpoint on a rig of these channel names, as training writes one (formats, not skill)."""
    import torch

    from capture.rigs import make
    from dataset.features.mfcc import FeatureParams
    from training import checkpoint as ckpt
    from training.models.nets import build

    torch.manual_seed(0)
    rig = make("hostile", channels)
    net = build("lstm", 39, 4, rig.width)
    ckpt.save(path, {"config": {"hidden": 4, "dropout": 0.0}, "kind": "lstm", "model": net.state_dict(),
                     "feat_mean": torch.zeros(39), "feat_std": torch.ones(39), "rig": rig.to_dict(),
                     "features": asdict(FeatureParams()) | {"window_frames": 16}})
    return path


def infer_cases(tmp: Path, channels: list[str], names: dict[str, str]) -> list[Outcome]:
    """`a2f infer` of a rig with these channel names in every format: the CSVs read back with the csv module and
    a2f's own importer, the JSON parsed; each name one column."""
    from capture.rigs import make
    from capture.solver_csv import header
    from dataset.ingest.importer import read_export

    if not channels:
        return []
    ck = checkpoint(tmp / "hostile.pt", channels)
    _, _, audio = write_take(tmp / "infer-src", 0, seconds=2.0)
    rig = make("hostile", channels)
    bad: list[str] = []
    for fmt in ("faceshift", "csv", "json"):
        dest = tmp / f"anim-{fmt}.{'json' if fmt == 'json' else 'csv'}"
        proc = a2f(tmp, "infer", str(audio), "--checkpoint", str(ck), "-o", str(dest), "--format", fmt)
        if proc.returncode != 0:
            bad.append(f"{fmt}: exit {proc.returncode}: {proc.stderr.strip()[-160:]}")
            continue
        if fmt == "json":
            doc = json.loads(dest.read_text(encoding="utf-8"))
            bad += [] if doc["channels"] == channels else ["json: channels differ"]
            continue
        bad += csv_problems(dest, header(channels) if fmt == "faceshift" else channels)
        try:
            _, rep = read_export(dest, rig=rig, fps=None if fmt == "faceshift" else 30)
            bad += [] if rep.channels_present == channels else [f"{fmt}: importer found {rep.channels_present[:3]}..."]
        except Exception as exc:  # noqa: BLE001 - the importer refusing our own export is the finding
            bad.append(f"{fmt}: importer: {type(exc).__name__}: {str(exc)[:160]}")
    result = "broken" if bad else "carried"
    return [Outcome("a2f infer (faceshift, csv, json)", next((k for k, n in names.items() if n.strip() == c), c), result,
                    "; ".join(bad)) for c in channels]


PIPELINE_CHANNELS = ["jaw_drop", "$\\frac{1}$", "a,b|c \"q\"", "<script>x</script>", "brow_up_l", "*cheek*_puff"]


def pipeline_case(tmp: Path) -> list[Outcome]:
    """The whole pipeline (`a2f run`: import to evaluate, the mean pose only) on a rig whose channels are hostile
    names: the evaluate stage writes rmse.md, index.html and the plots, each channel carried intact (the two after
    jaw_drop move, so they are plotted)."""
    ws = tmp / "pipeline"
    a2f(tmp, "init", str(ws), "--no-simulator", check=True)
    params = (ws / "params.yaml").read_text(encoding="utf-8")
    assert "\n  models: []\n" in params
    (ws / "params.yaml").write_text(params.replace("\n  models: []\n", "\n  models: [T1/mean_pose]\n"), encoding="utf-8")
    for i in range(4):
        src = tmp / f"pipe-src{i}"
        write_take(src, i, names=PIPELINE_CHANNELS)
        _add_take(ws, src, "T1", f"t{i}", "hostile6", ("--mouth", "jaw_drop")).check_returncode()
    proc = a2f(ws, "run", "-j", "2", timeout=1800)
    reports = ws / "reports"
    bad = [] if proc.returncode == 0 else [f"a2f run exit {proc.returncode}: {proc.stderr.strip()[-200:]}"]
    if not bad:
        md = markdown_page((reports / "rmse.md").read_text(encoding="utf-8"))
        page = Page((reports / "index.html").read_text(encoding="utf-8"))
        chan_md = [c for i in range(len(md.tables)) for c in md.column(i)]
        chan_html = [c for i in range(len(page.tables)) for c in page.column(i)]
        bad += table_problems(md) + table_problems(page) + png_problems(reports / "curves_T1.png")
        bad += [f"markup from a name in rmse.md: <{t}>" for t in sorted(set(md.tags) - TAGS_OURS)]
        bad += [] if len(page.scripts) == 1 else [f"{len(page.scripts)} scripts in index.html"]
        moving = json.loads((reports / "rmse.json").read_text())["per_channel"]["mean_pose"]["T1"]
        bad += [f"channel {c!r} missing from rmse.md or index.html" for c in moving
                if visible(c) not in chan_md or visible(c) not in chan_html]
        bad += [] if set(moving) >= set(PIPELINE_CHANNELS[1:3]) else [f"the hostile channels do not move: {sorted(moving)}"]
    return [Outcome("a2f run to reports (rig channels)", c, "broken" if bad else "carried", "; ".join(bad))
            for c in PIPELINE_CHANNELS if not c.replace("_", "").isalnum()]


PLACES = ("labels", "channels", "reasons", "stages", "reports", "infer", "pipeline")


def campaign(tmp: Path, names: dict[str, str] | None = None, places: tuple[str, ...] = PLACES) -> list[Outcome]:
    """Every place with every name; the outcomes."""
    names = names or HOSTILE
    out: list[Outcome] = []
    if "labels" in places:
        out += label_cases(tmp, names)
    chan_out, kept = channel_cases(tmp, names)
    if "channels" in places:
        out += chan_out
    if "reasons" in places:
        out += reason_cases(tmp, names)
    if "stages" in places:
        out += stage_cases(tmp, names)
    if "reports" in places:
        out += report_cases(tmp, names, kept)
    if "infer" in places:
        out += infer_cases(tmp, kept, names)
    if "pipeline" in places:
        out += pipeline_case(tmp)
    return out
