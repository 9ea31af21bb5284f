"""MkDocs hooks of the tipcue site (docs/api/mkdocs.yml): Markdown from outside docs/, and the links
that leave docs/.

* Pages from outside docs/ (:data:`OUTSIDE_PAGES`): the README is the home page, train/README.md the
  page ``train.md``, the shipped policies' model cards the pages ``policies/*.md``.
* The Markdown is written for GitHub, where a list may follow a paragraph's line directly; Python's
  Markdown wants a blank line before it, which :func:`blank_line_before_lists` adds.
* A link is relative to its file's place in the repository, as on GitHub.
  Before MkDocs checks a page's links, each link is resolved there and, when it names
  - a page of the site (the README's ``docs/design.md``), it is rewritten to that page;
  - another file of the repository (``../tipcue/env/core.py``), it is rewritten to a copy of the
    file in the site, under ``source/``, so that the site stands alone;
  - anything else (a path that does not exist, a folder), it is left as it is, for MkDocs to report:
    the strict build fails on it as on any broken link between pages.
"""

from __future__ import annotations

import posixpath
import re
import urllib.parse
from pathlib import Path

from markdown import Extension
from markdown.treeprocessors import Treeprocessor
from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File

REPO = Path(__file__).resolve().parents[2]
SOURCE_COPIES = "source"  # the site's folder of copied repository files


def outside_pages() -> dict[str, str]:
    """Repository path -> site path of each Markdown file from outside docs/ that the site renders."""
    pages = {"README.md": "index.md", "train/README.md": "train.md"}
    for card in sorted((REPO / "tipcue/policies/trained").glob("*.md")):
        pages[card.relative_to(REPO).as_posix()] = f"policies/{card.name}"
    return pages


OUTSIDE_PAGES = outside_pages()

_state: dict = {"page_file": None, "files": None, "config": None}


def on_config(config):
    config.markdown_extensions.append(_RepositoryLinks())
    return config


def on_files(files, config):
    for repo_path, site_path in OUTSIDE_PAGES.items():
        if files.get_file_from_path(site_path) is not None:
            raise PluginError(f"docs/{site_path} and {repo_path} would both be the page {site_path}; remove one")
        files.append(File.generated(config, site_path, abs_src_path=str(REPO / repo_path)))
    _state.update(files=files, config=config)
    return files


def on_page_markdown(markdown, page, config, files):
    _state["page_file"] = page.file  # the page whose links the tree processor is about to rewrite
    return blank_line_before_lists(markdown)


LIST_ITEM = re.compile(r"^\s*([-*+]|1[.)])\s+\S")  # the items that may interrupt a paragraph on GitHub


def blank_line_before_lists(markdown: str) -> str:
    """``markdown`` with a blank line between a paragraph's line and a list item right under it."""
    out: list[str] = []
    in_fence = False
    previous = ""
    for line in markdown.split("\n"):
        if line.lstrip().startswith(("```", "~~~")):
            in_fence = not in_fence
        elif (
            not in_fence
            and LIST_ITEM.match(line)
            and previous.strip()
            and not LIST_ITEM.match(previous)
            and not previous.startswith((" ", "\t", "|", ">", "<"))  # a list item's own lines, a table, a quote, HTML
        ):
            out.append("")
        out.append(line)
        previous = line
    return "\n".join(out)


def _repository_path(file: File) -> str | None:
    try:
        return Path(file.abs_src_path).resolve().relative_to(REPO).as_posix()
    except (TypeError, ValueError):  # generated without a source, or outside the repository
        return None


def _site_path(repo_path: str) -> str | None:
    """The site path that a repository file has in the site, copying it in when it has none."""
    docs_dir = Path(_state["config"].docs_dir).resolve().relative_to(REPO).as_posix()
    if repo_path.startswith(docs_dir + "/"):
        return repo_path[len(docs_dir) + 1:]
    if repo_path in OUTSIDE_PAGES:
        return OUTSIDE_PAGES[repo_path]
    if repo_path.startswith("../") or not (REPO / repo_path).is_file():
        return None
    site_path = f"{SOURCE_COPIES}/{repo_path}"
    files = _state["files"]
    if files.get_file_from_path(site_path) is None:
        files.append(File.generated(_state["config"], site_path, abs_src_path=str(REPO / repo_path)))
    return site_path


def rewrite_link(url: str, page_file: File) -> str:
    """``url`` as written in ``page_file`` -> the same target in the site (unchanged if none)."""
    parts = urllib.parse.urlsplit(url)
    if parts.scheme or parts.netloc or not parts.path or parts.path.startswith("/"):
        return url
    page_repo_path = _repository_path(page_file)
    if page_repo_path is None:
        return url
    target = posixpath.normpath(posixpath.join(posixpath.dirname(page_repo_path), urllib.parse.unquote(parts.path)))
    site_path = _site_path(target)
    if site_path is None:
        return url
    relative = posixpath.relpath(site_path, posixpath.dirname(page_file.src_uri) or ".")
    return urllib.parse.urlunsplit(("", "", urllib.parse.quote(relative), parts.query, parts.fragment))


class _RepositoryLinksProcessor(Treeprocessor):
    def run(self, root):
        page_file = _state["page_file"]
        if page_file is None:
            return None
        for element in root.iter():
            for attribute in ("href", "src"):
                url = element.get(attribute)
                if url is not None:
                    element.set(attribute, rewrite_link(url, page_file))
        return None


class _RepositoryLinks(Extension):
    def extendMarkdown(self, md):
        # before MkDocs's own link checks and rewriting ("relpath", priority 0)
        md.treeprocessors.register(_RepositoryLinksProcessor(md), "tipcue_repository_links", 1)
