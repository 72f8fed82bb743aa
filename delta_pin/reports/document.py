"""A report as a list of blocks, written as Markdown and as one self-contained HTML page.

A block is ``("h1" | "h2" | "h3" | "p", text)``, ``("ul", items)``,
``("table", header, rows)``, ``("img", file name in the output folder, caption)`` or
``("view", an HTML page in the output folder, caption)``. Text is Markdown (inline code,
emphasis). The HTML page is the same Markdown rendered by markdown-it-py (CommonMark with
tables), with every figure embedded as a data URI and every view (a run's 3D animation)
as an inline frame holding the page itself, so the two files never say different things and
the HTML needs nothing beside it.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

from markdown_it import MarkdownIt

from ..io.files import write_atomically

_STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
          "table{border-collapse:collapse;font-size:0.9em}"
          "td,th{border:1px solid #bbb;padding:4px 6px;vertical-align:top}"
          "img{max-width:100%}code{background:#f3f3f3;padding:0 2px}")


def table_cell(value: object) -> str:
    """A value as one Markdown table cell: pipes escaped, line breaks folded."""
    return " ".join(str(value).split("\n")).replace("|", "\\|")


def plant_backend_text(backends: set, reason: str | None) -> str:
    """What ran the plant, for a report: the compiled kernel or the Python plant (and why)."""
    if backends == {"native"}:
        return "Plant backend: native (the compiled kernel)."
    why = f" because the compiled kernel was unavailable ({reason})" if reason else ""
    names = ", ".join(sorted(str(b) for b in backends)) or "none"
    return (f"Plant backend: {names}{why}; the Python plant gives the same results, "
            "4-5x more slowly.")


def loop_text(loops: set) -> str:
    """Where the sampled loop ran, for a report: compiled, Python, or both (per run)."""
    if not loops:
        return ""
    if loops == {"native"}:
        return "Loop: compiled (the whole sampled loop in the kernel)."
    if loops == {"python"}:
        return ("Loop: Python (a controller without a C form, or the Python plant; the "
                "compiled loop gives the same records).")
    return ("Loop: compiled where the controller has a C form, Python for the others (the "
            "same records either way; `results.csv` says which for each run).")


def to_markdown(blocks: list[tuple], image_source=None, view_source=None) -> str:
    """Blocks as Markdown.

    ``image_source(name)`` maps an image file to its link target, ``view_source(name,
    caption)`` a view to raw HTML (a link to the page when None).
    """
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
            lines.append("| " + " | ".join(table_cell(h) for h in b[1]) + " |")
            lines.append("|" + "---|" * len(b[1]))
            lines += ["| " + " | ".join(table_cell(c) for c in row) + " |" for row in b[2]]
            lines.append("")
        elif kind == "img":
            target = b[1] if image_source is None else image_source(b[1])
            lines += [f"![{b[2]}]({target})", ""]
        elif kind == "view":
            lines += [f"[{b[2]}]({b[1]})" if view_source is None
                      else view_source(b[1], b[2]), ""]
    return "\n".join(lines)


def markdown_renderer() -> MarkdownIt:
    """The renderer of the reports' HTML: CommonMark with GitHub-style tables."""
    return MarkdownIt("commonmark").enable("table")


def to_html(blocks: list[tuple], folder: Path, title: str = "delta-pin report") -> str:
    """Blocks as one self-contained HTML page (images read from ``folder``, embedded)."""
    def embedded(name: str) -> str:
        data = base64.b64encode((folder / name).read_bytes()).decode()
        return f"data:image/png;base64,{data}"

    def framed(name: str, caption: str) -> str:  # one line: an HTML block of CommonMark
        page = html.escape((folder / name).read_text(), quote=True).replace("\n", "&#10;")
        return (f'<iframe title="{html.escape(caption)}" srcdoc="{page}" '
                'style="width:100%;height:600px;border:1px solid #bbb"></iframe>')

    body = markdown_renderer().render(to_markdown(blocks, embedded, framed))
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
            f"</title><style>{_STYLE}</style></head><body>\n{body}</body></html>\n")


def write_markdown_and_html(blocks: list[tuple], out: Path,
                            title: str = "delta-pin report") -> list[Path]:
    """Write ``report.md`` and ``report.html`` (figures must already be in ``out``)."""
    md, page = out / "report.md", out / "report.html"
    write_atomically(md, to_markdown(blocks))
    write_atomically(page, to_html(blocks, out, title))
    return [md, page]
