"""The docs check themselves: the `rig` synopsis in docs/operating.md is the parser's own, every
section the code cites (`docs/performance.md, "Real time"`) is a heading of that page, and every
relative link in README.md and docs/*.md reaches a file (and, with `#anchor`, a heading).

`python tests/unit/test_docs.py --write` rewrites the synopsis block from the parser."""
from __future__ import annotations

import argparse
import ast
import functools
import re
import sys
import tokenize
from collections.abc import Iterator
from pathlib import Path

from aofc_rig.cli.arguments import parser

REPO = next(p for p in Path(__file__).resolve().parents if (p / "README.md").is_file())
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
SYNOPSIS_PAGE = REPO / "docs" / "operating.md"
BEGIN, END = "<!-- rig synopsis begin -->", "<!-- rig synopsis end -->"
CITATION = re.compile(r'(README(?:\.md)?|docs/[a-z-]+\.md), "([^"]+)"')
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)


def synopsis() -> str:
    """One usage line per `rig` subcommand (its verbs for `rig bag`, `rig topic`, ...), in the
    parser's order, wrapped as on a terminal 100 columns wide, whatever the terminal."""
    lines: list[str] = []

    def walk(command: argparse.ArgumentParser, prog: str) -> None:
        subs = [a for a in command._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            command.prog = prog
            command.formatter_class = functools.partial(argparse.HelpFormatter, width=100)
            usage = command.format_usage().removeprefix("usage: ").rstrip()
            lines.append(usage.replace("\n" + " " * len("usage: "), "\n"))
        for name, child in (subs[0].choices.items() if subs else ()):
            walk(child, f"{prog} {name}")

    walk(parser(), "rig")
    return "```\n" + "\n".join(lines) + "\n```"


def _prose(page: Path) -> str:
    """The page without its fenced code blocks (a `# comment` in a shell block is no heading)."""
    return FENCE.sub("", page.read_text())


def headings(page: Path) -> list[str]:
    """Each markdown heading's text, without its #s and trailing whitespace."""
    return [m.group(1).strip() for m in re.finditer(r"^#{1,6}[ \t]+(.*)$", _prose(page), re.M)]


def slugs(page: Path) -> set[str]:
    """The anchors GitHub gives the headings: lowercase, punctuation but - and _ dropped, spaces
    to -, a repeated slug numbered -1, -2, ..."""
    seen: dict[str, int] = {}
    out = set()
    for text in headings(page):
        slug = re.sub(r"[^\w\- ]", "", text.lower()).replace(" ", "-")
        out.add(f"{slug}-{seen[slug]}" if slug in seen else slug)
        seen[slug] = seen.get(slug, 0) + 1
    return out


def _texts(module: Path) -> Iterator[str]:
    """A module's strings, as Python reads them (escapes undone, adjacent literals joined), and
    its comments."""
    for node in ast.walk(ast.parse(module.read_text(), str(module))):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            yield node.value
    with module.open("rb") as source:
        yield from (t.string for t in tokenize.tokenize(source.readline) if t.type == tokenize.COMMENT)


def citations() -> set[tuple[str, str, str]]:
    """(module, page, heading) of every section cited under src/, whitespace in the heading
    collapsed (a docstring may break it over two lines)."""
    found = set()
    for module in sorted((REPO / "src").rglob("*.py")):
        for text in _texts(module):
            for page, heading in CITATION.findall(text):
                page = "README.md" if page.startswith("README") else page
                found.add((str(module.relative_to(REPO)), page, " ".join(heading.split())))
    return found


def test_the_rig_synopsis_is_the_parsers():
    text = SYNOPSIS_PAGE.read_text()
    assert BEGIN in text and END in text, f"{SYNOPSIS_PAGE.name} lacks the synopsis markers"
    assert text.split(BEGIN)[1].split(END)[0].strip() == synopsis(), "stale: python tests/unit/test_docs.py --write"


def test_every_section_the_code_cites_exists():
    cited = citations()
    assert cited, "no citation found under src/: the pattern no longer matches the code's"
    missing = [f"{module}: {page}, {heading!r}" for module, page, heading in sorted(cited)
               if not (REPO / page).is_file() or heading not in headings(REPO / page)]
    assert not missing, "\n".join(missing)


def test_every_relative_link_resolves():
    broken = []
    for page in PAGES:
        for target in LINK.findall(re.sub(r"`[^`\n]*`", "", _prose(page))):
            if re.match(r"[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
                continue
            path, _, anchor = target.partition("#")
            linked = (page.parent / path).resolve() if path else page
            if not linked.exists() or (anchor and (linked.suffix != ".md" or anchor not in slugs(linked))):
                broken.append(f"{page.relative_to(REPO)}: {target}")
    assert not broken, "\n".join(broken)


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/unit/test_docs.py --write  (rewrites the rig synopsis in docs/operating.md)")
    head, rest = SYNOPSIS_PAGE.read_text().split(BEGIN, 1)
    SYNOPSIS_PAGE.write_text(f"{head}{BEGIN}\n{synopsis()}\n{END}{rest.split(END, 1)[1]}")
    print(f"wrote the rig synopsis into {SYNOPSIS_PAGE.relative_to(REPO)}")
