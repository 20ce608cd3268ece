"""`a2f qa accept|revoke`: let a take through failed gates, recorded in params.yaml's `qa.accept` (comments kept)."""

from __future__ import annotations

import argparse
import datetime as dt
import getpass
import json
import re
import unicodedata
from pathlib import Path

from dag import durable, yamlio
from dag.errors import InputError, printable
from dag.escape import unprintable

from dataset.qa import gates as qa
PARAMS = "params.yaml"
_TOP = re.compile(r"^qa\s*:\s*(#.*)?$")
_ACCEPT = re.compile(r"^(?P<indent>\s+)accept\s*:(?P<value>\s*\{\s*\})?(?P<gap>\s*)(?P<comment>#.*)?$")


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip(" "))


def _block_end(lines: list[str], start: int) -> int:
    """Index after the last line of the top-level block opened at `start`."""
    end = start + 1
    for i in range(start + 1, len(lines)):
        text = lines[i].strip()
        if text and _indent(lines[i]) == 0 and not text.startswith("#"):
            break
        if text and not text.startswith("#"):
            end = i + 1
    return end


def _yaml_safe(json_text: str) -> str:
    """JSON text as YAML reads it back to the same value: every character outside YAML's printable set, and the
    line breaks YAML folds (U+0085, U+2028, U+2029), written as an escape."""
    out = []
    for c in json_text:
        code = ord(c)
        if c in "\x85\u2028\u2029" or not (c in "\t\n\r" or 0x20 <= code <= 0x7E or 0xA0 <= code <= 0xD7FF
                                             or 0xE000 <= code <= 0xFFFD or 0x10000 <= code <= 0x10FFFF):
            out.append(f"\\u{code:04x}" if code <= 0xFFFF else f"\\U{code:08x}")
        else:
            out.append(c)
    return "".join(out)


def _entries(accept: dict, indent: str) -> list[str]:
    return [f"{indent}{_yaml_safe(json.dumps(take, ensure_ascii=False))}: {_yaml_safe(json.dumps(body, ensure_ascii=False))}\n"
            for take, body in sorted(accept.items())]


def with_accept(text: str, accept: dict) -> str:
    """params.yaml text with `qa.accept` set to `accept`, every other line as it was; QAError if it cannot be placed."""
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines[-1] += "\n"
    top = next((i for i, line in enumerate(lines) if _TOP.match(line.rstrip("\n"))), None)
    if top is None:
        if any(re.match(r"^qa\s*:", line) for line in lines):
            raise qa.QAError(f"{PARAMS}: qa: written inline; put it in block style to let `a2f qa` edit it")
        lines += ["qa:\n", "  accept:\n" if accept else "  accept: {}\n"]
        top = len(lines) - 2
    end = _block_end(lines, top)
    found = next((i for i in range(top + 1, end) if _ACCEPT.match(lines[i].rstrip("\n"))), None)
    if found is None:
        if any(re.match(r"^\s+accept\s*:", lines[i]) for i in range(top + 1, end)):
            found = next(i for i in range(top + 1, end) if re.match(r"^\s+accept\s*:", lines[i]))
        else:
            keys = [i for i in range(top + 1, end) if lines[i].strip() and not lines[i].strip().startswith("#")]
            pad = " " * (_indent(lines[keys[0]]) if keys else 2)
            lines.insert(end, f"{pad}accept: {{}}\n")
            found, end = end, end + 1
    m = _ACCEPT.match(lines[found].rstrip("\n")) or re.match(r"^(?P<indent>\s+)", lines[found])
    pad = m.group("indent")
    comment = (m.group("comment") or "") if m.re is _ACCEPT else ""
    gap = (m.group("gap") or "  ") if m.re is _ACCEPT and accept == {} else "  "
    value = (m.group("value") or " {}") if m.re is _ACCEPT else " {}"
    stop = found + 1
    while stop < len(lines):
        line = lines[stop]
        if not line.strip():
            following = next((x for x in lines[stop + 1:] if x.strip()), "")
            if not following or _indent(following) <= len(pad):
                break
        elif _indent(line) <= len(pad):
            break
        stop += 1
    head = f"{pad}accept:{value if not accept else ''}{gap + comment if comment else ''}\n"
    return "".join(lines[:found] + [head] + _entries(accept, pad + "  ") + lines[stop:])


def write_accept(root: Path, accept: dict) -> None:
    """Record `accept` in the workspace's params.yaml, checked by reading it back (hold the records lock)."""
    path = root / PARAMS
    text = _read_params(path) if path.exists() else ""
    new = with_accept(text, accept)
    want = yamlio.load(text, PARAMS) or {}
    if not isinstance(want, dict):
        raise qa.QAError(f"{PARAMS}: expected a mapping at the top level")
    want.setdefault("qa", {})
    if not isinstance(want["qa"], dict):
        raise qa.QAError(f"{path}: qa: expected a mapping of gates")
    want["qa"]["accept"] = accept
    if yamlio.load(new, PARAMS) != want:
        raise qa.QAError(f"{path}: could not place qa.accept safely; add it by hand: {json.dumps(accept)}")
    durable.write_text(path, new)


