"""A small Markdown to HTML converter for the report's REPORT.md and the benchmark's README.md.

Only what those files use: headings, paragraphs, tables, lists, fenced code, inline code, bold, italics,
links (kept as text: the page makes no request, not even on a click) and images (embedded as data URIs
when the folder holds the file, else their alt text). Every piece of text is HTML-escaped.
"""

from __future__ import annotations

import base64
import html
import re

_INLINE = re.compile(r"(`[^`]+`)|(\*\*[^*]+\*\*)|(\*[^*\s][^*]*\*)|(!?\[[^\]]*\]\([^)]*\))")


def _inline(text: str, figures: dict) -> str:
    out, pos = [], 0
    for m in _INLINE.finditer(text):
        out.append(html.escape(text[pos:m.start()]))
        tok = m.group(0)
        if tok.startswith("`"):
            out.append(f"<code>{html.escape(tok[1:-1])}</code>")
        elif tok.startswith("**"):
            out.append(f"<strong>{html.escape(tok[2:-2])}</strong>")
        elif tok.startswith("*"):
            out.append(f"<em>{html.escape(tok[1:-1])}</em>")
        else:
            label, target = re.match(r"!?\[([^\]]*)\]\(([^)]*)\)", tok).groups()
            name = target.split("/")[-1]
            if tok.startswith("!") and name in figures:
                data = base64.b64encode(figures[name]).decode("ascii")
                out.append(f'<img alt="{html.escape(label)}" title="{html.escape(name)}" '
                           f'src="data:image/png;base64,{data}">')
            else:
                out.append(f'<span class="link" title="{html.escape(target)}">{_inline(label, figures)}</span>')
        pos = m.end()
    out.append(html.escape(text[pos:]))
    return "".join(out)


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def to_html(text: str, figures: dict | None = None) -> str:
    """The HTML of a Markdown text; ``figures`` maps file names to PNG bytes for the images."""
    figures = figures or {}
    lines = text.splitlines()
    out, i = [], 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            j = i + 1
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            out.append("<pre>" + html.escape("\n".join(lines[i + 1:j])) + "</pre>")
            i = j + 1
        elif re.match(r"^#{1,6} ", line):
            level = len(line) - len(line.lstrip("#"))
            out.append(f"<h{level + 1}>{_inline(line[level + 1:].strip(), figures)}</h{level + 1}>")
            i += 1
        elif line.lstrip().startswith("|"):
            rows = []
            while i < len(lines) and lines[i].lstrip().startswith("|"):
                if not re.fullmatch(r"[\s|:-]+", lines[i]):
                    rows.append(_cells(lines[i]))
                i += 1
            head, body = rows[0], rows[1:]
            out.append('<table class="md"><thead><tr>' + "".join(f"<th>{_inline(c, figures)}</th>" for c in head)
                       + "</tr></thead><tbody>" + "".join(
                           "<tr>" + "".join(f"<td>{_inline(c, figures)}</td>" for c in r) + "</tr>" for r in body)
                       + "</tbody></table>")
        elif re.match(r"^\s*([-*]|\d+\.) ", line):
            items = []
            while i < len(lines) and lines[i].strip():
                if re.match(r"^\s*([-*]|\d+\.) ", lines[i]):
                    items.append(re.sub(r"^\s*([-*]|\d+\.) ", "", lines[i]))
                else:
                    items[-1] += " " + lines[i].strip()
                i += 1
            out.append("<ul>" + "".join(f"<li>{_inline(t, figures)}</li>" for t in items) + "</ul>")
        elif not line.strip() or line.strip().startswith("<!--"):
            i += 1
        else:
            para = []
            while i < len(lines) and lines[i].strip() and not re.match(r"^(#{1,6} |\||```|\s*([-*]|\d+\.) )",
                                                                        lines[i].lstrip()):
                para.append(lines[i].strip())
                i += 1
            out.append(f"<p>{_inline(' '.join(para), figures)}</p>")
    return "\n".join(out)
