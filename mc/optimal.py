"""The old path of :mod:`mc.studies.optimal_reference` (``from mc.optimal import
solve_optimal_reference``): the same module."""
import sys

from .studies import optimal_reference as _optimal_reference

sys.modules[__name__] = _optimal_reference
