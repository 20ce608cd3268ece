"""The documentation site: its generated reference matches the code, it builds strict, and its commands parse."""

from __future__ import annotations

import importlib.util
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
HAS_MKDOCS = importlib.util.find_spec("mkdocs") is not None and importlib.util.find_spec("material") is not None
needs_mkdocs = pytest.mark.skipif(not HAS_MKDOCS, reason="mkdocs / mkdocs-material not installed (make setup installs them)")


def _generator():
    spec = importlib.util.spec_from_file_location("gen_reference", DOCS / "gen_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_generated_reference_matches_the_code():
    pages = _generator().generate()
    stale = [name for name, text in pages.items() if (DOCS / "reference" / name).read_text(encoding="utf-8") != text]
    assert stale == [], f"docs/reference/{stale} differ from the code: run python docs/gen_reference.py"
    assert "## a2f run" in pages["cli.md"] and "| `qa.max_offset_s` | `0.15` |" in pages["params.md"]


@needs_mkdocs
def test_site_builds_strict(tmp_path):
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
                         cwd=ROOT, capture_output=True, text=True, timeout=120, env={"NO_MKDOCS_2_WARNING": "1",
                                                                                   "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stdout + out.stderr
    assert (tmp_path / "site" / "reference" / "cli" / "index.html").is_file()
    assert "load_takes" in (tmp_path / "site" / "reference" / "api" / "index.html").read_text(encoding="utf-8")


def _howto_commands() -> list[tuple[str, list[str]]]:
    """(page, argv after `a2f`) of every `a2f ...` line in the how-to and tutorial pages' bash blocks."""
    found = []
    for page in sorted([*(DOCS / "howto").glob("*.md"), *(DOCS / "tutorial").glob("*.md")]):
        text = page.read_text(encoding="utf-8")
        for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
            for line in block.replace("\\\n", " ").splitlines():
                line = line.split(" #", 1)[0].strip()
                for part in re.split(r"&&|;|\|", line):
                    words = shlex.split(part.strip()) if part.strip() else []
                    if words and words[0] == "a2f":
                        found.append((page.name, words[1:]))
    return found


def test_every_howto_command_parses():
    from dag.cli import build_parser

    commands = _howto_commands()
    assert len(commands) >= 20
    parser = build_parser()
    bad = []
    for page, argv in commands:
        try:
            parser.parse_args(argv)
        except SystemExit:
            bad.append(f"{page}: a2f {shlex.join(argv)}")
    assert bad == []


def test_readme_links_into_every_section_of_the_site():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    targets = re.findall(r"\]\((docs/[^)#\s]+|CHANGELOG\.md)(?:#[^)]*)?\)", readme)
    missing = [t for t in targets if not (ROOT / t).is_file()]
    assert missing == []
    sections = {t.split("/")[1] for t in targets if t.count("/") >= 2}
    assert sections == {"tutorial", "howto", "concepts", "reference"}
    assert "docs/benchmarks.md" in targets and len(readme.splitlines()) < 150
