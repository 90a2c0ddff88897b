"""Report tables as a GNC engineer reads them: units in the headers, engineering numbers, explained gaps.

The statistics (:mod:`mc.analysis.stats`) return full-precision pandas objects, and the
report saves those as CSV/Parquet.  This module only decides how they are
*shown* in ``report.html``:

* numbers in fixed notation, never ``1.2e+05``: a quantity is scaled by an SI
  prefix where one is conventional and the magnitude calls for it (220 km,
  19.3 kPa, 38.4 µrad) and given about four significant digits; a group of
  numbers read together (a row of the summary, a column of bounds) shares one
  prefix and one number of decimals so that they compare at a glance;
* counts as integers with thousands separators, probabilities and fractions
  as percentages with the digits that matter near 0 % and 100 %;
* a value that does not exist (a bound too few runs can support, a constant
  column's correlation) is a dash with a footnote saying why, never ``n/a``,
  ``-1`` or ``NaN``;
* headers name the quantity and its unit; related columns are grouped under a
  spanning header instead of long snake_case names, so the tables fit the
  page width instead of scrolling sideways.

:class:`Table` is what a report section builds; :func:`render` writes it as
HTML.  The cell types are plain values (formatted by the column's ``fmt``),
:class:`Missing` (a dash and a footnote) and :class:`Html` (trusted markup).
"""
from __future__ import annotations

import html as _html
import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
import pandas as pd

#: the dash shown for a missing value (en dash: reads as "none", not as a minus sign)
DASH = "\u2013"
#: SI prefixes by power of ten
_PREFIX = {-12: "p", -9: "n", -6: "\u00b5", -3: "m", 0: "", 3: "k", 6: "M", 9: "G"}
#: units shown with an SI prefix, and the powers allowed for each (others stay unprefixed, fixed notation)
PREFIXABLE = {
    "m": (-6, -3, 0, 3), "Pa": (0, 3, 6), "rad": (-6, -3, 0), "N": (0, 3, 6), "W": (0, 3, 6), "J": (0, 3, 6, 9),
    "s": (-6, -3, 0), "Hz": (0, 3, 6),
}
#: below this magnitude (1e4) a prefixable quantity stays in its base unit: 6,500 m, not 6.500 km
_UP = 1e4
#: above this magnitude (1e-2) a prefixable quantity stays in its base unit: 0.071 m, not 71 mm
_DOWN = 1e-2


@dataclass(frozen=True)
class Missing:
    """A value that does not exist; ``reason`` becomes the table's footnote."""

    reason: str


@dataclass(frozen=True)
class Noted:
    """A cell shown with a footnote mark: ``text`` (escaped) then the mark of ``reason``."""

    text: str
    reason: str


@dataclass(frozen=True)
class Html:
    """Trusted HTML for one cell (e.g. a verdict badge)."""

    markup: str


def is_missing(v):
    """None, NaN, NaT, pandas NA or :class:`Missing` (infinities are values, not missing)."""
    if v is None or isinstance(v, Missing) or v is pd.NA or v is pd.NaT:
        return True
    if isinstance(v, (float, np.floating)):
        return v != v
    return False


# ----------------------------------------------------------------------------- numbers


def _finite(values):
    out = []
    for v in values:
        if isinstance(v, (bool, np.bool_)) or isinstance(v, (str, Missing, Html)) or v is None:
            continue
        try:
            f = float(v)
        except (TypeError, ValueError):
            continue
        if math.isfinite(f):
            out.append(f)
    return out


def choose_power(ref, unit):
    """The SI power (multiple of 3) to show a quantity of magnitude ``ref`` in ``unit`` (0 if not prefixable).

    A composite unit (``m/s``, ``m/s^2``) is prefixable only through its
    numerator when its numerator is, and only away from everyday magnitudes.
    """
    base = unit.split("/")[0] if unit else ""
    allowed = PREFIXABLE.get(unit) or (PREFIXABLE.get(base) if "/" in (unit or "") else None)
    if not allowed or not ref or not math.isfinite(ref):
        return 0
    if "/" in unit:  # velocities, accelerations: m/s unless the numbers are extreme
        if _DOWN * 1e-2 <= ref < 1e6:
            return 0
    elif _DOWN <= ref < _UP:
        return 0
    p = 3 * math.floor(math.log10(ref) / 3)
    lo, hi = min(allowed), max(allowed)
    return max(lo, min(hi, p))


