"""Frames and orbital elements.

* ``xyz``: the thesis's simulation frame (Section 2.1, notes): Earth-centred,
  inertial, ``y`` up through the ignition point, ``x`` downrange, ``z`` cross
  range (``z = x cross y``).
* ``klm``: the target frame, ``xyz`` rotated by ``Gamma`` about ``z``
  (thesis eq 3.57): ``r_t = C r_x`` with
  ``C = [[cos G, -sin G, 0], [sin G, cos G, 0], [0, 0, 1]]``.  A point at range
  angle ``theta = atan2(x, y)`` has ``k = R sin(theta - G)``, ``l = R cos(theta - G)``;
  so ``k`` is horizontal (downrange) and ``l`` radial at the insertion point.
* ECI: at ignition the Earth-fixed frame and ECI coincide; the ``xyz`` axes are
  placed from the ignition point's latitude, longitude and the azimuth of ``x``.
"""
import math

import numpy as np

from .._jit import jit


@jit
def to_klm(gam, x, y, z):
    """Resolve an ``xyz`` vector in the klm frame rotated by ``gam`` (rad) (eq 3.58a)."""
    c = math.cos(gam)
    s = math.sin(gam)
    return c * x - s * y, s * x + c * y, z


@jit
def from_klm(gam, k, l, m):
    """Resolve a klm vector in ``xyz`` (eq 3.58b, ``C^-1 = C^T``)."""
    c = math.cos(gam)
    s = math.sin(gam)
    return c * k + s * l, -s * k + c * l, m


@jit
def range_angle(x, y):
    """Range angle ``Gamma`` (rad) that puts the point ``(x, y, .)`` on the l axis."""
    return math.atan2(x, y)


@jit
def site_axes(lat, lon, azimuth, out):
    """Rows of ``out`` (3x3) get the ``x``, ``y``, ``z`` axes resolved in ECI/ECEF at ignition.

    Parameters
    ----------
    lat, lon : float
        Geocentric latitude and longitude of the ignition point, rad.
    azimuth : float
        Azimuth of the downrange ``x`` axis, clockwise from north, rad.
    out : ndarray (3, 3)
    """
    cl = math.cos(lat)
    sl = math.sin(lat)
    co = math.cos(lon)
    so = math.sin(lon)
    up = (cl * co, cl * so, sl)
    east = (-so, co, 0.0)
    north = (-sl * co, -sl * so, cl)
    sa = math.sin(azimuth)
    ca = math.cos(azimuth)
    for i in range(3):
        out[0, i] = sa * east[i] + ca * north[i]
        out[1, i] = up[i]
    # z = x cross y
    out[2, 0] = out[0, 1] * out[1, 2] - out[0, 2] * out[1, 1]
    out[2, 1] = out[0, 2] * out[1, 0] - out[0, 0] * out[1, 2]
    out[2, 2] = out[0, 0] * out[1, 1] - out[0, 1] * out[1, 0]


@jit
def rv2coe(rx, ry, rz, vx, vy, vz, mu):
    """Classical orbital elements from position and velocity (any inertial frame).

    Parameters
    ----------
    rx, ry, rz : float
        Position, m.
    vx, vy, vz : float
        Velocity, m/s.
    mu : float
        Gravitational parameter, m^3/s^2.

    Returns
    -------
    a : float
        Semi-major axis, m (negative for a hyperbola, inf for a parabola).
    e : float
        Eccentricity.
    i : float
        Inclination to the frame's xy plane, rad.
    raan, argp, nu : float
        Node, argument of periapsis and true anomaly, rad (0 where undefined:
        equatorial orbits measure from x, circular ones from the node).

    Notes
    -----
    Vallado, *Fundamentals of Astrodynamics and Applications*, Algorithm 9.
    """
    r = math.sqrt(rx * rx + ry * ry + rz * rz)
    v2 = vx * vx + vy * vy + vz * vz
    hx = ry * vz - rz * vy
    hy = rz * vx - rx * vz
    hz = rx * vy - ry * vx
    h = math.sqrt(hx * hx + hy * hy + hz * hz)
    rv = rx * vx + ry * vy + rz * vz
    ex = ((v2 - mu / r) * rx - rv * vx) / mu
    ey = ((v2 - mu / r) * ry - rv * vy) / mu
    ez = ((v2 - mu / r) * rz - rv * vz) / mu
    e = math.sqrt(ex * ex + ey * ey + ez * ez)
    energy = 0.5 * v2 - mu / r
    if energy == 0.0:
        a = math.inf
    else:
        a = -mu / (2.0 * energy)
    i = math.acos(min(1.0, max(-1.0, hz / h)))
    nx = -hy
    ny = hx
    n = math.sqrt(nx * nx + ny * ny)
    eps = 1e-11
    if n > eps * h:
        raan = math.atan2(ny, nx) % (2.0 * math.pi)
    else:
        raan = 0.0
        nx = 1.0
        ny = 0.0
        n = 1.0
    if e > eps:
        cw = (nx * ex + ny * ey) / (n * e)
        argp = math.acos(min(1.0, max(-1.0, cw)))
        # sign of argp from the e vector relative to the orbit normal
        sx = ny * ez - 0.0 * ey
        sy = 0.0 * ex - nx * ez
        sz = nx * ey - ny * ex
        if (sx * hx + sy * hy + sz * hz) < 0.0:
            argp = 2.0 * math.pi - argp
        cn = (ex * rx + ey * ry + ez * rz) / (e * r)
        nu = math.acos(min(1.0, max(-1.0, cn)))
        if rv < 0.0:
            nu = 2.0 * math.pi - nu
    else:
        argp = 0.0
        cn = (nx * rx + ny * ry) / (n * r)
        nu = math.acos(min(1.0, max(-1.0, cn)))
        if rz < 0.0 and n > 0.0:
            nu = 2.0 * math.pi - nu
    return a, e, i, raan, argp, nu


