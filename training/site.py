"""reports/index.html: one self-contained page (inline CSS, JS and images, no network) a team opens every day."""

from __future__ import annotations

import base64
import io
from pathlib import Path
from typing import Any

from dag.escape import html_text as _e  # every user string on the page goes through it

from .tables import MOTION_STD, PAPER_TABLE1, SETS, label, leads, row_order

FPS = 30.0
STYLE = """
body{font:14px/1.45 system-ui,-apple-system,'Segoe UI',sans-serif;margin:0;color:#1d2430;background:#f5f6f8}
header{background:#1d2430;color:#fff;padding:18px 28px}header h1{margin:0;font-size:22px}header p{margin:4px 0 0;color:#c9d1dc}
nav{padding:6px 28px;background:#e8ebf0;position:sticky;top:0;z-index:2}nav a{margin-right:14px;color:#234;text-decoration:none}
main{padding:8px 28px 40px;max-width:1400px}section{background:#fff;border-radius:8px;padding:14px 18px;margin:14px 0;
box-shadow:0 1px 3px #0002}h2{margin:0 0 10px;font-size:18px}
.cards{display:flex;gap:12px;flex-wrap:wrap}.card{background:#fff;border-radius:8px;padding:10px 16px;box-shadow:0 1px 3px #0002;
min-width:120px}.card b{display:block;font-size:22px}.card.bad b{color:#b3261e}
table{border-collapse:collapse;margin:6px 0;font-variant-numeric:tabular-nums}td:first-child{white-space:nowrap}th,td{padding:3px 9px;border-bottom:1px solid #e3e6ea;
text-align:right}th:first-child,td:first-child{text-align:left}th{background:#f0f2f5;position:sticky;top:34px}
table.sortable th{cursor:pointer}table.sortable th:hover{background:#dde3ea}tr.held td:first-child{border-left:4px solid #b3261e}
td.verdict{text-align:left}td.fail{background:#fbe0de;color:#8c1d18;font-weight:600}td.ok{color:#1e6b34}td.acc{background:#fff4d6}.best{font-weight:700;color:#1e6b34}
img{max-width:100%;height:auto}.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(420px,1fr));gap:10px}
small,.note{color:#5b6573}video{max-width:100%;background:#000}details{margin:6px 0}
"""
SORT_JS = """
document.querySelectorAll('table.sortable').forEach(function(t){
  t.querySelectorAll('th').forEach(function(th,i){th.addEventListener('click',function(){
    var body=t.tBodies[0],rows=Array.prototype.slice.call(body.rows),asc=th.getAttribute('data-dir')!=='asc';
    th.setAttribute('data-dir',asc?'asc':'desc');
    rows.sort(function(a,b){var x=a.cells[i].getAttribute('data-v')||a.cells[i].textContent,
      y=b.cells[i].getAttribute('data-v')||b.cells[i].textContent,nx=parseFloat(x),ny=parseFloat(y);
      var c=(!isNaN(nx)&&!isNaN(ny))?nx-ny:x.localeCompare(y);return asc?c:-c;});
    rows.forEach(function(r){body.appendChild(r);});});});});
"""
GATE_CELLS = {"min_offset_z": "z", "max_offset_s": "offset", "max_masked_fraction": "masked",
              "max_dropped_fraction": "dropped", "max_drift_ppm": "drift"}


def _img(data: bytes, alt: str, mime: str = "image/png") -> str:
    return f'<img alt="{_e(alt)}" src="data:{mime};base64,{base64.b64encode(data).decode()}">'


def _png_file(path: Path, alt: str) -> str:
    return _img(path.read_bytes(), alt) if path.is_file() else ""


def _fig_png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    return buf.getvalue()


