"""Inverse-square gravity (thesis eq 2.37 / 3.55)."""
import math

from .._jit import jit


@jit
def gravity(x, y, z, mu):
    """Gravitational acceleration ``g = -mu r / |r|^3``.

    Parameters
    ----------
    x, y, z : float
        Position in any Earth-centred inertial frame, m.
    mu : float
        Gravitational parameter, m^3/s^2 (thesis: 3.986004418e14).

    Returns
    -------
    gx, gy, gz : float
        Acceleration in the same frame, m/s^2.
    """
    r2 = x * x + y * y + z * z
    k = -mu / (r2 * math.sqrt(r2))
    return k * x, k * y, k * z