def prefixed_unit(unit, power):
    unit = pretty_unit(unit)
    if not power:
        return unit
    return _PREFIX[power] + unit


def pretty_unit(unit):
    """``m/s^2`` -> ``m/s²``; ``-`` (dimensionless) stays ``-``."""
    return (unit or "").replace("^2", "\u00b2").replace("^3", "\u00b3").replace("^-1", "\u207b\u00b9")


def decimals_for(ref, sig=4, spread=None, max_decimals=9):
    """Decimals that give ``ref`` about ``sig`` significant digits (and ``spread``, if given, two)."""
    if not ref or not math.isfinite(ref):
        d = 0
    else:
        d = sig - 1 - math.floor(math.log10(abs(ref)))
    if spread and math.isfinite(spread) and spread > 0:
        d = max(d, 1 - math.floor(math.log10(spread)))
    return int(min(max(d, 0), max_decimals))


def fixed(v, decimals, group=True):
    """Fixed notation, ``-0`` shown as ``0``, thousands grouped with commas when ``group``."""
    if v == 0:
        return "0"
    s = f"{v:,.{decimals}f}" if group else f"{v:.{decimals}f}"
    if float(s.replace(",", "")) == 0:
        s = s.lstrip("-")
    return s


def sci(v, sig=3):
    """Engineering notation for a magnitude no unit prefix covers: ``1.23×10<sup>-9</sup>`` (HTML)."""
    if v == 0:
        return "0"
    e = 3 * math.floor(math.log10(abs(v)) / 3)
    m = v / 10.0 ** e
    return f"{m:.{max(sig - 1 - math.floor(math.log10(abs(m))), 0)}f}\u00d710<sup>{e}</sup>"


class Scale:
    """One prefix and one number of decimals for a group of values read together.

    ``Scale(values, unit)`` looks at the largest finite magnitude; ``spread``
    (e.g. a standard deviation) asks for enough decimals to show it with two
    significant digits.  ``Scale.unit`` is the unit to print in the header or
    the unit column; ``Scale(v)`` the cell text.
    """

    def __init__(self, values, unit="", sig=4, spread=None):
        vals = _finite(values)
        ref = max((abs(v) for v in vals), default=0.0)
        self.power = choose_power(ref, unit or "")
        self.unit = prefixed_unit(unit or "", self.power)
        k = 10.0 ** self.power
        scaled = ref / k
        self.extreme = bool(vals) and (scaled >= 1e9 or (0 < scaled < 1e-6))
        self.decimals = decimals_for(scaled, sig, None if spread is None else abs(spread) / k)
        self.k = k
        self.sig = sig

    def __call__(self, v):
        if is_missing(v):
            return v
        f = float(v)
        if not math.isfinite(f):
            return "+\u221e" if f > 0 else ("-\u221e" if f < 0 else DASH)
        if self.extreme and f != 0:
            return Html(sci(f / self.k, self.sig))
        return fixed(f / self.k, self.decimals)


def quantity(v, unit="", sig=4):
    """One value with its own prefix and unit: ``220.0 km``, ``-5.43 m/s``, ``38.4 µrad``."""
    if is_missing(v):
        return v
    s = Scale([v], unit, sig)
    txt = s(v)
    u = s.unit if s.unit not in ("", "-") else ""
    if isinstance(txt, Html):
        return Html(txt.markup + (f" {_html.escape(u)}" if u else ""))
    return f"{txt} {u}".strip()


def exact(v, unit=""):
    """A declared value (a limit, a distribution parameter) with a prefix but no rounding: ``200 km``."""
    if is_missing(v):
        return v
    f = float(v)
    power = choose_power(abs(f), unit or "")
    u = prefixed_unit(unit or "", power)
    return f"{plain(f / 10.0 ** power, 12)} {u if u not in ('', '-') else ''}".strip()


