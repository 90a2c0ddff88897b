"""The report's optional sections, one module each: ``applies(r, ds)`` and ``build(r, ds)``.

Each is listed in :data:`mc.report.SECTIONS` as ``Section.from_module(key, title, module)`` and
imported only when a report is written (the convention: :mod:`mc.report`).
"""