def overview(manifest: dict, verdicts: dict) -> str:
    """Hours per subset and split, per rig, and held-back hours."""
    rows = manifest.get("rows") or {}
    roles = ("train", "validation", "test")
    held: dict[str, float] = {}
    for take, v in verdicts.items():
        if not v["passed"]:
            held[take.split("/")[0]] = held.get(take.split("/")[0], 0.0) + v["measures"].get("frames", 0) / FPS / 3600
    subsets = sorted(set(rows) | set(held), key=lambda s: (s not in SETS, s))
    head = "<tr><th>subset</th><th>actor</th><th>rig</th>" + "".join(f"<th>{r} h</th>" for r in roles) + "<th>held back h</th><th>total h</th></tr>"
    body, by_rig = [], {}
    for s in subsets:
        rec = (manifest.get("subsets") or {}).get(s, {})
        hours = [rows.get(s, {}).get(r, 0) / FPS / 3600 for r in roles]
        total = sum(hours) + held.get(s, 0.0)
        by_rig[rec.get("rig", "?")] = by_rig.get(rec.get("rig", "?"), 0.0) + total
        body.append(f"<tr><td>{_e(s)}</td><td>{_e(rec.get('actor', ''))}</td><td>{_e(rec.get('rig', ''))}</td>"
                    + "".join(f"<td>{h:.3f}</td>" for h in hours) + f"<td>{held.get(s, 0.0):.3f}</td><td>{total:.3f}</td></tr>")
    rigs = "".join(f"<tr><td>{_e(r)}</td><td>{h:.3f}</td></tr>" for r, h in sorted(by_rig.items()))
    return (f"<table><thead>{head}</thead><tbody>{''.join(body)}</tbody></table>"
            f"<table><thead><tr><th>rig</th><th>hours</th></tr></thead><tbody>{rigs}</tbody></table>")


def _cell(value: Any, fmt: str, gate: str | None, failed: dict[str, dict]) -> str:
    text = "" if value is None else format(value, fmt)
    f = failed.get(gate) if gate else None
    if f is None:
        return f'<td data-v="{_e(value if value is not None else "")}">{_e(text or "-")}</td>'
    cls = "acc" if f["accepted"] else "fail"
    return f'<td class="{cls}" title="{_e(f["reason"])}" data-v="{_e(value if value is not None else "")}">{_e(text or "missing")}</td>'


def _why(failure: dict, verdict: dict) -> str:
    """A failed gate's reason, and for an accepted one the reason given to `a2f qa accept`."""
    acc = verdict.get("accepted") or {}
    return f"{failure['reason']}; accepted: {acc['reason']}" if failure["accepted"] and acc.get("reason") else failure["reason"]


def qa_table(verdicts: dict, splits: dict[str, str]) -> str:
    """Every take's QA measures, failed gates highlighted (reason on hover), sortable by any column."""
    head = ("<tr><th>take</th><th>split</th><th>s</th><th>masked %</th><th>dropped %</th><th>offset ms</th><th>z</th>"
            "<th>drift ppm</th><th style=\"text-align:left\">verdict</th></tr>")
    body = []
    for take in sorted(verdicts):
        v = verdicts[take]
        m, failed = v["measures"], {f["gate"]: {**f, "reason": _why(f, v)} for f in v["failed"]}
        held = [f["reason"] for f in v["failed"] if not f["accepted"]]
        verdict = "held back: " + "; ".join(held) if held else ("pass (accepted)" if failed else "pass")
        offset = None if m["offset_s"] is None else 1000 * m["offset_s"]
        body.append(
            f'<tr class="{"held" if held else ""}"><td>{_e(take)}</td><td>{_e(splits.get(take, ""))}</td>'
            f'<td>{m.get("frames", 0) / FPS:.1f}</td>' + _cell(100 * m["masked_fraction"], ".1f", "max_masked_fraction", failed)
            + _cell(100 * m["dropped_fraction"], ".2f", "max_dropped_fraction", failed) + _cell(offset, "+.1f", "max_offset_s", failed)
            + _cell(m["offset_z"], ".2f", "min_offset_z", failed) + _cell(m["drift_ppm"], "+.1f", "max_drift_ppm", failed)
            + f'<td class="verdict {"fail" if held else "ok"}">{_e(verdict)}</td></tr>')
    return f'<table class="sortable" id="qa-table"><thead>{head}</thead><tbody>{"".join(body)}</tbody></table>'


