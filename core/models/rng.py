"""Counter-based random numbers for the sensor models (no global state).

A reading's noise depends only on ``(seed, counter)``: the run's seed and the
index of the reading.  SplitMix64 (Steele, Lea & Flood, "Fast splittable
pseudorandom number generators", OOPSLA 2014) hashes the pair to 64 bits; two
hashes make a standard normal deviate by the Box-Muller transform
(:func:`normal`, :func:`normal_pair`).  The same seed gives the same noise
sequence whatever the worker, chunk or order of runs.

:func:`normal_zig` draws a standard normal from the stream of ``(seed, counter)``
by the ziggurat method (Marsaglia & Tsang, "The ziggurat method for generating
random variables", J. Stat. Software 5(8), 2000; 256 layers, with 64-bit draws
whose layer, sign and abscissa bits are disjoint, which avoids the correlation
Doornik, "An improved ziggurat method to generate normal random samples", 2005,
found in the 32-bit original).  It needs one hash in 99 % of the draws and no
logarithm or trigonometry there: the INS's noise nodes (:func:`core.nav.ins.fill_to`)
take it.  Its stream is ``splitmix64(base + k golden)``, ``k = 0, 1, ...``, with
``base = seed ^ splitmix64(counter)``; its first draw is the hash of
:func:`uniform` ``(seed, counter)``, so a counter serves one of the two uses only.
"""
import math

import numpy as np

from .._jit import jit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_S8 = np.uint64(8)
_LAYER = np.uint64(255)
_ONE = np.uint64(1)


def _ziggurat_tables(n=256):
    """Layer abscissae ``x_0 > x_1 = r > ... > x_(n-1) > x_n = 0`` and ``f(x_i)`` of the ziggurat of
    ``f(x) = exp(-x^2/2)`` with ``n`` layers of equal area ``v`` (Marsaglia & Tsang 2000, section 2).

    Layer 0 is the base strip, the rectangle ``[0, r] x [0, f(r)]`` and the tail beyond ``r``, given the
    width ``x_0 = v / f(r)``; layer ``i >= 1`` is the rectangle of width ``x_i`` between the heights
    ``f(x_i)`` and ``f(x_(i+1))``.  ``r`` is found by bisection so that the top layer closes at
    ``f(0) = 1``; ``v = r f(r) + sqrt(pi/2) erfc(r / sqrt 2)``.  Returns ``(x, f, ratio, r, v)`` with
    ``ratio_i = x_(i+1) / x_i`` (the fast acceptance bound).  Plain Python floats: computed once at import.
    """
    def layers(r):
        fr = math.exp(-0.5 * r * r)
        v = r * fr + math.sqrt(0.5 * math.pi) * math.erfc(r / math.sqrt(2.0))
        x = [v / fr, r]
        for _ in range(1, n - 1):
            y = math.exp(-0.5 * x[-1] * x[-1]) + v / x[-1]
            if y >= 1.0:
                return x, v, 1.0 + (n - len(x))  # r too small: the layers close before the top
            x.append(math.sqrt(-2.0 * math.log(y)))
        return x, v, math.exp(-0.5 * x[-1] * x[-1]) + v / x[-1]

    lo, hi = 3.0, 4.5
    for _ in range(200):  # the top closes (y = 1) at r; y < 1 for r too large
        mid = 0.5 * (lo + hi)
        if layers(mid)[2] >= 1.0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 4e-16 * hi:
            break
    r = hi
    x, v, _ = layers(r)
    x = np.array(x + [0.0])
    f = np.exp(-0.5 * x * x)
    f[0] = math.exp(-0.5 * r * r)  # layer 0's top (its width x_0 is virtual)
    return x, f, x[1:] / x[:-1], r, v


