"""Read Markdown as a renderer does (markdown-it-py): tables and links."""

import re

from markdown_it import MarkdownIt


def _tokens(text: str):
    return MarkdownIt("commonmark").enable("table").parse(text)


def table_shapes(text: str) -> list[tuple[int, list[int]]]:
    """Per table: the header's column count and each body row's cell count."""
    shapes, header, rows, in_head, cells = [], 0, [], False, 0
    for tok in _tokens(text):
        if tok.type == "table_open":
            header, rows = 0, []
        elif tok.type == "thead_open":
            in_head = True
        elif tok.type == "thead_close":
            in_head = False
        elif tok.type == "tr_open":
            cells = 0
        elif tok.type in ("th_open", "td_open"):
            cells += 1
        elif tok.type == "tr_close":
            if in_head:
                header = cells
            else:
                rows.append(cells)
        elif tok.type == "table_close":
            shapes.append((header, rows))
    return shapes


def pipe_rows(text: str) -> int:
    """How many lines look like table rows (start with a pipe) outside code blocks."""
    count, fenced = 0, False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and line.lstrip().startswith("|"):
            count += 1
    return count


def links(text: str) -> list[str]:
    """Every link and image target."""
    out = []
    stack = list(_tokens(text))
    while stack:
        tok = stack.pop(0)
        if tok.children:
            stack[:0] = tok.children
        if tok.type == "link_open":
            out.append(tok.attrs["href"])
        elif tok.type == "image":
            out.append(tok.attrs["src"])
    return out


def _raw_tables(text: str) -> list[list[str]]:
    """Consecutive pipe lines outside code fences, as tables of raw lines."""
    tables, current, fenced = [], [], False
    for line in text.splitlines() + [""]:
        if line.startswith("```"):
            fenced = not fenced
        if not fenced and line.lstrip().startswith("|"):
            current.append(line.strip())
        elif current:
            tables.append(current)
            current = []
    return tables


def _cells(line: str) -> int:
    """GFM's split of a row: on every pipe not escaped by a backslash."""
    return len(re.split(r"(?<!\\)\|", line)) - 2


def assert_tables_parse(text: str) -> int:
    """Every table parses as one, and every row has its header's number of cells.

    A renderer pads or cuts a row to the header's width, so the rendered cell count cannot
    show an unescaped pipe; the raw rows are split as GFM splits them instead. Returns the
    number of tables.
    """
    shapes = table_shapes(text)
    raw = _raw_tables(text)
    assert len(shapes) == len(raw), f"{len(raw)} pipe blocks but {len(shapes)} tables parsed"
    assert sum(2 + len(rows) for _, rows in shapes) == pipe_rows(text)
    for lines in raw:
        header = _cells(lines[0])
        for line in lines[2:]:
            assert _cells(line) == header, f"{header} columns in the header, not in: {line}"
    return len(shapes)
