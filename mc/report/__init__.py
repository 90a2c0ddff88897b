"""The report: a dataset's statistical review as one self-contained HTML file (``mc report``).

:mod:`~mc.report.document` writes it (:func:`write_report`: ``report.html``, ``figures/*.png``,
``tables/*.csv`` and ``.parquet``) from the sections every report has; :mod:`~mc.report.plots`
draws a dataset's figures, :mod:`~mc.report.trajectory_plots` its trajectory bundle and ``mc
compare``'s figures, :mod:`~mc.report.tables` formats numbers and HTML tables,
:mod:`~mc.report.render` draws the figures in two processes, and :mod:`mc.report.sections` holds
one module per optional section.  The report reads datasets through :mod:`mc.analysis`; it flies
nothing (it imports neither :mod:`mc.engine` nor :mod:`mc.studies`).

Sections: one convention
------------------------
The report is the ordered list :data:`SECTIONS` of :class:`Section` entries.  Each has a ``key``
(the HTML anchor ``<h2 id="key">``, lowercase letters, unique), a ``title`` (``None``: no
heading) and two functions, both given the :class:`Report` being written and the
:class:`mc.analysis.stats.Dataset`:

* ``applies(r, ds) -> bool``: whether the section belongs in this report (e.g. only for grid
  campaigns, only when a second dataset is given); a section that does not apply leaves no
  heading;
* ``build(r, ds)``: writes the section's body with ``r.p``, ``r.h(3, ...)``, ``r.warn``,
  ``r.table(df, name)`` and ``r.figure(fig, name, caption)``.

What a section may read from ``r``: ``r.other`` (the ``--compare`` dataset or ``None``),
``r.coverage``, ``r.confidence``, ``r.outputs`` (extra outputs asked for), ``r.table_outputs``,
``r.corr_cols``, ``r.klm``, ``r.requirements`` (evaluated requirements, DataFrame),
``r.failure_rate`` (dict), ``r.out`` (the output directory).  An exception inside a section is
shown in its place and the rest of the report is still written.

**An optional section is a module** that defines ``applies`` and ``build`` (the built-in ones:
:mod:`mc.report.sections.trajectories`, :mod:`~mc.report.sections.insertion`,
:mod:`~mc.report.sections.envelope`, :mod:`~mc.report.sections.sensitivity`,
:mod:`~mc.report.sections.budget`, :mod:`~mc.report.sections.compare_datasets`), plugged in by one
line of :data:`SECTIONS` where it belongs::

    Section.from_module("budget", "Error budget", "mc.report.sections.budget"),

The module is imported only when a report is written, so a feature's report code (and what it
imports) costs nothing to the reports that do not use it.  Code that cannot edit
:data:`SECTIONS` (a notebook, a plug-in) inserts its section with :func:`register` (``after=`` or
``before=`` an existing key), its module or any callables: ``Section(key, title, build,
applies=None)``, where ``build`` and ``applies`` may also be ``"module:function"`` strings.  See
``docs/report.md``.
"""
from .document import SECTIONS, Report, Section, register, write_report  # noqa: F401
