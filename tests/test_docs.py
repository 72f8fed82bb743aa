"""The project carries its own documents: every relative link resolves inside the repository."""

from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest
from _markdown import assert_tables_parse, links

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").rglob("*.md"))]


def _relative_targets(path: Path) -> list[str]:
    out = []
    for target in links(path.read_text()):
        parsed = urlparse(target)
        if parsed.scheme or target.startswith("#"):
            continue
        out.append(unquote(parsed.path))
    return out


@pytest.mark.parametrize("path", DOCUMENTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve_inside_the_repository(path):
    for target in _relative_targets(path):
        resolved = (path.parent / target).resolve()
        assert resolved.is_relative_to(ROOT), f"{path.name}: {target} leaves the repository"
        assert resolved.exists(), f"{path.name}: {target} does not exist"


@pytest.mark.parametrize("path", DOCUMENTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_tables_parse(path):
    assert_tables_parse(path.read_text())


@pytest.mark.slow
def test_nothing_points_outside_the_repository():
    needle = "../" + "shared"  # split, so this file does not match itself
    hits = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*")
            if p.is_file() and p.suffix in (".py", ".md", ".toml", ".cpp", ".txt")
            and ".venv" not in p.parts and needle in p.read_text(errors="ignore")]
    assert hits == []


def test_the_paper_notes_are_in_docs():
    for name in ("reading-the-paper.md", "conventions.md", "pinocchio-notes.md"):
        assert (ROOT / "docs" / name).is_file()
    cited = {p for p in (ROOT / "delta_pin").rglob("*.py")
             if "reading-the-paper.md" in p.read_text()}
    assert cited, "the code cites the notes on the paper"
    for p in cited:
        assert "docs/reading-the-paper.md" in p.read_text(), p


def test_the_readme_is_short_and_points_into_the_docs():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 300
    linked = {t for t in links(text) if t.startswith("docs/")}
    assert "docs/tutorials/first-study.md" in linked and "docs/reference/command-line.md" in linked


def test_every_page_is_in_the_sites_navigation():
    """A page left out of mkdocs.yml's nav is a page nobody finds."""
    nav = (ROOT / "mkdocs.yml").read_text()
    pages = {str(p.relative_to(ROOT / "docs")) for p in (ROOT / "docs").rglob("*.md")}
    assert {p for p in pages if p not in nav} == set()


@pytest.mark.slow
def test_the_site_builds_with_warnings_as_errors(tmp_path):
    """``mkdocs build --strict``: every link, anchor and API page resolves."""
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                          str(tmp_path / "site")], cwd=ROOT, capture_output=True, text=True,
                         env={**__import__("os").environ, "NO_MKDOCS_2_WARNING": "1"})
    assert run.returncode == 0, run.stderr[-3000:]
    assert (tmp_path / "site" / "reference" / "api" / "robot" / "index.html").is_file()