ZIG_X, ZIG_F, ZIG_RATIO, ZIG_R, ZIG_V = _ziggurat_tables()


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
    h = splitmix64(stream_base(seed, counter))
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

    The first equals :func:`normal` ``(seed, counter)``.  Box-Muller rather than Marsaglia's polar
    method, which avoids the trigonometry but not a rejection loop (docs/performance.md).
    """
    u1 = uniform(seed, 2 * counter)
    u2 = uniform(seed, 2 * counter + 1)
    r = math.sqrt(-2.0 * math.log(u1))
    a = 2.0 * math.pi * u2
    return r * math.cos(a), r * math.sin(a)


@jit(inline="always")
def _stream(base, k):
    """Draw ``k`` of the stream ``base`` (uint64)."""
    return splitmix64(base + np.uint64(k) * _GOLDEN)


@jit(inline="always")
def _unit(h):
    """The top 53 bits of ``h`` as a uniform deviate in [0, 1)."""
    return np.int64(h >> _S11) * (1.0 / 9007199254740992.0)  # below 2^53: a signed conversion


@jit(inline="always")
def stream_base(seed, counter):
    """The stream of ``(seed, counter)``: ``seed ^ splitmix64(counter)`` (uint64) for :func:`zig_next`."""
    return np.uint64(seed) ^ splitmix64(np.uint64(counter))


@jit(inline="always")
def zig_next(base, k):
    """A standard normal deviate by the ziggurat method from draws ``k, k + 1, ...`` of the stream
    ``base`` (:func:`stream_base`); returns it and the index of the stream's next unused draw.

    A draw ``h`` gives the layer ``i`` (its low 8 bits), the sign (bit 8) and ``U`` in [0, 1) (its top 53
    bits); ``z = U x_i`` is accepted at once if ``U < x_(i+1) / x_i`` (98.5 % of the draws; inlined),
    else :func:`_zig_rest` goes on.
    """
    h = _stream(base, k)
    i = int(h & _LAYER)
    u = _unit(h)
    if u < ZIG_RATIO[i]:  # the sign from bit 8 without a branch (its outcome is a coin flip)
        return u * ZIG_X[i] * (1.0 - 2.0 * np.int64((h >> _S8) & _ONE)), k + 1
    return _zig_rest(base, k, h)


@jit
def _zig_rest(base, k, h):
    """:func:`zig_next` past the fast acceptance of draw ``k`` (``h``; out of line, 1.5 % of the draws).

    Layer 0 samples the tail beyond ``r`` (Marsaglia 1964: ``x = -ln(U1) / r, y = -ln(U2)`` until
    ``2 y > x^2``, then ``r + x``); a layer ``i >= 1`` accepts ``z = U x_i`` if a uniform height in the
    layer lies below ``exp(-z^2/2)``; otherwise the next draw starts again.  Each further uniform is the
    stream's next draw.  After 64 rejections in a row (probability below 1e-100) the stream's next two
    draws give a Box-Muller deviate, so the function always returns.
    """
    k += 1
    for _ in range(64):
        i = int(h & _LAYER)
        u = _unit(h)
        neg = (h >> _S8) & _ONE == _ONE
        if u < ZIG_RATIO[i]:
            z = u * ZIG_X[i]
            return (-z if neg else z), k
        if i == 0:
            for _ in range(64):
                x = -math.log(1.0 - _unit(_stream(base, k))) / ZIG_R
                y = -math.log(1.0 - _unit(_stream(base, k + 1)))
                k += 2
                if 2.0 * y > x * x:
                    z = ZIG_R + x
                    return (-z if neg else z), k
        else:
            z = u * ZIG_X[i]
            y = ZIG_F[i] + _unit(_stream(base, k)) * (ZIG_F[i + 1] - ZIG_F[i])
            k += 1
            if y < math.exp(-0.5 * z * z):
                return (-z if neg else z), k
        h = _stream(base, k)
        k += 1
    u1 = 1.0 - _unit(_stream(base, k))
    u2 = _unit(_stream(base, k + 1))
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2), k + 2


@jit
def normal_zig(seed, counter):
    """The first standard normal deviate of the stream of ``(seed, counter)`` (:func:`zig_next`)."""
    return zig_next(stream_base(seed, counter), 0)[0]