def histograms(verdicts: dict, gates: dict) -> str:
    """Offset and drift histograms across takes, with the gates' limits drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ms = [1000 * v["measures"]["offset_s"] for v in verdicts.values() if v["measures"]["offset_s"] is not None]
    ppm = [v["measures"]["drift_ppm"] for v in verdicts.values() if v["measures"]["drift_ppm"] is not None]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3))
    for ax, data, limit, title, unit in ((axes[0], ms, gates.get("max_offset_s"), "audio offset found beyond the stamp", "ms"),
                                         (axes[1], ppm, gates.get("max_drift_ppm"), "clock drift (fitted)", "ppm")):
        ax.hist(data, bins=20, color="#4a7bb7")
        if limit is not None:
            lim = limit * 1000 if unit == "ms" else limit
            for x in (-lim, lim):
                ax.axvline(x, color="#b3261e", ls="--", lw=1)
        ax.set_title(f"{title} ({len(data)} takes)", fontsize=10)
        ax.set_xlabel(unit)
    fig.tight_layout()
    png = _fig_png(fig)
    plt.close(fig)
    return _img(png, "offset and drift histograms")


def rmse_table(models: dict, reference: bool = False) -> str:
    """Table 1's shape: models by row (HMM, LSTM, ours, mean pose), Mean then the sets; best per column in bold."""
    if not models:
        return '<p class="note">No held-out test takes in these sets.</p>'
    sets = {c for r in models.values() for c in r if c != "mean"}
    cols = ["mean"] + [s for s in SETS if s in sets] + sorted(sets - set(SETS))
    best = {c: min((r[c] for r in models.values() if c in r), default=None) for c in cols}
    head = "<tr><th>algorithm</th>" + "".join(f"<th>{'Mean' if c == 'mean' else _e(c)}</th>" for c in cols) + "</tr>"
    body = []
    for k in row_order(models):
        cells = "".join(f'<td class="{"best" if models[k].get(c) == best[c] else ""}">{models[k][c]:.4f}</td>'
                        if c in models[k] else "<td>-</td>" for c in cols)
        body.append(f"<tr><td>{_e(label(k))}</td>{cells}</tr>")
    return f"<table><thead>{head}</thead><tbody>{''.join(body)}</tbody></table>"


def lead_table(models: dict) -> str:
    """Per set, ours against the best baseline on the held-out takes: which wins, and by how much."""
    rows = leads(models)
    if not rows:
        return ""
    head = "<tr><th>set</th><th>ours</th><th>best baseline</th><th>who leads</th></tr>"
    body = []
    for r in rows:
        who = "ours" if r["ours_wins"] else label(r["rival"])
        body.append(f"<tr><td>{_e('Mean' if r['set'] == 'mean' else r['set'])}</td>"
                    f"<td>{_e(label(r['ours']))} {r['ours_rmse']:.4f}</td><td>{_e(label(r['rival']))} {r['rival_rmse']:.4f}</td>"
                    f"<td>{_e(who)}, by {r['lead_pct']:.1f} %</td></tr>")
    return f"<table><thead>{head}</thead><tbody>{''.join(body)}</tbody></table>"


def motion_table(report: dict, models: dict) -> str:
    """Per set of a table, each model's median r, std ratio and p99 ratio over the channels that move (sortable)."""
    summary = report.get("motion_summary") or {}
    sets = {c for r in models.values() for c in r if c != "mean"}
    order = [s for s in SETS if s in sets] + sorted(sets - set(SETS))
    rows = [(s, k) for s in order for k in row_order(models) if s in summary.get(k, {})]
    if not rows:
        return ""
    head = "<tr><th>algorithm</th><th>set</th><th>median r</th><th>std ratio</th><th>p99 ratio</th><th>channels</th></tr>"
    body = []
    for s, k in rows:
        m = summary[k][s]
        cells = "".join(f'<td data-v="{_e(m.get(c) if m.get(c) is not None else "")}">'
                        f'{"-" if m.get(c) is None else _e(f"{m[c]:.4f}")}</td>' for c in ("r", "std_ratio", "p99_ratio"))
        body.append(f"<tr><td>{_e(label(k))}</td><td>{_e(s)}</td>{cells}<td>{_e(m.get('channels', '-'))}</td></tr>")
    return (f'<p class="note">Does the face move? Medians over the mouth channels (the rig&#39;s lower face) with truth std &gt; {MOTION_STD:g}: '
            "a face that does not move scores r 0 and std ratio 0, the truth's own motion 1 and 1.</p>"
            f'<table class="sortable"><thead>{head}</thead><tbody>{"".join(body)}</tbody></table>')


def _short(cell: str) -> str:
    """A trials.csv cell as shown: a real number to 4 significant digits (the CSV keeps them all), else as written."""
    if "." not in cell:
        return cell
    try:
        return f"{float(cell):.4g}"
    except ValueError:
        return cell


