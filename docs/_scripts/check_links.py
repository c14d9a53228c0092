"""The built site's internal links: every ``href``/``src`` without a scheme must name a file of the
site, and every ``#anchor`` an ``id`` of its page. ``python docs/_scripts/check_links.py docs/_build/html``
prints each broken link and exits 1 when there is one. External links are not fetched."""

from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit


class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.ids: set[str] = set()
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("id", "name"):
            if a.get(key):
                self.ids.add(a[key])
        for key in ("href", "src"):
            if a.get(key) and not (tag == "link" and a.get("rel") in ("preconnect", "dns-prefetch")):
                self.links.append(a[key])


def broken_links(site: Path) -> list[str]:
    pages: dict[Path, _Page] = {}
    for f in site.rglob("*.html"):
        if f.relative_to(site).parts[0] in ("_static", "_sources"):  # the theme's templates, not pages
            continue
        p = _Page()
        p.feed(f.read_text(encoding="utf-8", errors="replace"))
        pages[f.resolve()] = p
    bad = []
    for f, p in pages.items():
        for link in p.links:
            u = urlsplit(link)
            if u.scheme or u.netloc or link.startswith(("mailto:", "javascript:", "data:")):
                continue
            target = (f.parent / unquote(u.path)).resolve() if u.path else f
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                bad.append(f"{f.relative_to(site.resolve())}: {link} (no such file)")
            elif u.fragment and target in pages and unquote(u.fragment) not in pages[target].ids:
                bad.append(f"{f.relative_to(site.resolve())}: {link} (no such anchor)")
    return bad


def main() -> int:
    site = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/_build/html")
    if not (site / "index.html").is_file():
        print(f"{site}: no built site (bash scripts/docs)", file=sys.stderr)
        return 1
    bad = broken_links(site)
    for b in bad:
        print(f"broken link: {b}", file=sys.stderr)
    print(f"internal links: {sum(1 for _ in site.rglob('*.html'))} files, {len(bad)} broken links")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
