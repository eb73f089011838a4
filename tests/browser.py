"""Open a report page in headless Chromium (Debian's package, driven by Playwright) and
report what a reader would see broken: console errors, images or videos that do not load,
missing sections. Used by tests/cli/test_cli.py on the quick reproduction."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

#: Chromium as this machine runs it: no sandbox as root, no background connections (the
#: network is closed), a fresh profile
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def chromium() -> str | None:
    """The Chromium executable, or None (then the browser test is skipped outside CI)."""
    return os.environ.get("RRPS_CHROMIUM") or shutil.which("chromium")


def inspect_page(index: Path, screenshot: Path, width: int = 1280) -> dict:
    """Load ``index`` from disk; return {'errors', 'broken', 'sections', 'height',
    'overflow' (px the page is wider than the window), ...} and write a full-page screenshot
    at ``width`` CSS pixels, and beside it one of each of :data:`PARTS` present."""
    from playwright.sync_api import sync_playwright

    errors: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium(), args=FLAGS)
        page = browser.new_page(viewport={"width": width, "height": 900})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(index.resolve().as_uri(), wait_until="load")
        # lazy images load only near the viewport: load every one now, and wait (at most
        # 20 s) until each has loaded or failed
        page.evaluate("""() => Promise.race([Promise.all([...document.images].map(i => {
            i.loading = 'eager'; return i.decode().catch(() => null); })),
            new Promise(r => setTimeout(r, 20000))])""")
        # every video: its metadata loaded (the file is there and decodes) or an error
        page.evaluate("""() => Promise.race([Promise.all([...document.querySelectorAll(
            'video')].map(v => v.readyState >= 1 || v.error ? null : new Promise(r => {
            v.addEventListener('loadedmetadata', r); v.addEventListener('error', r);
            v.load(); }))), new Promise(r => setTimeout(r, 20000))])""")
        page.wait_for_load_state("networkidle")
        broken = page.evaluate(
            "() => [...document.images].filter(i => !(i.complete && i.naturalWidth > 0))"
            ".map(i => i.getAttribute('src')).concat([...document.querySelectorAll('video')]"
            ".filter(v => v.error || v.readyState < 1).map(v => v.getAttribute('src')))"
        )
        sections = page.evaluate("() => [...document.querySelectorAll('section')].map(s => s.id)")
        links = page.evaluate(
            "() => [...document.querySelectorAll('a[href]')].map(a => a.getAttribute('href'))"
        )
        plots = page.evaluate("() => document.querySelectorAll('.plotly-graph-div').length")
        figures = page.evaluate(FIGURES_JS)
        split = page.evaluate(SPLIT_WORDS_JS)
        height = page.evaluate("() => document.body.scrollHeight")
        overflow = page.evaluate("() => document.documentElement.scrollWidth - innerWidth")
        page.screenshot(path=str(screenshot), full_page=True)
        page.evaluate("() => window.scrollTo(0, 0)")
        page.screenshot(path=str(screenshot.with_name(f"{screenshot.stem}_top.png")))
        for part in PARTS:  # the parts a reviewer looks at first, one file each
            where = page.locator(part)
            box = where.first.bounding_box() if where.count() else None
            if box and box["width"] > 0 and box["height"] > 0:  # an empty one has no image
                name = part.lstrip("#").replace("\\", "").replace(".", "_")
                where.first.screenshot(
                    path=str(screenshot.with_name(f"{screenshot.stem}_{name}.png"))
                )
        browser.close()
    return {
        "errors": errors,
        "broken": broken,
        "sections": sections,
        "height": height,
        "overflow": overflow,
        "links": links,
        "plots": plots,
        "figures": figures,
        "split_words": split,
    }


#: the page's parts saved as screenshots of their own beside the full page and its top
#: (the first screen: title, parameters, case ids): each configuration's section, Fig. 15
PARTS = ("#s5\\.1", "#s5\\.2", "#s5\\.3", "#fig15")

#: per figure element: its image's or video's source, rendered and natural width (CSS px),
#: whether the image links to its file, the video's poster, and the caption's text
FIGURES_JS = """() => [...document.querySelectorAll('figure')].map(f => {
    const img = f.querySelector('img'), vid = f.querySelector('video');
    const cap = f.querySelector('figcaption');
    const a = img && img.closest('a');
    return {src: img ? img.getAttribute('src') : vid ? vid.getAttribute('src') : null,
            kind: img ? 'img' : vid ? 'video' : 'other',
            width: img ? img.clientWidth : vid ? vid.clientWidth : 0,
            natural: img ? img.naturalWidth : vid ? vid.videoWidth : 0,
            linked: !!(a && a.getAttribute('href') === img.getAttribute('src')),
            poster: vid ? vid.getAttribute('poster') : null,
            caption: cap ? cap.textContent.trim() : ''};
})"""

#: the words of table cells laid out on more than one line (a word: a run of characters
#: without a space, a hyphen or a slash, where a line may break)
SPLIT_WORDS_JS = """() => { const bad = [], range = document.createRange();
  for (const cell of document.querySelectorAll('td, th')) {
    const walk = document.createTreeWalker(cell, NodeFilter.SHOW_TEXT); let n;
    while ((n = walk.nextNode())) { const re = /[^\\s\\-\\/]+/g; let m;
      while ((m = re.exec(n.data))) {
        range.setStart(n, m.index); range.setEnd(n, m.index + m[0].length);
        const tops = new Set([...range.getClientRects()].filter(r => r.width > 0)
                             .map(r => Math.round(r.top)));
        if (tops.size > 1) bad.push(m[0]); } } }
  return bad.slice(0, 20); }"""
