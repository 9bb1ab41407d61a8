"""A tiny document model rendered to both Markdown and HTML, so report.md and report.html say the same.

Headings carry anchors (GitHub's rule for Markdown headings, the same ids in the HTML), so a contents list
links to them in both. A table may name the columns that hold verdicts ("pass", "MISS", "FAIL"): the HTML
colours those cells.
"""

from __future__ import annotations

import html
import re
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Heading:
    level: int
    text: str

    @property
    def anchor(self) -> str:
        return slug(self.text)


@dataclass(frozen=True, slots=True)
class Paragraph:
    text: str


@dataclass(frozen=True, slots=True)
class Bullets:
    items: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Table:
    headers: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    caption: str = ""
    verdict_columns: tuple[int, ...] = ()
    """Indices of the columns whose cells are verdicts (coloured in HTML)."""


@dataclass(frozen=True, slots=True)
class Image:
    path: str
    """Relative to the report."""
    caption: str


@dataclass(frozen=True, slots=True)
class Contents:
    """Links to the headings of the given levels that follow it in the document."""

    levels: tuple[int, ...] = (2,)
    title: str = "Contents"


Block = Heading | Paragraph | Bullets | Table | Image | Contents

PASS_WORDS: frozenset[str] = frozenset({"pass", "true", "ok"})
MISS_WORDS: frozenset[str] = frozenset({"miss", "fail", "false"})
"""Verdict words (case-insensitive, the cell's first word) coloured green / red in HTML."""


def slug(text: str) -> str:
    """GitHub's heading anchor: lower case, punctuation dropped except hyphens, spaces to hyphens."""
    kept = re.sub(r"[^\w\- ]", "", text.strip().lower())
    return kept.replace(" ", "-")


def _verdict_class(cell: str) -> str:
    first = cell.strip().split(" ", 1)[0].rstrip(":;,").lower() if cell.strip() else ""
    if first in PASS_WORDS:
        return "pass"
    if first in MISS_WORDS:
        return "miss"
    return ""


def _contents(blocks: Sequence[Block], at: int, contents: Contents) -> list[Heading]:
    return [b for b in blocks[at + 1 :] if isinstance(b, Heading) and b.level in contents.levels]


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render_markdown(blocks: Sequence[Block]) -> str:
    """GitHub-flavoured Markdown."""
    out: list[str] = []
    for i, b in enumerate(blocks):
        if isinstance(b, Heading):
            out.append(f"{'#' * b.level} {b.text}")
        elif isinstance(b, Paragraph):
            out.append(b.text)
        elif isinstance(b, Bullets):
            out.append("\n".join(f"- {item}" for item in b.items))
        elif isinstance(b, Table):
            lines = []
            if b.caption:
                lines.append(f"**{b.caption}**\n")
            lines.append("| " + " | ".join(_md_cell(h) for h in b.headers) + " |")
            lines.append("|" + "|".join("---" for _ in b.headers) + "|")
            lines.extend("| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows)
            out.append("\n".join(lines))
        elif isinstance(b, Contents):
            heads = _contents(blocks, i, b)
            indent = min(b.levels)
            items = [f"{'  ' * (h.level - indent)}- [{h.text}](#{h.anchor})" for h in heads]
            out.append(f"**{b.title}**\n\n" + "\n".join(items))
        else:
            out.append(f"![{b.caption}]({b.path})\n\n*{b.caption}*")
    return "\n\n".join(out) + "\n"


_STYLE = (
    "body{font-family:sans-serif;max-width:80em;margin:2em auto;padding:0 1em;line-height:1.4}"
    "table{border-collapse:collapse;margin:1em 0;font-size:90%;display:block;overflow-x:auto}"
    "th,td{border:1px solid #999;padding:.25em .6em}"
    "th{background:#eee}td{text-align:left;vertical-align:top}"
    "td.pass{background:#d9f2d9;color:#0a5a0a;font-weight:bold}"
    "td.miss{background:#f8d7d7;color:#8b0000;font-weight:bold}"
    "figure{margin:1em 0}img{max-width:100%}figcaption{font-style:italic}caption{font-weight:bold}"
    "nav ul{columns:2}"
)


def render_html(blocks: Sequence[Block], title: str) -> str:
    """A standalone HTML page (images referenced by relative path)."""
    e = html.escape
    out = [
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{e(title)}</title>",
        f"<style>{_STYLE}</style>",
    ]
    out.append("</head><body>")
    for i, b in enumerate(blocks):
        if isinstance(b, Heading):
            out.append(f"<h{b.level} id='{e(b.anchor, quote=True)}'>{e(b.text)}</h{b.level}>")
        elif isinstance(b, Paragraph):
            out.append(f"<p>{e(b.text)}</p>")
        elif isinstance(b, Bullets):
            out.append("<ul>" + "".join(f"<li>{e(item)}</li>" for item in b.items) + "</ul>")
        elif isinstance(b, Table):
            out.append(_html_table(b))
        elif isinstance(b, Contents):
            links = "".join(
                f"<li><a href='#{e(h.anchor, quote=True)}'>{e(h.text)}</a></li>"
                for h in _contents(blocks, i, b)
            )
            out.append(f"<nav><strong>{e(b.title)}</strong><ul>{links}</ul></nav>")
        else:
            out.append(
                f"<figure><img src='{e(b.path, quote=True)}' alt='{e(b.caption, quote=True)}'>"
                f"<figcaption>{e(b.caption)}</figcaption></figure>"
            )
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def _html_table(b: Table) -> str:
    e = html.escape
    cap = f"<caption>{e(b.caption)}</caption>" if b.caption else ""
    head = "".join(f"<th>{e(h)}</th>" for h in b.headers)
    rows = []
    for row in b.rows:
        cells = []
        for j, c in enumerate(row):
            cls = _verdict_class(c) if j in b.verdict_columns else ""
            cells.append(f"<td class='{cls}'>{e(c)}</td>" if cls else f"<td>{e(c)}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"
