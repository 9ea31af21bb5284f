"""The documentation site (`make docs`, docs/api/mkdocs.yml) builds without a warning, documents the
public API, and has no broken link.

The site is built once, into a temporary folder, with MkDocs's --strict (any warning fails the
build). Then two checks of our own, independent of MkDocs's: every name in the ``__all__`` of each
package users import has an entry in the reference (its object inventory), and every local link
and image of every page leads to a file of the site, and to an element of it where it names one.
"""

from __future__ import annotations

import html.parser
import importlib
import posixpath
import subprocess
import sys
import urllib.parse
import zlib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "docs" / "api" / "mkdocs.yml"
PUBLIC_PACKAGES = [
    "tipcue",
    "tipcue.env",
    "tipcue.orbit",
    "tipcue.attitude",
    "tipcue.mission",
    "tipcue.policies",
    "tipcue.rl",
    "tipcue.benchmark",
    "tipcue.render",
]

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    site_dir = tmp_path_factory.mktemp("site")
    built = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(CONFIG), "-d", str(site_dir)],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )
    assert built.returncode == 0, f"the strict docs build failed:\n{built.stdout}\n{built.stderr}"
    return site_dir


def inventory_names(site: Path) -> set[str]:
    """The identifiers of a Sphinx objects.inv (v2: four header lines, then zlib'd 'name domain:role ...')."""
    header_and_body = (site / "objects.inv").read_bytes().split(b"\n", 4)
    assert header_and_body[0] == b"# Sphinx inventory version 2"
    lines = zlib.decompress(header_and_body[4]).decode().splitlines()
    return {line.split(" ", 1)[0] for line in lines if line.strip()}


def test_reference_documents_every_public_name(site):
    documented = inventory_names(site)
    missing = []
    for package in PUBLIC_PACKAGES:
        assert package in documented, f"the reference has no page section for {package}"
        for name in importlib.import_module(package).__all__:
            if name.startswith("__"):  # __version__
                continue
            # under the package's own name, or where the package loads it from lazily (tipcue.rl.ppo.PPOTrainer)
            if f"{package}.{name}" not in documented and not any(
                entry.startswith(f"{package}.") and entry.endswith(f".{name}") for entry in documented
            ):
                missing.append(f"{package}.{name}")
    assert not missing, f"public names with no entry in the API reference (add them to docs/api/*.md): {missing}"


class _LinksAndIds(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.links: list[str] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag, attrs):
        for key, value in attrs:
            if key == "id" and value:
                self.ids.add(value)
            elif value is not None and (key, tag) in {("href", "a"), ("href", "link"), ("src", "img"), ("src", "script")}:
                self.links.append(value)


def test_every_local_link_of_the_site_resolves(site):
    pages = {}
    for page in site.rglob("*.html"):
        parsed = _LinksAndIds()
        parsed.feed(page.read_text(encoding="utf-8"))
        pages[page.relative_to(site).as_posix()] = parsed
    assert {"index.html", "api/index.html", "api/env.html"} <= set(pages)
    broken = []
    for page_path, parsed in pages.items():
        if page_path == "404.html":  # the theme writes it with links from the site's root
            continue
        for link in parsed.links:
            url = urllib.parse.urlsplit(link)
            if url.scheme or url.netloc or link.startswith("/"):
                continue
            target = posixpath.normpath(posixpath.join(posixpath.dirname(page_path), urllib.parse.unquote(url.path)))
            if not url.path:  # "#anchor": this page
                target = page_path
            elif not (site / target).is_file():
                broken.append(f"{page_path}: {link} (no file {target})")
                continue
            if url.fragment and target.endswith(".html") and url.fragment not in pages[target].ids:
                broken.append(f"{page_path}: {link} (no id {url.fragment!r} in {target})")
    assert not broken, "broken links in the built site:\n" + "\n".join(broken)
