"""User strings (channel, subset, take, model names, reasons) written through each output format's own escaping.

Machine-read outputs (CSV, JSON) carry a string exactly; outputs people read (Markdown, HTML, plot labels, logs)
show its control, format and bidi characters as escapes (`\\n`, `\\u202e`), so that nothing a name holds can start
markup, math, a new row or reverse the text after it.
"""

from __future__ import annotations

import csv
import html
import io
import unicodedata
import urllib.parse
from collections.abc import Iterable
from typing import Any

from dag.errors import printable

MD_SPECIAL = set("\\`*_[]<>|~&$#!")  # ASCII punctuation that starts Markdown (GFM, math) markup; all escapable with '\'


REFUSED_CATEGORIES = ("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp")  # control, format (bidi, zero-width), surrogate,
# private, unassigned, line and paragraph separators: never allowed in a name or a reason (spaces such as U+00A0 are)


def unprintable(text: str) -> str | None:
    """The first character of `text` that no name or reason may hold (see REFUSED_CATEGORIES), or None."""
    return next((c for c in text if unicodedata.category(c) in REFUSED_CATEGORIES), None)


def visible(text: Any) -> str:
    """`text` as people should see it: control, format and bidi characters (newlines, U+202E) as escapes."""
    return printable(text)


def md(text: Any) -> str:
    """Markdown inline text or table cell: visible, every markup character backslash-escaped."""
    return "".join("\\" + c if c in MD_SPECIAL else c for c in visible(text))


def html_text(text: Any) -> str:
    """HTML text or attribute value: visible, then html.escape (quotes included)."""
    return html.escape(visible(text), quote=True)


def plot_text(text: Any) -> str:
    """A plot label: visible; drawn with math parsing off (see `plain_figure`), so '$' stays a dollar sign."""
    return visible(text)


def video_text(text: Any) -> str:
    """Text burnt into video frames (OpenCV's Hershey fonts draw ASCII only): visible, non-ASCII as `\\u....` escapes."""
    return visible(text).encode("ascii", "backslashreplace").decode("ascii")


def plain_figure(fig) -> None:
    """Turn mathtext parsing off on every text of a matplotlib figure: user strings are drawn as given, never parsed."""
    from matplotlib.text import Text

    for t in fig.findobj(Text):
        t.set_parse_math(False)


def csv_line(fields: Iterable[Any]) -> str:
    """One CSV record (with its newline) through the csv module: commas, quotes and newlines quoted, exactly carried."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(fields)
    return buf.getvalue()


def file_part(text: Any) -> str:
    """A name as one file-name component: anything but letters, digits and '_.-~' percent-encoded ('/' and a leading '.' too), reversibly."""
    part = urllib.parse.quote(str(text), safe="")
    return "%2E" + part[1:] if part.startswith(".") else part  # never '.', '..' or a hidden file
