"""The accelerometer reading flight IGM (and PEG with sensed tau) takes the burning stage's tau from.

The reading is the mean sensed (non-gravitational) acceleration over a window,
from the state's sensed-velocity counter (:data:`core.dynamics.I_CNT`), with a
scale-factor error, a bias and white noise drawn from the run's seed
(:mod:`core.models.rng`); ``tau = m / mdot`` follows from it exactly for a
constant mass flow (:func:`tau_from_dv`).
"""
import math

from .._jit import jit
from ..models.rng import normal


@jit
def sensed_mean_accel(rec, dvx, dvy, dvz, window, counter):
    """Accelerometer reading: mean non-gravitational acceleration over a window.

    ``a_m = (1 + k) dv / window + b + sigma n`` per axis, with scale-factor
    error ``k`` (``acc_scale``), bias ``b`` (``acc_bias``, m/s^2) and white
    noise of standard deviation ``sigma`` (``acc_noise``, m/s^2 per reading)
    drawn from the run's seed and the reading's counter (:mod:`core.models.rng`).

    Returns
    -------
    float
        Magnitude of the sensed mean acceleration, m/s^2.
    """
    k = 1.0 + rec.acc_scale
    ax = k * dvx / window + rec.acc_bias[0]
    ay = k * dvy / window + rec.acc_bias[1]
    az = k * dvz / window + rec.acc_bias[2]
    if rec.acc_noise > 0.0:
        ax += rec.acc_noise * normal(rec.seed, 3 * counter)
        ay += rec.acc_noise * normal(rec.seed, 3 * counter + 1)
        az += rec.acc_noise * normal(rec.seed, 3 * counter + 2)
    return math.sqrt(ax * ax + ay * ay + az * az)


@jit
def tau_from_dv(dv, window, vex):
    """Time constant ``tau = m / mdot`` (s) at the end of a window from its velocity gain.

    With constant mass flow, ``dv = vex ln((tau + window) / tau)`` over the
    window, so ``tau = window / (exp(dv / vex) - 1)`` -- the exact form of
    flight IGM's ``tau = vex / a`` for a finite sampling window.
    """
    x = dv / vex
    if x <= 0.0:
        return math.inf
    return window / math.expm1(x)
