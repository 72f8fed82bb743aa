"""Reports as lists of blocks, written both as Markdown and as self-contained HTML.

A block is ``("h1" | "h2" | "h3" | "p", text)``, ``("ul", items)``,
``("table", header, rows)`` or ``("img", file name in the output folder, caption)``.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path


def to_markdown(blocks: list[tuple]) -> str:
    """Blocks as Markdown."""
    lines = []
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            lines += ["#" * int(kind[1]) + " " + b[1], ""]
        elif kind == "p":
            lines += [b[1], ""]
        elif kind == "ul":
            lines += [f"- {x}" for x in b[1]] + [""]
        elif kind == "table":
            lines.append("| " + " | ".join(b[1]) + " |")
            lines.append("|" + "---|" * len(b[1]))
            lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |"
                      for row in b[2]]
            lines.append("")
        elif kind == "img":
            lines += [f"![{b[2]}]({b[1]})", ""]
    return "\n".join(lines)


def to_html(blocks: list[tuple], folder: Path, title: str = "delta-pin report") -> str:
    """Blocks as one self-contained HTML page (images read from ``folder``, embedded)."""
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'>",
             "<title>" + html.escape(title) + "</title><style>body{font-family:sans-serif;"
             "max-width:1100px;margin:2em auto;line-height:1.4}table{border-collapse:collapse;"
             "font-size:0.9em}td,th{border:1px solid #bbb;padding:4px 6px;vertical-align:top}"
             "img{max-width:100%}</style></head><body>"]
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "h3", "p"):
            text = html.escape(b[1]).replace("*The paper:*", "<em>The paper:</em>")
            parts.append(f"<{kind}>{text}</{kind}>")
        elif kind == "ul":
            parts.append("<ul>" + "".join(f"<li>{html.escape(x)}</li>" for x in b[1]) + "</ul>")
        elif kind == "table":
            head = "".join(f"<th>{html.escape(h)}</th>" for h in b[1])
            body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row)
                           + "</tr>" for row in b[2])
            parts.append(f"<table><tr>{head}</tr>{body}</table>")
        elif kind == "img":
            data = base64.b64encode((folder / b[1]).read_bytes()).decode()
            parts.append(f"<figure><img alt='{html.escape(b[2])}' "
                         f"src='data:image/png;base64,{data}'></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_markdown_and_html(blocks: list[tuple], out: Path,
                            title: str = "delta-pin report") -> list[Path]:
    """Write ``report.md`` and ``report.html`` (figures must already be in ``out``)."""
    md, page = out / "report.md", out / "report.html"
    md.write_text(to_markdown(blocks))
    page.write_text(to_html(blocks, out, title))
    return [md, page]