def number(v, sig=4):
    """A dimensionless number, fixed notation, about ``sig`` significant digits."""
    return quantity(v, "", sig)


def plain(v, sig=6):
    """The shortest decimal text of ``v`` to ``sig`` significant digits, never e-notation: ``6500``, ``0.00012``."""
    if is_missing(v):
        return v
    f = float(v)
    if f == 0:
        return "0"
    d = max(sig - 1 - math.floor(math.log10(abs(f))), 0)
    s = np.format_float_positional(round(f, d), precision=d, unique=True, trim="-")
    return s


def integer(v):
    if is_missing(v):
        return v
    return f"{int(v):,}"


def percent(p, decimals=2):
    """A probability or fraction in percent: ``99.73 %``, ``95 %``, ``99.9992 %`` (digits kept near 0 and 100 %)."""
    if is_missing(p):
        return p
    p = float(p)
    if not math.isfinite(p):
        return DASH
    x = 100.0 * p
    d = decimals
    for edge in (x, 100.0 - x):  # keep the distance to 0 % and to 100 % visible
        if 0 < edge < 10.0 ** -decimals * 10:
            d = max(d, min(6, 1 - math.floor(math.log10(edge))))
    s = f"{x:.{d}f}"
    if "." in s:
        s = s.rstrip("0").rstrip(".")
    if s in ("-0", "-0."):
        s = "0"
    return f"{s} %"


def signed(v, decimals=2):
    """A correlation coefficient: ``+0.82``, ``-0.19``."""
    if is_missing(v):
        return v
    s = f"{float(v):+.{decimals}f}"
    return s.replace("-0.00", "0.00").replace("+0.00", "0.00")


def p_value(p):
    """A test's p-value: three significant digits, ``< 0.0001`` below."""
    if is_missing(p):
        return p
    p = float(p)
    if p < 1e-4:
        return "< 0.0001"
    return f"{p:.3g}" if p < 0.001 else f"{p:.3f}"


def yes_no(v):
    if is_missing(v):
        return v
    return "yes" if bool(v) else "no"


# ----------------------------------------------------------------------------- tables


def unit_cell(u):
    """A unit column's cell: the unit, or ``-`` for none."""
    return u if u and u != "-" else "-"


def row_scale(values, unit, spread=None):
    """The :class:`Scale` of one table row (a unit of ``-`` or ``None`` is no unit)."""
    return Scale(values, "" if unit in (None, "-") else unit, spread=spread)


@dataclass
class Col:
    """A displayed column: header text (the unit in brackets if it has one), group header, formatter, alignment."""

    header: str
    fmt: Optional[Callable] = None
    group: Optional[str] = None
    align: str = "r"
    title: Optional[str] = None  # the tooltip (e.g. the CSV column name)
    cls: Optional[str] = None


@dataclass
class Table:
    """What a section shows: columns, rows of cells, an optional row-header column, notes under the table."""

    cols: list
    rows: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    cls: str = ""

    def add(self, *cells):
        self.rows.append(list(cells))
        return self


def _cell_html(v, fmt, notes):
    if fmt is not None and not is_missing(v) and not isinstance(v, (Html, Noted)):
        v = fmt(v)
    if is_missing(v):
        reason = v.reason if isinstance(v, Missing) else "not available"
        if reason not in notes:
            notes.append(reason)
        mark = _mark(notes.index(reason))
        return f'<span class="na">{DASH}<sup>{mark}</sup></span>', "na"
    if isinstance(v, Html):
        return v.markup, None
    if isinstance(v, Noted):
        if v.reason not in notes:
            notes.append(v.reason)
        return f"{_html.escape(v.text)}<sup>{_mark(notes.index(v.reason))}</sup>", None
    return _html.escape(str(v)), None


def _mark(i):
    s = ""
    i += 1
    while i:
        i, r = divmod(i - 1, 26)
        s = chr(97 + r) + s
    return s


