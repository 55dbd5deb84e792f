"""The documentation site loads nothing from outside (issue 25): no ``http(s)://`` (or ``//``)
URL in what a browser fetches by itself (``src``/``href``/``data``/``srcset`` of script, link,
img, iframe, object, embed, source, video, audio; ``url(...)`` and ``@import`` of the CSS
files). Plain links in the text (``<a href>``) are not loads and stay allowed.

Run on a built site (CI runs it after sphinx-build, .ci/run):

    python tests/test_docs_offline.py docs/_build/html

Under pytest: the checker on small pages, and on a built site when one is there
(``docs/_build/html`` or ``$SERVO_UIO_DOCS_HTML``).
"""
from __future__ import annotations

import os
import re
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LOADING_TAGS = {"script", "link", "img", "iframe", "object", "embed", "source", "video", "audio", "track", "input"}
LOADING_ATTRIBUTES = {"src", "href", "data", "srcset", "poster"}
#: <link rel=...> kinds that name a page without loading anything.
NOT_LOADED_LINKS = {"canonical", "alternate", "author", "license", "next", "prev", "search", "index", "help"}
_EXTERNAL = re.compile(r"^\s*(https?:)?//", re.IGNORECASE)
_CSS_URL = re.compile(r"""(?:url\(\s*['"]?|@import\s+['"])\s*((?:https?:)?//[^'")\s]+)""", re.IGNORECASE)


class _Loads(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.external: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag not in LOADING_TAGS:
            return
        values = dict(attrs)
        if tag == "link" and set((values.get("rel") or "").lower().split()) <= NOT_LOADED_LINKS and values.get("rel"):
            return
        for name, value in attrs:
            if name in LOADING_ATTRIBUTES and value:
                urls = [part.strip().split(" ")[0] for part in value.split(",")] if name == "srcset" else [value]
                self.external += [f"<{tag} {name}={u}>" for u in urls if _EXTERNAL.match(u)]

    handle_startendtag = handle_starttag


def external_loads_of_html(text: str) -> list[str]:
    """What an HTML page would fetch from outside by itself."""
    parser = _Loads()
    parser.feed(text)
    parser.close()
    return parser.external


def external_loads_of_css(text: str) -> list[str]:
    return [f"url({u})" for u in _CSS_URL.findall(text)]


def external_loads(site: Path) -> dict[str, list[str]]:
    """Each page or stylesheet of a built site with what it loads from outside (none: absent)."""
    found = {}
    for path in sorted(site.rglob("*")):
        if path.suffix not in (".html", ".css") or not path.is_file() or ".doctrees" in path.parts:
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        loads = external_loads_of_html(text) if path.suffix == ".html" else external_loads_of_css(text)
        if loads:
            found[os.fspath(path.relative_to(site))] = loads
    return found


# ------------------------------------------------------------------------------- the tests

def test_a_script_from_a_cdn_is_found_and_a_text_link_is_not():
    page = """<html><head>
    <script defer src="https://cdn.jsdelivr.net/npm/mathjax@4/tex-mml-chtml.js"></script>
    <script src="_static/local.js"></script>
    <link rel="stylesheet" href="//fonts.example.org/css">
    <link rel="canonical" href="https://example.org/docs/">
    </head><body><a href="https://github.com/x/y">the forge</a>
    <img src="_images/a.svg"><img srcset="a.png 1x, https://x.org/b.png 2x">
    <object data="http://x.org/diagram.svg"></object></body></html>"""
    assert external_loads_of_html(page) == [
        "<script src=https://cdn.jsdelivr.net/npm/mathjax@4/tex-mml-chtml.js>",
        "<link href=//fonts.example.org/css>",
        "<img srcset=https://x.org/b.png>",
        "<object data=http://x.org/diagram.svg>",
    ]


def test_css_imports_and_urls_from_outside_are_found():
    css = """@import "https://fonts.example.org/x.css"; .a { background: url('_static/i.png') }
    .b { src: url(https://x.org/f.woff2) format("woff2") }"""
    assert external_loads_of_css(css) == ["url(https://fonts.example.org/x.css)", "url(https://x.org/f.woff2)"]


def test_the_built_site_loads_nothing_from_outside():
    site = Path(os.environ.get("SERVO_UIO_DOCS_HTML", ROOT / "docs" / "_build" / "html"))
    if not (site / "index.html").is_file():
        pytest.skip(f"no built site at {site} (sphinx-build -b html docs {site}; CI checks it)")
    assert external_loads(site) == {}


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python tests/test_docs_offline.py SITE_DIR", file=sys.stderr)
        return 2
    site = Path(argv[0])
    if not (site / "index.html").is_file():
        print(f"error: {site}: no index.html (not a built site)", file=sys.stderr)
        return 2
    found = external_loads(site)
    for page, loads in found.items():
        print(f"{page}: loads from outside: {', '.join(loads)}", file=sys.stderr)
    pages = sum(1 for p in site.rglob("*.html") if ".doctrees" not in p.parts)
    print(f"{site}: {pages} pages, {len(found)} loading anything from outside")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
