"""Report tables as an engineer reads them: no internal sentinels, no raw e-notation, units in the headers,
engineering prefixes, and every missing value a dash with a footnote saying why."""
import math
import re

import numpy as np
import pandas as pd
import pytest

from mc.report import tables as T

pytestmark = pytest.mark.flight_free

TABLE = re.compile(r"<table.*?</table>", re.S)
CELL = re.compile(r"<t[dh][^>]*>(.*?)</t[dh]>", re.S)
TAG = re.compile(r"<[^>]+>")


def cells(html):
    """The text of every table cell of the page."""
    return [TAG.sub("", c).strip() for t in TABLE.findall(html) for c in CELL.findall(t)]


def table_after(html, marker):
    """The first table after ``marker`` (a heading's text), as a list of rows of cell texts."""
    t = TABLE.search(html, html.index(marker)).group(0)
    return [[TAG.sub("", c).strip() for c in CELL.findall(r)] for r in re.findall(r"<tr>(.*?)</tr>", t, re.S)]


@pytest.fixture(scope="module")
def report(report_240):
    """The report of 240 synthetic runs, 20 failed, a tiny ``inc_target`` (µrad), compared with the same
    runs at half the ``eps_vk`` (``fixtures.reports``: the report tests/test_report.py reads too)."""
    return report_240.dir, report_240.runs, report_240.html


def test_no_sentinels_or_raw_e_notation_in_any_table(report):
    _, _, html = report
    txt = cells(html)
    assert txt
    for bad in ("n/a", "NaN", "nan", "<NA>", "None", "-1", "-", "inf"):
        assert bad not in txt, f"a table cell shows the sentinel {bad!r}"
    enot = [c for c in txt if re.search(r"\d[eE][+-]?\d", c)]
    assert not enot, f"raw e-notation in table cells: {enot[:5]}"


def test_missing_values_are_a_dash_with_a_footnote_saying_why(report):
    _, df, html = report
    # 228 successful runs cannot support a 99.73 % / 95 % two-sided bound (1756 needed)
    i = html.index("Distribution-free (Wilks) tolerance bounds")
    block = html[i:html.index("</div>", html.index("</table>", i)) + 6]
    assert re.search(r'<span class="na">\u2013<sup>a</sup></span>', block)
    notes = re.search(r'<div class="tnotes">(.*?)</div>', block, re.S).group(1)
    n = int((df["status"] == "ok").sum())
    assert f"<sup>a</sup>&nbsp;{n} runs are too few for a distribution-free two-sided 99.73 % interval" in notes
    assert "1,756 runs are needed" in notes
    # every footnote mark used in a table is explained under it
    for t in re.findall(r'<div class="tbl">.*?</div>(?=\s*(?:<|$))', html, re.S):
        marks = set(re.findall(r"<td[^>]*>.*?<sup>([a-z]+)</sup>", t))
        explained = set(re.findall(r"<sup>([a-z]+)</sup>&nbsp;", t))
        assert marks <= explained


def test_requirement_without_an_order_statistic_has_no_sentinel(report, tmp_path):
    d, _, html = report
    req = pd.read_csv(d / "out" / "tables" / "requirements.csv")
    perigee = req.set_index("name").loc["perigee"]
    assert perigee["verdict"] in ("INSUFFICIENT RUNS", "FAIL")  # 240 runs cannot show 99.73 % (1,109 needed)
    # saved as empty (no allowed count, no rank, no bound), not as -1 / "-"
    assert pd.isna(perigee["allowed_violations"]) and pd.isna(perigee["rank"]) and pd.isna(perigee["bound"])
    rows = table_after(html, 'id="requirements"')
    row = next(r for r in rows if r and r[0].startswith("perigee"))
    assert "perigee_alt \u2265 200 km" in row[0]  # the limit in engineering units
    assert row[7].startswith("\u2013") and row[8].startswith("\u2013") and row[9].startswith("\u2013")
    assert "no violation count is allowed" in html