def render(t):
    """``Table`` -> HTML: a grouped header row where columns have groups, dashes with lettered footnotes."""
    notes = []
    body = []
    for row in t.rows:
        tds = []
        for c, v in zip(t.cols, row):
            txt, extra = _cell_html(v, c.fmt, notes)
            cls = " ".join(x for x in (("l" if c.align == "l" else ""), c.cls or "", extra or "") if x)
            tds.append(f'<td class="{cls}">{txt}</td>' if cls else f"<td>{txt}</td>")
        body.append("<tr>" + "".join(tds) + "</tr>")
    head = []
    if any(c.group for c in t.cols):
        cells, i = [], 0
        while i < len(t.cols):
            g = t.cols[i].group
            j = i
            while j + 1 < len(t.cols) and g and t.cols[j + 1].group == g:
                j += 1
            if g:
                cells.append(f'<th colspan="{j - i + 1}" class="grp">{_html.escape(g)}</th>')
            else:
                cells.append(f'<th rowspan="2"{_th_attr(t.cols[i])}>{_header(t.cols[i].header)}</th>')
            i = j + 1
        head.append("<tr>" + "".join(cells) + "</tr>")
        head.append("<tr>" + "".join(f"<th{_th_attr(c)}>{_header(c.header)}</th>" for c in t.cols if c.group)
                    + "</tr>")
    else:
        head.append("<tr>" + "".join(f"<th{_th_attr(c)}>{_header(c.header)}</th>" for c in t.cols) + "</tr>")
    foot = ""
    if notes or t.notes:
        items = [f"<sup>{_mark(i)}</sup>&nbsp;{_html.escape(n)}" for i, n in enumerate(notes)]
        items += list(t.notes)
        foot = '<div class="tnotes">' + "<br>".join(items) + "</div>"
    cls = f' class="{t.cls}"' if t.cls else ""
    return (f"<div class=\"tbl\"><table{cls}><thead>{''.join(head)}</thead><tbody>{''.join(body)}</tbody></table>"
            f"{foot}</div>")


def _th_attr(c):
    a = ""
    if c.title:
        a += f' title="{_html.escape(c.title)}"'
    if c.align == "l":
        a += ' class="l"'
    return a


def _header(text):
    """Header text; a trailing ``[unit]`` is set on its own line in a lighter style."""
    text = str(text)
    if text.endswith("]") and " [" in text:
        name, unit = text[:-1].rsplit(" [", 1)
        return f'{_html.escape(name)}<br><span class="u">[{_html.escape(unit)}]</span>'
    return _html.escape(text)


def generic(df, index=True, missing="not available"):
    """Any DataFrame as a :class:`Table`: numbers per column in engineering notation, NaN as a dash.

    For tables a section has no dedicated layout for (e.g. a plug-in's).  A
    column whose name ends in ``[unit]`` is scaled with that unit.
    """
    cols, data = [], []
    if index:
        names = [n for n in (df.index.names or [None])]
        cols.append(Col(" / ".join(str(n) for n in names if n is not None) or "", align="l"))
        data.append([(" / ".join(map(str, i)) if isinstance(i, tuple) else str(i)) for i in df.index])
    for c in df.columns:
        name = " ".join(str(x) for x in c if str(x)) if isinstance(c, tuple) else str(c)
        s = df[c]
        unit = name[:-1].rsplit("[", 1)[1] if name.endswith("]") and "[" in name else ""
        if pd.api.types.is_bool_dtype(s):
            fmt = yes_no
        elif pd.api.types.is_integer_dtype(s):
            fmt = integer
        elif pd.api.types.is_numeric_dtype(s):
            fmt = Scale(s.to_numpy(dtype=float), unit)
            if unit:  # the header gives the unit the cells are printed in (27.79 km, not [m])
                name = name[:name.rfind("[")] + f"[{fmt.unit}]"
        else:
            fmt = None
        numeric = fmt is not None
        cols.append(Col(name, fmt, align="r" if numeric else "l"))
        data.append([Missing(missing) if is_missing(v) else v for v in s.tolist()])
    rows = [list(r) for r in zip(*data)] if data else []
    return Table(cols, rows)