def _read_params(path: Path) -> str:
    """params.yaml's text, read through the bounded reader (a regular file of bounded size, UTF-8)."""
    try:
        return yamlio.read_bounded(path, PARAMS).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise qa.QAError(f"{PARAMS}: not UTF-8 text (byte {exc.start})") from None
    except InputError as exc:
        raise qa.QAError(str(exc)) from None


def _current(root: Path) -> dict:
    path = root / PARAMS
    if not path.exists():
        return {}
    doc = yamlio.load(_read_params(path), PARAMS)
    if doc is not None and not isinstance(doc, dict):
        raise qa.QAError(f"{PARAMS}: expected a mapping at the top level")
    gates = qa.Gates.from_params((doc or {}).get("qa"))
    return dict(gates.accept)


def _failed_now(root: Path, take: str) -> list[str]:
    from dataset.qa.stage import read_verdicts

    verdicts = read_verdicts(root / "qa")["takes"] if (root / "qa").is_dir() else {}
    if take not in verdicts:
        raise qa.QAError(f"{take}: no QA verdict yet (run `a2f run qa`, or name the gates with --gate)")
    return [f["gate"] for f in verdicts[take]["failed"]]


MAX_REASON = 500


def check_reason(reason: str | None) -> str:
    """The reason as recorded: one line of printable text; QAError naming the first character refused."""
    text = (reason or "").strip()
    if not text:
        raise qa.QAError("qa accept: --reason is required (it is recorded with the acceptance)")
    bad = unprintable(text)
    if bad is not None:
        name = unicodedata.name(bad, "a control or undecodable character") if not "\ud800" <= bad <= "\udfff" \
            else "a byte that is not UTF-8"
        raise qa.QAError(f"--reason: character U+{ord(bad):04X} ({name}) refused: one line of printable text")
    if len(text) > MAX_REASON:
        raise qa.QAError(f"--reason: {len(text)} characters, more than {MAX_REASON}")
    return text


def known_takes(root: Path) -> set[str]:
    """SUBSET/TAKE of every take folder under raw/ or aligned/."""
    found = set()
    for top in ("raw", "aligned"):
        base = root / top
        for subset in (base.iterdir() if base.is_dir() else ()):
            if subset.name.startswith(".") or not subset.is_dir():
                continue
            found.update(f"{subset.name}/{t.name}" for t in subset.iterdir() if not t.name.startswith(".") and t.is_dir())
    return found


def cmd_qa(args: argparse.Namespace) -> int:
    """`a2f qa accept TAKE... --reason R [--gate G]` and `a2f qa revoke TAKE...`."""
    from dag.mutex import RecordsLock

    root = Path(args.C).resolve()
    reason = check_reason(args.reason) if args.action == "accept" else None
    with RecordsLock(root, f"a2f qa {args.action}"):
        accept = _current(root)
        said = _apply(root, args, accept, reason)
        write_accept(root, accept)
    for line in said:  # only once recorded
        print(line)
    return 0


def _apply(root: Path, args: argparse.Namespace, accept: dict, reason: str | None) -> list[str]:
    """Change `accept` as the command says; the lines to print once it is recorded."""
    names = qa.Gates().names()
    known = known_takes(root) if args.action == "accept" else set()
    said = []
    for given in args.takes:
        take = given.strip("/")
        if args.action == "revoke":
            if accept.pop(take, None) is None:
                raise qa.QAError(f"{take}: not accepted, nothing to revoke")
            said.append(f"{printable(take)}: acceptance revoked; its gates apply again at the next run")
            continue
        if take not in known:
            raise qa.QAError(f"{take}: no such take (expected SUBSET/TAKE with a folder under raw/)")
        gates = args.gate or _failed_now(root, take)
        bad = [g for g in gates if g not in names and g != "all"]
        if bad:
            raise qa.QAError(f"--gate {bad[0]}: unknown gate (gates: {', '.join(names)}, all)")
        if not gates:
            raise qa.QAError(f"{take}: fails no gate; nothing to accept")
        accept[take] = {"gates": sorted(set(gates)), "reason": reason, "by": printable(getpass.getuser()),
                        "on": dt.date.today().isoformat()}
        said.append(f"{printable(take)}: accepted despite {', '.join(sorted(set(gates)))} ({reason}); "
                    f"recorded in {PARAMS} qa.accept, applied at the next `a2f run`")
    return said
