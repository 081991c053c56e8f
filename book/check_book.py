"""Open every page of the built book in a real browser, offline, and check what it shows.

Usage: python book/check_book.py book/_build/html [--screenshots DIR] [--chromium PATH]
(``make check-book``).

Debian's Chromium, driven headless by playwright, opens each HTML page over
``file://`` with every request that is not ``file:``, ``data:`` or ``blob:``
aborted (and host names resolving nowhere).  For each page it checks that

- no request left the machine (every attempt is listed);
- MathJax typeset every math span (each ``.math`` element holds a
  ``mjx-container``), and no raw ``\\(``, ``\\[`` or ``$$`` is left in the text a
  reader sees (code blocks excepted);
- every display equation fits its box at the check's 1280 px width (the theme
  centres a wider one and cuts off both sides, its left part out of reach);
- every ``<img>`` loaded (``naturalWidth > 0``);
- the console shows no error and no script raised;
- the page's download menu leads to the "Rerun this book" page;

and saves a full-page screenshot under ``--screenshots`` for a person to look at
(the first ``SHOT_HEIGHT`` pixels of a longer page).  ``--jobs`` browsers (default 2)
take the pages from one queue.
It also opens the landing page at 1400 x 900 (a laptop screen) and saves that
first screen, unscrolled, as ``landing-1400x900.png``; it fails if the claims
table or the rerun line does not fit on it, and if a link to one of the paper's
equations (``#eq-N``, book/_ext/mobman_book.py) leads to no anchor.
Exit status 1 on any failure, or if Chromium is missing (with the line that
installs it).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import queue
import shutil
import sys
import time
from pathlib import Path

INSTALL_HINT = "install it with: apt-get update && apt-get install -y chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--disable-default-apps", "--disable-extensions",
                 "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE localhost"]
LOCAL_SCHEMES = ("file:", "data:", "blob:", "about:")
LANDING = "book/intro.html"
LANDING_VIEWPORT = {"width": 1400, "height": 900}
#: What the landing page's first screen must show: CSS selector -> what it is.
FIRST_SCREEN = {"table.mobman-claims": "the claims table",
                "p:has(> strong:first-child)": "the subtitle"}
#: The rerun line: the paragraph that links to the rerun archive.
RERUN_LINE = 'a[href$=".tar.gz"]'
SKIP_DIRS = {"_static", "_sources", "_downloads", "_images", "figures", ".doctrees"}
#: Screenshots stop at this height (px): the API reference is about 156,000 px tall,
#: and its full-page shot alone took 27 s of the check's 70 s.
SHOT_HEIGHT = 16_000
#: Browsers checking pages at once (each page is still checked in a page of its own).
JOBS = 2

# Run in the page after load: wait for MathJax, then report what a reader sees.
INSPECT = """async () => {
  const out = {mathjax: typeof window.MathJax !== "undefined", math: 0, untypeset: [],
               clipped: [], raw: [], images: 0, broken: [], rerun: true};
  const menu = document.querySelector(".dropdown-download-buttons");
  if (menu) out.rerun = !!menu.querySelector('a[href$="book/rerun.html"]');
  if (out.mathjax && MathJax.startup && MathJax.startup.promise) {
    await MathJax.startup.promise;
  }
  const spans = document.querySelectorAll(".math");
  out.math = spans.length;
  spans.forEach(el => {
    if (!el.querySelector("mjx-container")) out.untypeset.push(el.textContent.slice(0, 80));
  });
  // a display equation wider than the column: the theme centres it and clips
  // both sides, so its left part cannot even be scrolled to
  document.querySelectorAll(".math mjx-container[display='true']").forEach(c => {
    const m = c.querySelector("mjx-math"), box = c.closest(".math");
    if (!m) return;
    // the room left of a Sphinx equation number, which shares the box's row
    const no = box.querySelector(":scope > .eqno");
    const a = box.getBoundingClientRect(), b = m.getBoundingClientRect();
    const right = no ? Math.min(a.right, no.getBoundingClientRect().left) : a.right;
    const over = Math.round(Math.max(a.left - b.left, 0) + Math.max(b.right - right, 0));
    const text = (c.querySelector("mjx-assistive-mml") || c).textContent.trim();
    if (over > 1) out.clipped.push([box.id || `"${text.slice(0, 40)}"`, over,
                                    Math.round(right - a.left)]);
  });
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT, {
    acceptNode: n => n.parentElement.closest("pre, code, script, style, textarea, mjx-container, .highlight")
                     ? NodeFilter.FILTER_REJECT : NodeFilter.FILTER_ACCEPT});
  for (let n = walker.nextNode(); n; n = walker.nextNode()) {
    const t = n.textContent;
    if (t.includes("\\\\(") || t.includes("\\\\[") || t.includes("$$")) out.raw.push(t.trim().slice(0, 80));
  }
  const imgs = Array.from(document.images);
  imgs.forEach(img => { img.loading = "eager"; });
  await Promise.all(imgs.map(img => img.complete ? null : new Promise(ok => {
    img.addEventListener("load", ok); img.addEventListener("error", ok); setTimeout(ok, 5000);
  })));
  out.images = imgs.length;
  imgs.forEach(img => { if (!(img.complete && img.naturalWidth > 0))
    out.broken.push(img.getAttribute("src").slice(0, 100)); });
  return out;
}"""


def find_chromium(given: str | None) -> str | None:
    for candidate in (given, os.environ.get("CHROMIUM"), "/usr/bin/chromium",
                      shutil.which("chromium"), shutil.which("chromium-browser")):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return candidate
    return None


def is_redirect(path: Path) -> bool:
    """A stub page that only forwards the browser (the book's index.html)."""
    head = path.read_text(encoding="utf-8", errors="replace")[:2000].lower()
    return 'http-equiv="refresh"' in head and "<article" not in head


def pages_of(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*.html")
                  if not SKIP_DIRS.intersection(p.relative_to(root).parts[:-1])
                  and not is_redirect(p))


def check_page(context, root: Path, page_path: Path, shots: Path | None) -> dict:
    """Open one page; return its findings (lists of problems and counts)."""
    page = context.new_page()
    left, console = [], []
    page.on("request", lambda r: None if r.url.startswith(LOCAL_SCHEMES) else left.append(r.url))
    page.on("console", lambda m: console.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: console.append(f"uncaught: {e}"))
    page.goto(page_path.resolve().as_uri(), wait_until="load", timeout=60_000)
    found = page.evaluate(INSPECT)
    page.wait_for_timeout(200)  # late console messages (fonts, deferred scripts)
    if shots is not None:
        name = str(page_path.relative_to(root)).replace(os.sep, "__").removesuffix(".html")
        height = page.evaluate("document.documentElement.scrollHeight")
        clip = None if height <= SHOT_HEIGHT else {"x": 0, "y": 0, "width": 1280,
                                                    "height": SHOT_HEIGHT}
        page.screenshot(path=str(shots / f"{name}.png"), full_page=True, clip=clip)
    page.close()
    found.update(requests=left, console=console)
    return found


def broken_equation_links(root: Path) -> list[str]:
    """Links to the paper's equations (``#eq-N``, ``#eqlist-N``) whose target id is missing."""
    import re

    pages = [p for p in sorted(root.rglob("*.html")) if not SKIP_DIRS.intersection(p.relative_to(root).parts[:-1])]
    ids = {p.resolve(): set(re.findall(r'id="([^"]+)"', p.read_text(encoding="utf-8", errors="replace")))
           for p in pages}
    problems = []
    for page in pages:
        text = page.read_text(encoding="utf-8", errors="replace")
        for href, anchor in re.findall(r'href="([^"#]*)#(eq(?:list)?-\d+)"', text):
            target = (page.parent / href).resolve() if href else page.resolve()
            if anchor not in ids.get(target, ()):
                problems.append(f"{page.relative_to(root)}: link to {href}#{anchor}, which does not exist")
    return problems


def check_landing(browser, root: Path, shots: Path | None) -> list[str]:
    """Open the landing page at 1400 x 900; screenshot its first screen; check it."""
    path = root / LANDING
    if not path.is_file():
        return [f"{LANDING}: the landing page is missing"]
    context = browser.new_context(viewport=LANDING_VIEWPORT, device_scale_factor=1,
                                  service_workers="block")
    context.route("**/*", lambda route: route.continue_()
                  if route.request.url.startswith(LOCAL_SCHEMES) else route.abort())
    page = context.new_page()
    page.goto(path.resolve().as_uri(), wait_until="load", timeout=60_000)
    page.evaluate("async () => { if (window.MathJax && MathJax.startup) await MathJax.startup.promise; }")
    page.wait_for_timeout(200)
    if shots is not None:
        page.screenshot(path=str(shots / "landing-1400x900.png"), full_page=False)
    problems = []
    height = LANDING_VIEWPORT["height"]
    wanted = dict(FIRST_SCREEN)
    wanted[RERUN_LINE] = "the rerun line (the link to the rerun archive)"
    for selector, what in wanted.items():
        box = page.evaluate("""s => { const e = document.querySelector(s);
            if (!e) return null; const r = e.getBoundingClientRect();
            return {top: r.top, bottom: r.bottom}; }""", selector)
        if box is None:
            problems.append(f"{LANDING}: {what} is missing ({selector})")
        elif box["bottom"] > height:
            problems.append(f"{LANDING}: {what} ends at {box['bottom']:.0f} px, below the "
                            f"first screen ({height} px)")
    context.close()
    return problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="check_book.py", description=__doc__.splitlines()[0])
    ap.add_argument("html", type=Path, help="the built book, e.g. book/_build/html")
    ap.add_argument("--screenshots", type=Path, help="folder for one PNG per page")
    ap.add_argument("--chromium", help="Chromium executable (default: /usr/bin/chromium)")
    ap.add_argument("--jobs", type=int, default=JOBS,
                    help=f"browsers checking pages at once (default: {JOBS})")
    args = ap.parse_args(argv)
    chromium = find_chromium(args.chromium)
    if chromium is None:
        print(f"check-book: Chromium not found; {INSTALL_HINT}", file=sys.stderr)
        return 1
    pages = pages_of(args.html)
    if not pages:
        print(f"check-book: no HTML pages under {args.html}; run `make book` first",
              file=sys.stderr)
        return 1
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print("check-book: playwright is missing from .venv; run `make venv`", file=sys.stderr)
        return 1
    if args.screenshots:
        shutil.rmtree(args.screenshots, ignore_errors=True)
        args.screenshots.mkdir(parents=True)
    t0 = time.perf_counter()
    problems, totals = broken_equation_links(args.html), {"math": 0, "images": 0}
    todo = queue.SimpleQueue()
    for path in pages:
        todo.put(path)
    found, landing = {}, []

    def work(first):
        # one playwright and one browser per thread (playwright's sync API
        # is not shared between threads); pages are taken from one queue
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, headless=True,
                                         args=CHROMIUM_ARGS)
            context = browser.new_context(viewport={"width": 1280, "height": 900},
                                          device_scale_factor=1, service_workers="block")
            context.route("**/*", lambda route: route.continue_()
                          if route.request.url.startswith(LOCAL_SCHEMES) else route.abort())
            while True:
                try:
                    path = todo.get_nowait()
                except queue.Empty:
                    break
                try:
                    found[path] = check_page(context, args.html, path, args.screenshots)
                except Exception as exc:  # noqa: BLE001 - a page that cannot load is a failure
                    found[path] = exc
            if first:
                landing.extend(check_landing(browser, args.html, args.screenshots))
            browser.close()

    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        for done in [pool.submit(work, i == 0) for i in range(args.jobs)]:
            done.result()
    for path in pages:
        rel, f = path.relative_to(args.html), found[path]
        if isinstance(f, Exception):
            problems.append(f"{rel}: could not be checked: {f}")
            continue
        totals["math"] += f["math"]
        totals["images"] += f["images"]
        if f["math"] and not f["mathjax"]:
            problems.append(f"{rel}: {f['math']} math spans but MathJax did not load")
        problems += [f"{rel}: request left the machine: {u}" for u in f["requests"]]
        problems += [f"{rel}: math not typeset: {t!r}" for t in f["untypeset"]]
        problems += [f"{rel}: equation {eq} is {over} px wider than its {width} px box "
                     "(cut off at the sides): break it into lines"
                     for eq, over, width in f["clipped"]]
        problems += [f"{rel}: raw TeX in the text: {t!r}" for t in f["raw"]]
        problems += [f"{rel}: image did not load: {s}" for s in f["broken"]]
        problems += [f"{rel}: console error: {m}" for m in f["console"]]
        if not f["rerun"]:
            problems.append(f"{rel}: the download menu does not lead to the rerun page")
    problems += landing
    print(f"check-book: {len(pages)} pages, {totals['math']} math spans, "
          f"{totals['images']} images, {len(problems)} problems "
          f"({time.perf_counter() - t0:.1f} s, Chromium {chromium})")
    if args.screenshots:
        print(f"check-book: screenshots in {args.screenshots}/")
    for line in problems:
        print(f"  {line}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
