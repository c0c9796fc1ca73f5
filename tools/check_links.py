#!/usr/bin/env python3
"""Check that every relative link of the given Markdown files points at a file that exists.

    tools/check_links.py README.md docs [...]

A directory argument means every ``*.md`` under it, but for ``generated/``:
those pages are written relative to the page that includes them, and MkDocs
checks them there. Links and images
(``[text](target)``, ``![alt](target)``, ``<img src=...>``) outside code are
checked; absolute URLs (``https:``, ``mailto:``) and pure anchors (``#x``) are
skipped; a target's ``#anchor`` and ``?query`` are cut off first. Absolute
paths are refused: the docs must work in any checkout. MkDocs checks the
anchors inside docs/ itself (``validation:`` in mkdocs.yml).

Exit code 1, with one line per broken link, when any link is broken.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
IMG = re.compile(r"<img\b[^>]*\bsrc=\"([^\"]+)\"")
FENCE = re.compile(r"^\s*(```|~~~)")
CODE = re.compile(r"`[^`\n]*`")


def links(text: str):
    """(line number, target) of every link outside fenced blocks and inline code."""
    fenced = False
    for no, line in enumerate(text.splitlines(), start=1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if fenced:
            continue
        line = CODE.sub("", line)
        for rx in (LINK, IMG):
            for m in rx.finditer(line):
                yield no, m.group(1)


def broken(path: Path) -> list[str]:
    out = []
    for no, target in links(path.read_text()):
        if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target) or target.startswith("#"):
            continue
        if target.startswith("/"):
            out.append(f"{path}:{no}: absolute link {target}")
            continue
        rel = target.split("#", 1)[0].split("?", 1)[0]
        if rel and not (path.parent / rel).exists():
            out.append(f"{path}:{no}: {target} does not exist")
    return out


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    files: list[Path] = []
    for arg in argv:
        p = Path(arg)
        files += sorted(f for f in p.rglob("*.md") if "generated" not in f.parts) if p.is_dir() else [p]
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        print(f"check_links: no such file: {', '.join(missing)}", file=sys.stderr)
        return 2
    bad = [line for f in files for line in broken(f)]
    for line in bad:
        print(line, file=sys.stderr)
    print(f"check_links: {len(files)} files, {len(bad)} broken links")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