def tune_tables(report: dict) -> str:
    """Per actor, the tune stage's cross-validated estimate and every trial (settings, fold gains, state)."""
    parts = []
    for actor, e in sorted((report.get("estimates") or {}).items()):
        cv = e.get("cv") or {}
        head = (f"<p><b>{_e(actor)}</b> ({_e(e['model'])}): {e['trials']} trial(s), {e['pruned']} pruned, over "
                f"{e['takes']} non-test take(s), {e['minutes']:.1f} min"
                + (f"; chosen settings {100 * cv['gain_mean']:.1f} % below the mean pose (folds {100 * cv['gain_min']:.1f} "
                   f"to {100 * cv['gain_max']:.1f})" if cv else "; no search")
                + (f"; out of fold, median r {cv['cv_r']:.2f} and std ratio {cv['cv_std_ratio']:.2f} over the moving mouth channels"
                   if cv.get("cv_r") is not None and cv.get("cv_std_ratio") is not None else "") + "</p>")
        notes = "".join(f'<p class="note">{_e(w)}</p>' for w in e.get("warnings") or [])
        rows = e.get("trial_rows") or []
        table = ""
        if rows:
            cols = list(rows[0])
            table = ("<table><thead><tr>" + "".join(f"<th>{_e(c)}</th>" for c in cols) + "</tr></thead><tbody>"
                     + "".join("<tr>" + "".join(f"<td>{_e(_short(r.get(c, '')))}</td>" for c in cols) + "</tr>" for r in rows)
                     + "</tbody></table>")
        parts.append(head + notes + table)
    return "".join(parts) or '<p class="note">No tune stage outcome (the pipeline has no tune stage).</p>'


def paper_table() -> str:
    """The paper's Table 1 (their data), for reference."""
    head = "<tr><th>algorithm</th><th>Mean</th>" + "".join(f"<th>{s}</th>" for s in SETS) + "</tr>"
    body = "".join(f"<tr><td>{'LSTM' if k == 'lstm' else _e(label(k))}</td>"
                   + "".join(f"<td>{row[c]:.4f}</td>" for c in ("mean", *SETS)) + "</tr>" for k, row in PAPER_TABLE1.items())
    return f"<table><thead>{head}</thead><tbody>{body}</tbody></table>"


def per_channel(report: dict, top: int = 12) -> str:
    """Per set, the channels with the largest error (of those that move), one column per model."""
    pc = report.get("per_channel") or {}
    subsets = sorted({s for m in pc.values() for s in m}, key=lambda s: (s not in SETS, s))
    parts = []
    for s in subsets:
        keys = [k for k in row_order(pc) if s in pc[k]]
        chans = sorted(pc[keys[0]][s], key=lambda c: -max(pc[k][s].get(c, 0) for k in keys))[:top]
        head = "<tr><th>channel</th>" + "".join(f"<th>{_e(label(k))}</th>" for k in keys) + "</tr>"
        rows = []
        for c in chans:
            vals = [pc[k][s].get(c) for k in keys]
            lo = min(v for v in vals if v is not None)
            rows.append(f"<tr><td>{_e(c)}</td>" + "".join(
                f'<td class="{"best" if v == lo else ""}">{v:.4f}</td>' if v is not None else "<td>-</td>" for v in vals) + "</tr>")
        parts.append(f"<details{' open' if not parts else ''}><summary>{_e(s)}: the {len(chans)} moving channels with the "
                     f"largest error</summary><table class=\"sortable\"><thead>{head}</thead><tbody>{''.join(rows)}</tbody></table></details>")
    return "".join(parts) or '<p class="note">No per-channel figures.</p>'


def _cards(report: dict, manifest: dict, verdicts: dict) -> str:
    hours = sum(sum(v.values()) for v in (manifest.get("rows") or {}).values()) / FPS / 3600
    held = sum(not v["passed"] for v in verdicts.values())
    cards = [("takes", str(len(verdicts) or len(manifest.get("files") or {})), False), ("hours in the shards", f"{hours:.2f}", False),
             ("held back by QA", str(held), held > 0)]
    for key, name in (("models", "best, simulated"), ("real", "best, real speech")):
        rows = report.get(key) or {}
        if rows:
            best = min(rows, key=lambda k: rows[k]["mean"])
            cards.append((f"{name}: {label(best)}", f"{rows[best]['mean']:.4f}", False))
    return '<div class="cards">' + "".join(f'<div class="card{" bad" if bad else ""}"><b>{_e(v)}</b>{_e(k)}</div>'
                                           for k, v, bad in cards) + "</div>"


