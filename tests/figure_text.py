"""Reading a matplotlib figure back: its texts' boxes (do any two overlap, does any leave the figure?) and its
artists by ``gid`` (the report's figures name what each data artist shows)."""
from __future__ import annotations

import itertools

import numpy as np


def _visible(t):
    return t.get_visible() and str(t.get_text()).strip() != ""


def text_boxes(fig):
    """``[(description, Bbox)]`` of every visible, non-empty text of ``fig`` as drawn (after a draw)."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    out = []
    for t in fig.texts:
        if _visible(t):
            out.append((f"figure text {t.get_text()!r}", t.get_window_extent(r)))
    for k, leg in enumerate(fig.legends):
        for t in leg.get_texts():
            if _visible(t):
                out.append((f"figure legend {k} {t.get_text()!r}", t.get_window_extent(r)))
    for i, ax in enumerate(fig.axes):
        if not ax.get_visible():
            continue
        name = f"axes {i} ({ax.get_title()!r})"
        for t in (ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label,
                  ax.xaxis.get_offset_text(), ax.yaxis.get_offset_text(), *ax.texts):
            if _visible(t):
                out.append((f"{name} {t.get_text()!r}", t.get_window_extent(r)))
        for axis in (ax.xaxis, ax.yaxis):
            for tick in axis._update_ticks():
                for lab in (tick.label1, tick.label2):
                    if _visible(lab):
                        out.append((f"{name} tick {lab.get_text()!r}", lab.get_window_extent(r)))
        leg = ax.get_legend()
        if leg is not None:
            for t in leg.get_texts():
                if _visible(t):
                    out.append((f"{name} legend {t.get_text()!r}", t.get_window_extent(r)))
    return out


def overlapping_texts(fig, tol=0.5):
    """Pairs of texts of ``fig`` whose boxes overlap (by more than ``tol`` pixels each way), and texts that
    leave the figure: a list of strings, empty when every text is clear."""
    boxes = text_boxes(fig)
    bad = []
    W, H = fig.bbox.width, fig.bbox.height
    for name, b in boxes:
        if b.x0 < -tol or b.y0 < -tol or b.x1 > W + tol or b.y1 > H + tol:
            bad.append(f"{name} leaves the figure ({b.x0:.0f}, {b.y0:.0f}, {b.x1:.0f}, {b.y1:.0f} in {W:.0f} x {H:.0f})")
    for (na, a), (nb, b) in itertools.combinations(boxes, 2):
        if min(a.x1, b.x1) - max(a.x0, b.x0) > tol and min(a.y1, b.y1) - max(a.y0, b.y0) > tol:
            bad.append(f"{na} overlaps {nb}")
    return bad


def by_gid(fig, gid):
    """The artists of ``fig`` whose gid is ``gid`` (lines, collections, patches of every axes)."""
    out = []
    for ax in fig.axes:
        for a in itertools.chain(ax.lines, ax.collections, ax.patches):
            if a.get_gid() == gid:
                out.append(a)
    return out


def one(fig, gid):
    got = by_gid(fig, gid)
    assert len(got) == 1, (gid, len(got), sorted({str(a.get_gid()) for ax in fig.axes for a in
                                                 itertools.chain(ax.lines, ax.collections, ax.patches)}))
    return got[0]


def fill_between_bounds(poly):
    """``(x, lower, upper)`` of a ``fill_between`` polygon (its vertices: along the lower edge, back along the
    upper)."""
    paths = poly.get_paths()
    assert len(paths) == 1, len(paths)
    v = paths[0].vertices
    n = (len(v) - 3) // 2  # (x0, upper0), the lower edge x0..xn, (xn, upper_n), the upper edge xn..x0, closing
    lower, upper = v[1:n + 1], v[n + 2:2 * n + 2][::-1]
    assert np.array_equal(lower[:, 0], upper[:, 0])
    return lower[:, 0], lower[:, 1], upper[:, 1]


def allclose(a, b, **kw):
    return np.allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), equal_nan=True, **kw)
