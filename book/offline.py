"""Make the built HTML book self-contained, then prove that it is (no network needed).

Usage: python book/offline.py book/_build/html

1. Removes the one remote stylesheet that stored notebook outputs carry: the
   ``<link>`` to font-awesome 4 on a CDN that matplotlib's ``to_jshtml``
   animations emit.  Their buttons use the ``fa fa-...`` classes, which the
   book's theme already serves from ``_static`` (Font Awesome 6 keeps the
   version 4 names), so the buttons keep their icons.
2. Fails (exit 1) if any page still loads a script, stylesheet, image, font or
   frame from an ``http(s)://`` or protocol-relative address.  Ordinary links
   (``<a href>``) to the web are allowed: a reader follows them by choice.

``make check-book`` then checks the same in a real browser with the network cut.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

FONT_AWESOME_CDN = re.compile(
    r'<link\s+rel="stylesheet"\s+href="https://maxcdn\.bootstrapcdn\.com/font-awesome/'
    r'[^"]*"\s*/?>\s*', re.I)
# attributes that make the browser fetch something by itself
REMOTE = re.compile(
    r'<(script|link|img|iframe|source|video|audio|embed)\b[^>]*?\b(src|href|data)\s*=\s*'
    r'["\']?\s*((?:https?:)?//[^"\'\s>]+)', re.I)
CSS_REMOTE = re.compile(r'@import\s+(?:url\()?["\']?((?:https?:)?//[^"\')\s]+)', re.I)


def clean(html: str) -> str:
    """`html` without the animations' remote font-awesome stylesheet."""
    return FONT_AWESOME_CDN.sub("", html)


def remote_loads(html: str) -> list[str]:
    """Addresses outside the book that `html` makes the browser fetch."""
    found = [m.group(3) for m in REMOTE.finditer(html)
             if not (m.group(1).lower() == "link"
                     and re.search(r'rel=["\']?(canonical|alternate)', m.group(0), re.I))]
    return found + CSS_REMOTE.findall(html)


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: offline.py BOOK_HTML_DIR", file=sys.stderr)
        return 2
    root = Path(argv[1])
    pages = sorted(root.rglob("*.html"))
    if not pages:
        print(f"offline.py: no HTML pages under {root}", file=sys.stderr)
        return 1
    changed, bad = 0, []
    for page in pages:
        text = page.read_text(encoding="utf-8")
        new = clean(text)
        if new != text:
            page.write_text(new, encoding="utf-8")
            changed += 1
        bad += [f"{page.relative_to(root)}: {url}" for url in remote_loads(new)]
    for css in sorted(root.rglob("*.css")):
        bad += [f"{css.relative_to(root)}: {url}"
                for url in CSS_REMOTE.findall(css.read_text(encoding="utf-8", errors="replace"))]
    print(f"offline.py: {len(pages)} pages, remote font-awesome link removed from {changed}")
    if bad:
        print("offline.py: these pages still load from the network:\n  " + "\n  ".join(bad),
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
