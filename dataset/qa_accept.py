"""`a2f qa accept|revoke`: let a take through failed gates, recorded in params.yaml's `qa.accept` (comments kept)."""

from __future__ import annotations

import argparse
import datetime as dt
import getpass
import json
import re
from pathlib import Path

import yaml

from dag import durable

from . import qa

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


def _entries(accept: dict, indent: str) -> list[str]:
    return [f"{indent}{json.dumps(take)}: {json.dumps(body, ensure_ascii=False)}\n" for take, body in sorted(accept.items())]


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
    """Record `accept` in the workspace's params.yaml, checked by reading it back."""
    path = root / PARAMS
    text = path.read_text(encoding="utf-8") if path.is_file() else ""
    new = with_accept(text, accept)
    want = yaml.safe_load(text) or {}
    want.setdefault("qa", {})
    if not isinstance(want["qa"], dict):
        raise qa.QAError(f"{path}: qa: expected a mapping of gates")
    want["qa"]["accept"] = accept
    if yaml.safe_load(new) != want:
        raise qa.QAError(f"{path}: could not place qa.accept safely; add it by hand: {json.dumps(accept)}")
    durable.write_text(path, new)


def _current(root: Path) -> dict:
    path = root / PARAMS
    doc = yaml.safe_load(path.read_text(encoding="utf-8")) if path.is_file() else {}
    gates = qa.Gates.from_params((doc or {}).get("qa"))
    return dict(gates.accept)


def _failed_now(root: Path, take: str) -> list[str]:
    from .qa_stage import read_verdicts

    verdicts = read_verdicts(root / "qa")["takes"] if (root / "qa").is_dir() else {}
    if take not in verdicts:
        raise qa.QAError(f"{take}: no QA verdict yet (run `a2f run qa`, or name the gates with --gate)")
    return [f["gate"] for f in verdicts[take]["failed"]]


def cmd_qa(args: argparse.Namespace) -> int:
    """`a2f qa accept TAKE... --reason R [--gate G]` and `a2f qa revoke TAKE...`."""
    root = Path(args.C).resolve()
    if args.action == "accept" and not (args.reason or "").strip():
        raise qa.QAError("qa accept: --reason is required (it is recorded with the acceptance)")
    accept = _current(root)
    names = qa.Gates().names()
    for take in args.takes:
        take = take.strip("/")
        if take.count("/") != 1 or not ((root / "raw" / take).is_dir() or (root / "aligned" / take).is_dir()):
            raise qa.QAError(f"{take}: no such take (expected SUBSET/TAKE with a folder under raw/)")
        if args.action == "revoke":
            if accept.pop(take, None) is None:
                raise qa.QAError(f"{take}: not accepted, nothing to revoke")
            print(f"{take}: acceptance revoked; its gates apply again at the next run")
            continue
        gates = args.gate or _failed_now(root, take)
        bad = [g for g in gates if g not in names and g != "all"]
        if bad:
            raise qa.QAError(f"--gate {bad[0]}: unknown gate (gates: {', '.join(names)}, all)")
        if not gates:
            raise qa.QAError(f"{take}: fails no gate; nothing to accept")
        accept[take] = {"gates": sorted(set(gates)), "reason": args.reason, "by": getpass.getuser(),
                        "on": dt.date.today().isoformat()}
        print(f"{take}: accepted despite {', '.join(sorted(set(gates)))} ({args.reason}); "
              f"recorded in {PARAMS} qa.accept, applied at the next `a2f run`")
    write_accept(root, accept)
    return 0
