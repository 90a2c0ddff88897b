"""Counter-based random numbers for the sensor models (no global state).

A reading's noise depends only on ``(seed, counter)``: the run's seed and the
index of the reading.  SplitMix64 (Steele, Lea & Flood, "Fast splittable
pseudorandom number generators", OOPSLA 2014) hashes the pair to 64 bits; two
hashes make a standard normal deviate by the Box-Muller transform.  The same
seed gives the same noise sequence whatever the worker, chunk or order of runs.
"""
import math

import numpy as np

from ._jit import jit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)


@jit
def splitmix64(x):
    """SplitMix64 finaliser of ``x + golden`` (uint64 -> uint64)."""
    z = x + _GOLDEN
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@jit
def uniform(seed, counter):
    """Uniform deviate in (0, 1) from ``(seed, counter)`` (both int64)."""
    h = splitmix64(np.uint64(seed) ^ splitmix64(np.uint64(counter)))
    return ((h >> _S11) + np.uint64(1)) * (1.0 / 9007199254740993.0)


@jit
def normal(seed, counter):
    """Standard normal deviate from ``(seed, counter)`` (Box-Muller)."""
    u1 = uniform(seed, 2 * counter)
    u2 = uniform(seed, 2 * counter + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@jit
def normal_pair(seed, counter):
    """Two independent standard normal deviates from ``(seed, counter)`` (both Box-Muller outputs).

    The first equals :func:`normal` ``(seed, counter)``.  (Marsaglia's polar method,
    without trigonometry, measured four times slower here: its rejection loop.)
    """
    u1 = uniform(seed, 2 * counter)
    u2 = uniform(seed, 2 * counter + 1)
    r = math.sqrt(-2.0 * math.log(u1))
    a = 2.0 * math.pi * u2
    return r * math.cos(a), r * math.sin(a)
