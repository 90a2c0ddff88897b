"""The old path of :mod:`mc.analysis.stats` (notebooks and scripts import ``mc.stats``): the same module."""
import sys

from .analysis import stats as _stats

sys.modules[__name__] = _stats
