"""A screenshot of a report page as a reviewer's browser shows it (headless Chromium), from its top or a section.

    python bench/report_screenshot.py REPORT.html --out PNG [--section KEY | --figure NAME] [--height 1600]
                                      [--width 1280]

Chromium (Debian's ``chromium``) renders the page in a window ``--width`` pixels wide:
``chromium --headless --no-sandbox --disable-gpu --disable-background-networking --screenshot=...``.
With ``--section KEY`` (a report section's anchor: ``compare``, ``trajectories``, ...) the image
starts at that section's heading: the page is rendered once cut just before the heading (the
height of what is above it: its last non-white row) and once whole, in a window tall enough, and
the whole page's image is cropped there; ``--figure NAME`` starts at a figure instead
(``compare_histograms``: its ``<figure>`` element).  The page itself is not changed.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

CHROMIUM = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--hide-scrollbars", "--virtual-time-budget=20000"]


def shot(html, out, width, height):
    """Render ``html`` (a file) in a ``width`` x ``height`` window into the PNG ``out``."""
    subprocess.run(CHROMIUM + [f"--window-size={width},{height}", f"--screenshot={out}", Path(html).resolve().as_uri()],
                   check=True, capture_output=True, timeout=300)
    return Image.open(out).convert("RGB")


def content_height(img, white=250):
    """The last row of ``img`` with a pixel darker than ``white`` (+1): the height of what is drawn."""
    a = np.asarray(img.convert("L"))
    rows = np.flatnonzero(a.min(axis=1) < white)
    return int(rows[-1]) + 1 if rows.size else 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("report")
    ap.add_argument("--out", required=True)
    ap.add_argument("--section", help="start at this section's heading (its anchor)")
    ap.add_argument("--figure", help="start at this figure (its file name without .png)")
    ap.add_argument("--height", type=int, default=1600, help="pixels of the image (default 1600)")
    ap.add_argument("--width", type=int, default=1280, help="window width (default 1280)")
    a = ap.parse_args(argv)
    text = Path(a.report).read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory() as tmp:
        top = 0
        if a.section or a.figure:
            mark = f'<h2 id="{a.section}">' if a.section else f'<figure><img alt="{a.figure}"'
            if mark not in text:
                raise SystemExit(f"error: {a.report}: no {'section' if a.section else 'figure'} "
                                 f"{a.section or a.figure!r}")
            cut = Path(tmp) / "above.html"
            cut.write_text(text[:text.index(mark)] + "</body></html>", encoding="utf-8")
            top = content_height(shot(cut, Path(tmp) / "above.png", a.width, 16000)) + 8
        img = shot(a.report, Path(tmp) / "page.png", a.width, top + a.height)
        img.crop((0, top, a.width, top + a.height)).save(a.out, optimize=True)
    print(f"{a.out}: {a.width} x {a.height} px from y = {top} of {a.report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