def _images(out: Path, pattern: str, alt: str) -> str:
    imgs = [_png_file(p, f"{alt} {p.stem}") for p in sorted(out.glob(pattern))]
    return f'<div class="grid">{"".join(imgs)}</div>' if imgs else '<p class="note">None.</p>'


def page(out: Path, report: dict, manifest: dict, qa_doc: dict | None) -> str:
    """The whole page as one string (images, styles and the sorting script inline)."""
    verdicts = (qa_doc or {}).get("takes") or {}
    splits = {f["take"]: f["split"] for f in (manifest.get("files") or {}).values()}
    sections = [
        ("overview", "Dataset", overview(manifest, verdicts)),
        ("qa", "Takes and QA gates", (qa_table(verdicts, splits) + '<p class="note">Click a column to sort; a red cell failed '
                                      'its gate (hover for why), yellow: failed but accepted (a2f qa accept).</p>')
         if verdicts else '<p class="note">No QA verdicts (the pipeline has no qa stage).</p>'),
        ("sync", "Offsets and drift", histograms(verdicts, (qa_doc or {}).get("gates") or {}) if verdicts else ""),
        ("table1", "Held-out RMSE, simulated sessions (Table 1's shape)",
         rmse_table(report.get("models") or {}) + lead_table(report.get("models") or {})
         + motion_table(report, report.get("models") or {})),
        ("real", "Held-out RMSE, real speech", rmse_table(report.get("real") or {}) + lead_table(report.get("real") or {})
         + motion_table(report, report.get("real") or {})),
        ("tune", "Tuning (cross-validation by take, non-test takes only)", tune_tables(report)),
        ("paper", "The paper's Table 1 (their data, for reference)", paper_table()),
        ("channels", "Per-channel RMSE", per_channel(report)),
        ("curves", "Truth against prediction (held-out takes)", _images(out, "curves_*.png", "truth and predictions")),
        ("loss", "Loss curves", _images(out, "curves/*.png", "loss curve")),
        ("video", "Preview", _video(out / "preview.mp4")),
        ("video_real", "Preview, real speech", _video(out / "preview_real.mp4", REAL_NOTE, REAL_NONE)),
    ]
    names = {"overview": "Dataset", "qa": "QA", "sync": "Sync", "table1": "Table 1", "real": "Real speech",
             "tune": "Tuning", "paper": "Paper", "channels": "Channels", "curves": "Curves", "loss": "Loss", "video": "Preview",
             "video_real": "Real preview"}
    nav = "".join(f'<a href="#{sid}">{names.get(sid, sid)}</a>' for sid, _, _ in sections)
    body = "".join(f'<section id="{sid}"><h2>{_e(title)}</h2>{content}</section>' for sid, title, content in sections)
    return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>a2f report</title>"
            f"<meta name=\"viewport\" content=\"width=device-width\"><style>{STYLE}</style></head><body>"
            "<header><h1>a2f report</h1><p>Held-out RMSE on the 0-1 scale; QA gates from params.yaml qa.*</p></header>"
            f"<nav>{nav}</nav><main>{_cards(report, manifest, verdicts)}{body}</main><script>{SORT_JS}</script></body></html>\n")


FACE_NOTE = "truth (left) beside the best model, with the take's audio"
FACE_NONE = "No preview (evaluate.preview: false, or no Faceshift-rig test take)."
REAL_NOTE = ("a real held-out take on its own rig: the channels that move most, truth (left) beside the best model, "
             "the most active one scrolling below, with the take's audio")
REAL_NONE = "No real-speech preview (evaluate.preview: false, or no real held-out take on a rig of its own)."


def _video(path: Path, note: str = FACE_NOTE, none: str = FACE_NONE) -> str:
    if not path.is_file():
        return f'<p class="note">{_e(none)}</p>'
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<video controls preload="metadata" src="data:video/mp4;base64,{data}"></video><p class="note">{_e(note)}</p>'


def write(out: Path, report: dict, manifest: dict, qa_doc: dict | None) -> Path:
    """Write out/index.html."""
    path = out / "index.html"
    path.write_text(page(out, report, manifest, qa_doc), encoding="utf-8")
    return path
