"""One self-contained HTML page: inline CSS, images as data: URIs, the data as embedded JSON.

The page loads nothing (no network, no external CSS or JavaScript); its data block
(`<script type="application/json" id="opnav-data">`) holds the numbers the figures show,
for whoever wants to reuse them.
"""

from __future__ import annotations

import base64
import html
import json
from dataclasses import dataclass, field
from typing import Any

CSS = """
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; color: #1d2330; margin: 0;
       background: #f4f5f7; }
main { max-width: 1180px; margin: 0 auto; padding: 24px 28px 48px; background: #fff; }
h1 { font-size: 1.6em; margin: 0 0 4px; }
h2 { font-size: 1.2em; margin: 28px 0 8px; border-bottom: 1px solid #dde1e6; padding-bottom: 4px; }
p.sub { color: #5b6472; margin: 0 0 12px; }
table { border-collapse: collapse; font-size: 13px; margin: 8px 0; }
th, td { border: 1px solid #dde1e6; padding: 4px 8px; text-align: right; }
th { background: #eef1f5; }
td:first-child, th:first-child { text-align: left; }
td + td { white-space: nowrap; }
figure { margin: 12px 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { color: #5b6472; font-size: 13px; }
pre { background: #f6f8fa; padding: 10px; overflow: auto; font-size: 12px; max-height: 360px; }
"""


@dataclass(frozen=True)
class Image:
    """An image to embed: what it shows, and its bytes."""

    caption: str
    data: bytes
    mime: str = "image/png"

    def uri(self) -> str:
        return f"data:{self.mime};base64,{base64.b64encode(self.data).decode('ascii')}"


@dataclass
class Section:
    """A heading with, in order: paragraphs, tables (a header and rows each), images, preformatted text."""

    title: str
    paragraphs: list[str] = field(default_factory=list)
    tables: list[tuple[list[str], list[list[str]]]] = field(default_factory=list)
    images: list[Image] = field(default_factory=list)
    pre: str | None = None


def render(title: str, subtitle: str, sections: list[Section], data: dict[str, Any]) -> str:
    """The whole page as text; every string from a run is escaped."""
    e = html.escape
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{e(title)}</title><style>{CSS}</style></head><body><main>",
        f'<h1>{e(title)}</h1><p class="sub">{e(subtitle)}</p>',
    ]
    for s in sections:
        parts.append(f"<section><h2>{e(s.title)}</h2>")
        parts += [f"<p>{e(p)}</p>" for p in s.paragraphs]
        for head, rows in s.tables:
            parts.append("<table><thead><tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr></thead><tbody>")
            parts += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>" for row in rows]
            parts.append("</tbody></table>")
        for img in s.images:
            parts.append(
                f'<figure><img src="{img.uri()}" '
                f'alt="{e(img.caption)}"><figcaption>{e(img.caption)}</figcaption></figure>'
            )
        if s.pre is not None:
            parts.append(f"<pre>{e(s.pre)}</pre>")
        parts.append("</section>")
    parts.append(f'<script type="application/json" id="opnav-data">{embed_json(data)}</script>')
    parts.append("</main></body></html>\n")
    return "\n".join(parts)


def embed_json(data: dict[str, Any]) -> str:
    """JSON safe inside a <script> element: `</` and `<!--` cannot end or confuse it."""
    text = json.dumps(data, sort_keys=True, allow_nan=False)
    return text.replace("<", "\\u003c")