def test_units_in_headers_and_si_prefixes_match_the_statistics(report):
    d, df, html = report
    ok = df[df["status"] == "ok"]
    rows = table_after(html, "Output statistics")
    head = rows[1]  # second header row (under the group header)
    assert head[:3] == ["0.135 %", "2.5 %", "50 %"]
    by = {r[0]: r for r in rows[2:]}
    # perigee in km, its mean to 4 significant digits (an independent recomputation)
    assert by["perigee_alt"][1] == "km"
    assert float(by["perigee_alt"][3]) == pytest.approx(ok["perigee_alt"].mean() / 1e3, abs=0.05)
    assert len(by["perigee_alt"][3].split(".")[0]) == 3  # 219.9x: km, not 219,9xx m or 2.199e+05
    # a tiny angle in µrad, not 3.4e-05 rad
    assert by["inc_target"][1] == "\u00b5rad"
    assert float(by["inc_target"][3]) == pytest.approx(ok["inc_target"].mean() * 1e6, abs=0.05)
    assert by["max_accel"][1] == "m/s\u00b2"
    # the requirement coverage as a percentage, counts grouped
    assert "99.73 %" in cells(html) and "1,109" in cells(html)


@pytest.mark.parametrize("v,unit,text", [
    (220044.0, "m", "220.0 km"), (790.2, "m", "790.2 m"), (0.0709, "m", "0.07090 m"), (0.00709, "m", "7.090 mm"),
    (3.374e-5, "rad", "33.74 \u00b5rad"), (19279.2, "Pa", "19.28 kPa"), (6010.59, "kg", "6,011 kg"),
    (-33.3495, "m/s", "-33.35 m/s"), (-0.0, "m", "0 m"), (204.022, "s", "204.0 s"), (241.9, "m/s^2", "241.9 m/s\u00b2"),
])
def test_quantity_formatting(v, unit, text):
    assert T.quantity(v, unit) == text


def test_no_e_notation_at_any_magnitude():
    rng = np.random.default_rng(0)
    for e in range(-15, 16):
        for unit in ("m", "rad", "m/s", "kg", "", "Pa", "s"):
            v = float(rng.uniform(1, 10)) * 10.0 ** e * (1 if e % 2 else -1)
            t = T.quantity(v, unit)
            t = t.markup if isinstance(t, T.Html) else t
            assert not re.search(r"\d[eE][+-]?\d", t), (v, unit, t)
            # the value is recoverable from the text to the digits shown (4 significant)
            num = t.replace(",", "").split(" ")[0]
            if "\u00d710" not in num:
                prefix = t.split(" ")[1][0] if " " in t and len(t.split(" ")[1]) > len(T.pretty_unit(unit)) else ""
                k = {"": 1, "k": 1e3, "M": 1e6, "G": 1e9, "m": 1e-3, "\u00b5": 1e-6, "n": 1e-9, "p": 1e-12}[prefix]
                assert float(num) * k == pytest.approx(v, rel=6e-4, abs=0 if abs(v) > 1e-9 else 1e-9)
        assert "e" not in T.plain(1.2345 * 10.0 ** e)


@pytest.mark.parametrize("p,text", [(0.9973, "99.73 %"), (0.95, "95 %"), (0.999992, "99.9992 %"), (0.0, "0 %"),
                                    (1.0, "100 %"), (0.616, "61.6 %"), (2e-6, "0.0002 %")])
def test_percent_keeps_the_digits_that_matter(p, text):
    assert T.percent(p) == text


def test_row_scale_shares_one_prefix_and_resolution():
    s = T.Scale([2.2e5, 1.0e5, 220044.1], "m", spread=1.0)  # 1 m of spread at 220 km: shown to the metre
    assert s.unit == "km" and [s(v) for v in (2.2e5, 220044.1)] == ["220.0000", "220.0441"]
    assert T.Scale([math.nan, 3.0], "s")(math.nan) != "nan"


def test_explanations_read_as_prose(report):
    _, _, html = report
    ul = html[html.index('id="requirements"'):html.index('id="failures"')]
    items = re.findall(r"<li>(.*?)</li>", ul, re.S)
    assert items and all(">=" not in i and "&gt;=" not in i for i in items)
    assert any("\u2265 1,109 runs" in i or "1,109 runs are needed" in i for i in items)
