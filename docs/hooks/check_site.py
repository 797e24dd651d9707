"""Check a built site (``make docs`` runs it on site/; tests/test_docs.py too).

- every internal link (``href`` and ``src`` of every page, relative, with its ``#anchor``)
  points to a file of the site, and the anchor to an ``id`` in that page;
- nothing is fetched from the network: no ``<script src>``, ``<link href>``, ``<img src>`` or
  ``<iframe src>`` with an http(s) or protocol-relative address (the site works offline;
  links the reader follows, ``<a href="https://...">``, are allowed).

``python docs/hooks/check_site.py SITE``: prints each problem (page: what) and exits 1 if any.
"""
from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

FETCHED = {"script": "src", "link": "href", "img": "src", "iframe": "src", "source": "src",
           "video": "src", "audio": "src", "embed": "src"}


class _Page(HTMLParser):
    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.ids, self.links, self.fetched = set(), [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if a.get("id"):
            self.ids.add(a["id"])
        if tag == "a" and a.get("name"):
            self.ids.add(a["name"])
        for key in ("href", "src"):
            if a.get(key):
                self.links.append((tag, a[key]))
        if tag in FETCHED and a.get(FETCHED[tag]):
            self.fetched.append((tag, a[FETCHED[tag]]))


def _parse(path):
    page = _Page()
    page.feed(path.read_text(encoding="utf-8", errors="replace"))
    return page


def problems(site):
    """The list of problems of the site in the folder ``site``, each 'page: what'."""
    site = Path(site).resolve()
    pages = {p: _parse(p) for p in site.rglob("*.html")}
    out = []
    for path, page in sorted(pages.items()):
        rel = path.relative_to(site)
        for tag, url in page.fetched:
            if url.startswith(("http:", "https:", "//")):
                out.append(f"{rel}: <{tag}> fetches {url} from the network")
        for tag, url in page.links:
            parts = urlsplit(url)
            if parts.scheme or url.startswith("//"):
                continue                     # external (http, mailto, data: ...)
            if not parts.path:
                target = path
            elif parts.path.startswith("/"):     # from the site's root (the 404 page's links)
                target = (site / unquote(parts.path).lstrip("/")).resolve()
            else:
                target = (path.parent / unquote(parts.path)).resolve()
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                out.append(f"{rel}: <{tag}> {url}: no such file")
                continue
            if parts.fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else _parse(target).ids
                if unquote(parts.fragment) not in ids:
                    out.append(f"{rel}: <{tag}> {url}: no anchor '{parts.fragment}'")
    return out


def main(argv=None):
    args = sys.argv[1:] if argv is None else argv
    site = Path(args[0] if args else "site")
    if not (site / "index.html").exists():
        print(f"{site}: no index.html (build the site first: make docs)", file=sys.stderr)
        return 1
    found = problems(site)
    for p in found:
        print(p, file=sys.stderr)
    n = sum(1 for _ in site.rglob("*.html"))
    print(f"{site}: {n} pages, {len(found)} problems", file=sys.stderr)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
