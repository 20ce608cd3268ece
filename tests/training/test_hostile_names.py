"""Names that once broke outputs ('$' math, ',' in a CSV header, '|' in a Markdown table, bidi characters), and a
short run of the hostile-names campaign (tests/hostile.py; bench/hostile_names.py runs all of it)."""

from __future__ import annotations

import csv

import pytest

from dag.escape import visible
from tests import hostile as H
from tests.conftest import a2f
from tests.rig_takes import NAMES, write_take

pytest.importorskip("markdown_it")


def test_evaluate_stage_writes_its_reports_for_a_rig_with_hostile_channel_names(tmp_path):
    outcomes = H.pipeline_case(tmp_path)  # '$\\frac{1}$' once made matplotlib fail the stage: no report at all
    assert outcomes and [o for o in outcomes if o.result != "carried"] == []


def test_math_in_a_channel_or_set_name_is_drawn_as_text(tmp_path):
    from training import report as R

    names = ["$\\frac{1}$", "a$b$c", "$\\nosuchsymbol$"]  # mathtext refuses the first and the last
    report, _, _ = H._report(["$x^$", "$x$"], names)
    R.plots(report, H._kept("S0$x^$", "S0$x^$/t", names), tmp_path / "no-models", tmp_path)
    assert H.png_problems(tmp_path / "rmse_real.png") == []
    assert H.png_problems(tmp_path / "curves_S0%24x%5E%24.png") == []


def test_a_set_name_with_a_slash_stays_one_plot_file_in_the_reports_folder(tmp_path):
    from training import report as R

    report, _, _ = H._report(["a/../b"], ["JawOpen"])
    out = tmp_path / "reports"
    out.mkdir()
    R.plots(report, H._kept("S0a/../b", "S0a/../b/t", ["JawOpen"]), tmp_path / "no-models", out)
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.png")) == [
        "reports/curves_S0a%2F..%2Fb.png", "reports/rmse_real.png"]


def test_infer_csv_headers_quote_names_with_commas_and_quotes(tmp_path):
    from capture.rigs import make
    from capture.solver_csv import header
    from dataset.ingest.importer import read_export

    channels = ["JawOpen", "a,b", 'say "hi"', "c|d"]
    ck = H.checkpoint(tmp_path / "c.pt", channels)
    _, _, audio = write_take(tmp_path / "src", 0, seconds=1.0)
    for fmt, cols in (("faceshift", header(channels)), ("csv", channels)):
        out = tmp_path / f"{fmt}.csv"
        a2f(tmp_path, "infer", str(audio), "--checkpoint", str(ck), "-o", str(out), "--format", fmt, check=True)
        with open(out, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
        assert rows[0] == cols and {len(r) for r in rows} == {len(cols)}
        _, rep = read_export(out, rig=make("hostile", channels), fps=None if fmt == "faceshift" else 30)
        assert rep.channels_present == channels


def test_rmse_md_tables_keep_their_columns_with_pipes_and_markup_in_names(tmp_path):
    from training import report as R

    names = ["a|b", "<script>x</script>", "*b* _i_ `c`", "$x$", "a\\|b"]
    report, _, _ = H._report(["s|t", "<b>"], names)
    page = H.markdown_page(R.markdown(report))
    assert H.table_problems(page) == [] and set(page.tags) <= H.TAGS_OURS
    per_channel = next(i for i, t in enumerate(page.tables) if t[0][0][1] == "Channel")
    assert page.column(per_channel)[1:] == names
    assert [c[1] for c in page.tables[0][0]][2:4] == ["S0s|t", "S1<b>"]


def test_report_page_shows_control_and_bidi_characters_as_escapes(tmp_path):
    from training import site

    labels = ["abc\u202edef", "a\nb", "</script><script>alert(1)"]
    report, manifest, qa_doc = H._report(labels, ["JawOpen"])
    text = site.page(tmp_path, report, manifest, qa_doc)
    page = H.Page(text)
    assert text.replace("\n", "").isprintable() and page.scripts == [site.SORT_JS]
    takes = page.column(page.table("take"))
    assert [visible(f"S{i}{n}/{n}") for i, n in enumerate(labels)] == sorted(takes[1:])


def test_channel_names_with_control_or_bidi_characters_are_refused_in_one_line(tmp_path):
    ws = tmp_path / "ws"
    a2f(tmp_path, "init", str(ws), "--no-simulator", check=True)
    for i, bad in enumerate(["abc\u202edef", "a\nb", "a\x00b", "a\u2028b"]):
        src = tmp_path / f"src{i}"
        write_take(src, i, names=[NAMES[0], bad, *NAMES[2:]])
        before = H.snapshot(ws)
        proc = a2f(ws, "add-take", "--solver", str(src / "values.npy"), "--channel-names", str(src / "names.npy"),
                   "--audio", str(src / "audio.wav"), "--rig", f"r{i}", "--fps", "30", "--subset", f"C{i}", "--take", "t")
        assert H.refusal_problem(proc, before, H.snapshot(ws)) is None
        assert f"channel 2 '{visible(bad)}'" in proc.stderr


def test_hostile_names_are_refused_or_carried_intact_short_campaign(tmp_path):
    names = {k: H.HOSTILE[k] for k in H.KEEP}
    outcomes = H.campaign(tmp_path, names, places=("channels", "reasons", "reports", "infer"))
    broken = [o for o in outcomes if o.result == "broken"]
    assert broken == [] and {o.result for o in outcomes} == {"refused", "carried"}
