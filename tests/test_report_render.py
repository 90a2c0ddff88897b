"""Figures drawn in two processes give the same report as one; a broken figure or a dead child loses nothing."""
import base64
import os
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

import synth_dataset as S  # noqa: E402
from mc.report import render  # noqa: E402
from mc.report import SECTIONS, Section, register, write_report  # noqa: E402

#: flies nothing and starts no process that does: runs while the session compiles the flight's kernels
pytestmark = pytest.mark.flight_free


def _line(k):
    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.plot([0, 1, 2], [0, k, 2 * k])
    ax.set_title(f"job {k}")
    return fig


def _broken():
    raise ValueError("this figure cannot be drawn")


def test_two_processes_draw_the_same_bytes_as_one():
    jobs = [lambda k=k: _line(k) for k in range(6)]
    one = render.render(jobs, workers=1)
    two = render.render(jobs, weights=[1, 5, 2, 2, 9, 1], workers=2)
    assert [e for _, e in one] == [None] * 6 and [e for _, e in two] == [None] * 6
    assert [b for b, _ in one] == [b for b, _ in two]
    assert all(b[:8] == b"\x89PNG\r\n\x1a\n" for b, _ in two)


def test_a_broken_figure_gives_its_traceback_and_the_others_are_drawn():
    jobs = [lambda: _line(1), _broken, lambda: _line(2)]
    for w in (1, 2):
        out = render.render(jobs, workers=w)
        assert out[1][0] is None and "this figure cannot be drawn" in out[1][1]
        assert out[0][1] is None and out[2][1] is None


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_child_that_dies_leaves_its_figures_to_the_parent():
    # every job kills the process drawing it if that is the child: the child dies on the first job it takes,
    # without sending anything, and the parent draws that one and all the others
    pid = os.getpid()

    def job(k):
        if os.getpid() != pid:
            os._exit(3)
        return _line(k)
    jobs = [lambda k=k: job(k) for k in range(5)]
    out = render.render(jobs, workers=2)
    ref = render.render([lambda k=k: _line(k) for k in range(5)], workers=1)
    assert [e for _, e in out] == [None] * 5
    assert [b for b, _ in out] == [b for b, _ in ref]


def test_report_is_identical_with_one_or_two_figure_processes(tmp_path):
    S.write_dataset(tmp_path / "d", S.make_runs(60, fail_every=7), requirements=S.REQUIREMENTS)
    pages = {}
    for w in (1, 2):
        write_report(tmp_path / "d", tmp_path / f"out{w}", workers=w)
        html = (tmp_path / f"out{w}" / "report.html").read_text()
        pages[w] = re.sub(r"<b>report written</b> [0-9T:-]+", "", html)
        assert "could not be drawn" not in html and "could not be computed" not in html
    assert pages[1] == pages[2]
    for f in (tmp_path / "out1" / "figures").glob("*.png"):
        assert f.read_bytes() == (tmp_path / "out2" / "figures" / f.name).read_bytes()
    imgs = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', pages[2])
    assert {base64.b64decode(i) for i in imgs} == {f.read_bytes() for f in (tmp_path / "out2" / "figures").glob("*.png")}


def test_a_section_may_pass_a_figure_or_a_callable(tmp_path):
    def sec(r, ds):
        r.figure(_line(3), "drawn_now", "a Figure object")
        r.figure(lambda: _line(4), "drawn_later", "a callable")
        r.figure(_broken, "broken_figure", "a callable that raises")
        r.p("after the figures")
    secs = register(Section("figs", "Figures of a plug-in", sec), after="glance", sections=list(SECTIONS))
    S.write_dataset(tmp_path / "d", S.make_runs(20))
    html = write_report(tmp_path / "d", tmp_path / "out", sections=secs, workers=2).read_text()
    i = html.index('id="figs"')
    body = html[i:html.index("<h2", i + 5)]
    assert body.index('alt="drawn_now"') < body.index('alt="drawn_later"') < body.index("broken_figure could not")
    assert body.index("broken_figure could not") < body.index("after the figures")
    assert "this figure cannot be drawn" in body
    assert (tmp_path / "out" / "figures" / "drawn_later.png").is_file()


def test_cli_jobs_option(tmp_path, capsys):
    from mc.cli import main
    S.write_dataset(tmp_path / "d", S.make_runs(12))
    assert main(["report", str(tmp_path / "d"), "--out", str(tmp_path / "o"), "--jobs", "1"]) == 0
    assert main(["report", str(tmp_path / "d"), "--out", str(tmp_path / "o2"), "--jobs", "zero"]) == 2
    err = capsys.readouterr().err
    assert "--jobs" in err and "'zero'" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o2").exists()  # nothing written