def axes_eci(lat, lon, azimuth):
    """Python helper: the 3x3 matrix whose rows are the xyz axes in ECI (see :func:`site_axes`)."""
    out = np.empty((3, 3))
    site_axes(lat, lon, azimuth, out)
    return out


@jit
def target_state(a, e, hx, hy, hz, px, py, pz, argp_free, nu_fixed, mu, x, y, z):
    """The target orbit's position and velocity where the radius through ``(x, y, z)`` meets its plane.

    The target is an orbit by its elements: semi-major axis ``a`` (m), eccentricity ``e``, the
    unit normal of its plane ``h`` (along its angular momentum) and the unit vector to its
    periapsis ``p`` (in the plane), all resolved in the simulation frame.  The point ``(x, y,
    z)`` is projected on the plane; its true anomaly is the angle from ``p`` to it about ``h``
    (or ``nu_fixed`` when ``argp_free``: the insertion is at that true anomaly and the periapsis
    where that puts it).  There (Vallado, *Fundamentals of Astrodynamics*, eqs 2-47, 2-73)::

        r_t = a (1 - e^2) / (1 + e cos nu),   v_t = sqrt(mu (2 / r_t - 1 / a)),
        tan fpa = e sin nu / (1 + e cos nu)

    and ``v_t`` lies along ``cos fpa i_d + sin fpa i_r`` with ``i_r`` the radial and
    ``i_d = h x i_r`` the downrange unit vectors.

    Returns
    -------
    tuple
        ``(r_t (3), v_t (3), i_r (3), i_d (3), nu)``: m, m/s, unit vectors, rad.
    """
    c = x * hx + y * hy + z * hz
    qx = x - c * hx
    qy = y - c * hy
    qz = z - c * hz
    qn = math.sqrt(qx * qx + qy * qy + qz * qz)
    irx = qx / qn
    iry = qy / qn
    irz = qz / qn
    idx = hy * irz - hz * iry
    idy = hz * irx - hx * irz
    idz = hx * iry - hy * irx
    if argp_free:
        nu = nu_fixed
    else:
        # angle from p to i_r about h
        cx = py * irz - pz * iry
        cy = pz * irx - px * irz
        cz = px * iry - py * irx
        nu = math.atan2(cx * hx + cy * hy + cz * hz, px * irx + py * iry + pz * irz)
    cn = math.cos(nu)
    sn = math.sin(nu)
    rt = a * (1.0 - e * e) / (1.0 + e * cn)
    vt = math.sqrt(mu * (2.0 / rt - 1.0 / a))
    den = math.sqrt(1.0 + 2.0 * e * cn + e * e)
    cg = (1.0 + e * cn) / den
    sg = e * sn / den
    vdx = vt * (cg * idx + sg * irx)
    vdy = vt * (cg * idy + sg * iry)
    vdz = vt * (cg * idz + sg * irz)
    return (rt * irx, rt * iry, rt * irz, vdx, vdy, vdz, irx, iry, irz, idx, idy, idz, nu)


def elements_to_vectors(a, e, inc, raan, argp, nu, mu):
    """Position (m) and velocity (m/s) of an orbit at true anomaly ``nu`` from its classical
    elements (rad), in the frame the elements are measured in (Vallado, Algorithm 10); and its
    unit angular-momentum and periapsis vectors.

    Returns
    -------
    r, v, h_hat, p_hat : ndarray (3,)
    """
    p = a * (1.0 - e * e)
    r_pf = np.array([p * math.cos(nu) / (1.0 + e * math.cos(nu)), p * math.sin(nu) / (1.0 + e * math.cos(nu)), 0.0])
    v_pf = np.array([-math.sqrt(mu / p) * math.sin(nu), math.sqrt(mu / p) * (e + math.cos(nu)), 0.0])
    cO, sO = math.cos(raan), math.sin(raan)
    ci, si = math.cos(inc), math.sin(inc)
    cw, sw = math.cos(argp), math.sin(argp)
    R = np.array([[cO * cw - sO * sw * ci, -cO * sw - sO * cw * ci, sO * si],
                  [sO * cw + cO * sw * ci, -sO * sw + cO * cw * ci, -cO * si],
                  [sw * si, cw * si, ci]])
    return R @ r_pf, R @ v_pf, R[:, 2].copy(), R[:, 0].copy()
