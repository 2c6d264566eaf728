"""Rusinkiewicz half/difference coordinates and the MERL table's sample positions.

S. Rusinkiewicz, "A new change of variables for efficient BRDF representation", EGWR 1998:
a direction pair (wi, wo) is described by the half vector h = normalize(wi + wo), at polar
angles (theta_h, phi_h), and the difference vector d, which is wi seen from a frame in which
h is the normal:

    d = Ry(-theta_h) Rz(-phi_h) wi,        (theta_d, phi_d) = polar angles of d,

with Rz, Ry right-handed rotations about the local z (normal) and y (bitangent) axes. In the
half frame wo is d mirrored about the new normal, so the inverse is

    wi = Rz(phi_h) Ry(theta_h) d,    wo = Rz(phi_h) Ry(theta_h) (-d.x, -d.y, d.z).

This is the convention of MERL's reference reader ``BRDFRead.cpp``, whose
``std_coords_to_half_diff_coords`` rotates ``in`` (the light direction, our wi) about the
normal by -phi_h, then about the bitangent by -theta_h.

Angles are in radians: theta_h, theta_d in [0, pi], phi_h, phi_d in (-pi, pi]. Where an angle
is undefined (phi_h at theta_h = 0, phi_d at theta_d = 0) the formulas still give a valid
value and the pair maps back. Round trips are exact to 1e-15 or so, except as wo nears -wi
(theta_d -> pi/2): float unit vectors are unit only to ~1e-16, and that misfit turns h by
about 1e-16 / |wi + wo|. Where wi + wo vanishes, h is the normal to wi nearest the surface
normal.
"""

from __future__ import annotations

import math

import numpy as np

#: MERL table resolution: theta_h, theta_d and phi_d (phi_d over [0, pi) only, by reciprocity).
MERL_RES_THETA_H = 90
MERL_RES_THETA_D = 90
MERL_RES_PHI_D = 180


def _rotate_z(x, y, z, cos_a, sin_a):
    return x * cos_a - y * sin_a, x * sin_a + y * cos_a, z


def _rotate_y(x, y, z, cos_a, sin_a):
    return x * cos_a + z * sin_a, y, z * cos_a - x * sin_a


def half_diff_to_dirs(
    theta_h: np.ndarray, phi_h: np.ndarray, theta_d: np.ndarray, phi_d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The unit direction pair (wi, wo), each of shape (..., 3), at the given half/difference
    angles (broadcast together)."""
    # Trigonometry before broadcasting: on a grid given as axes it is computed per axis value.
    theta_h, phi_h, theta_d, phi_d = (np.asarray(a, dtype=np.float64) for a in (theta_h, phi_h, theta_d, phi_d))
    cos_ph, sin_ph = (1.0, 0.0) if phi_h.ndim == 0 and phi_h == 0.0 else (np.cos(phi_h), np.sin(phi_h))
    return half_diff_trig_to_dirs(np.cos(theta_h), np.sin(theta_h), np.cos(theta_d), np.sin(theta_d),
                                  np.cos(phi_d), np.sin(phi_d), cos_ph, sin_ph)


def half_diff_trig_to_dirs(cos_h, sin_h, cos_d, sin_d, cos_pd, sin_pd, cos_ph=1.0, sin_ph=0.0
                           ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`half_diff_to_dirs` from the cosines and sines of theta_h, theta_d, phi_d and
    phi_h (arrays that broadcast together). For tables, whose angles take a few values, the
    trigonometry is looked up per axis instead of computed per entry, most of the cost of a
    MERL table's sample positions (timed in bench/README.md); phi_h = 0 (the default) skips
    the rotation about the normal.

    Each result is a (..., 3) view of a (3, ...) array: every component is contiguous, which is
    how :class:`fitting.evaluate.Directions` reads them (without a copy), and stacking them so
    takes a third of the time interleaving them does (1.1 M pairs: 6 ms against 22 ms)."""
    dx, dy = sin_d * cos_pd, sin_d * sin_pd
    dx, dy, dz = np.broadcast_arrays(dx, dy, cos_d * np.ones_like(dx))
    # The rotation about y, shared by wi = (dx, dy, dz) and wo = (-dx, -dy, dz) and written
    # straight into the results: the same roundings as rotating each (negation is exact),
    # without the temporaries and the copy into place (a MERL table's sample set about 20 ms less).
    shape = np.broadcast_shapes(dx.shape, np.shape(cos_h), np.shape(sin_h))
    dtype = np.result_type(dx, dz, cos_h, sin_h)
    wi, wo = np.empty((3, *shape), dtype), np.empty((3, *shape), dtype)  # [k, ...]: 0-d views too
    a, b = np.multiply(dx, cos_h, out=wo[0, ...]), np.multiply(dz, sin_h, out=wi[2, ...])
    c, e = np.multiply(dz, cos_h, out=wo[2, ...]), np.multiply(dx, sin_h, out=wi[1, ...])
    np.add(a, b, out=wi[0, ...])
    np.subtract(b, a, out=wo[0, ...])  # over a, which is read no more
    np.subtract(c, e, out=wi[2, ...])  # over b
    np.add(c, e, out=wo[2, ...])
    np.copyto(wi[1, ...], dy)  # over e
    np.negative(dy, out=wo[1, ...])
    if not (np.isscalar(cos_ph) and cos_ph == 1.0 and np.isscalar(sin_ph) and sin_ph == 0.0):
        wi, wo = (np.stack(np.broadcast_arrays(*_rotate_z(*w, cos_ph, sin_ph))) for w in (wi, wo))
    return np.moveaxis(wi, 0, -1), np.moveaxis(wo, 0, -1)


def _half_vector(wi: np.ndarray, wo: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Components of normalize(wi + wo). Where the sum vanishes (wo = -wi) every h normal to wi
    mirrors wi into wo; take the one nearest the surface normal (the tangent x if wi = +-z)."""
    s = wi + wo
    norm = np.sqrt(np.einsum("...k,...k->...", s, s))
    degenerate = norm == 0.0
    if np.any(degenerate):
        fallback = np.array([0.0, 0.0, 1.0]) - wi[..., 2:3] * wi
        on_normal = np.einsum("...k,...k->...", fallback, fallback) == 0.0
        fallback[on_normal] = (1.0, 0.0, 0.0)
        s = np.where(degenerate[..., None], fallback, s)
        norm = np.sqrt(np.einsum("...k,...k->...", s, s))
    h = s / norm[..., None]
    return h[..., 0], h[..., 1], h[..., 2]


def dirs_to_half_diff(
    wi: np.ndarray, wo: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(theta_h, phi_h, theta_d, phi_d) of the direction pairs ``wi``, ``wo`` (..., 3), unit vectors
    in the local frame (z = normal), both pointing away from the surface."""
    wi, wo = np.broadcast_arrays(np.asarray(wi, dtype=np.float64), np.asarray(wo, dtype=np.float64))
    hx, hy, hz = _half_vector(wi, wo)
    # atan2 rather than acos: accurate at theta = 0 and pi/2 alike.
    r_h = np.hypot(hx, hy)
    on_axis = r_h == 0.0
    theta_h = np.arctan2(r_h, hz)
    phi_h = np.where(on_axis, 0.0, np.arctan2(hy, hx))  # arctan2(0, -0.0) would be pi
    # Rotation cosines straight from h's components (no trig round trip), each pair scaled to
    # unit length so that it is exactly the angle atan2 returned.
    inv_r = 1.0 / np.where(on_axis, 1.0, r_h)
    cp, sp = np.where(on_axis, 1.0, hx * inv_r), hy * inv_r
    length = np.hypot(r_h, hz)
    cos_h, sin_h = hz / length, r_h / length
    d = _rotate_y(*_rotate_z(wi[..., 0], wi[..., 1], wi[..., 2], cp, -sp), cos_h, -sin_h)
    theta_d = np.arctan2(np.hypot(d[0], d[1]), d[2])
    phi_d = np.arctan2(d[1], d[0])
    return theta_h, phi_h, theta_d, phi_d


#: Where a MERL entry's measurement sits inside the cell the reference reader looks it up in
#: (see :func:`merl_angles`): at the cell's lower corner (the documented convention) or at its
#: centre. :func:`fitting.sources.merl.detect_positions` tells them apart from the data.
MERL_POSITIONS = ("corners", "centres")


def merl_offset(positions: str = "corners") -> float:
    """The entry's position inside its cell, in index units: 0 at the corner, 1/2 at the centre."""
    if positions not in MERL_POSITIONS:
        raise ValueError(f"MERL entry positions must be one of {MERL_POSITIONS}, got {positions!r}")
    return 0.0 if positions == "corners" else 0.5


def merl_axes(positions: str = "corners") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The positions of the entries along each axis: theta_h (90,), theta_d (90,), phi_d (180,)."""
    offset = merl_offset(positions)
    theta_h = ((np.arange(MERL_RES_THETA_H) + offset) / MERL_RES_THETA_H) ** 2 * (math.pi / 2)
    theta_d = (np.arange(MERL_RES_THETA_D) + offset) / MERL_RES_THETA_D * (math.pi / 2)
    phi_d = (np.arange(MERL_RES_PHI_D) + offset) / MERL_RES_PHI_D * math.pi
    return theta_h, theta_d, phi_d


def merl_angles(positions: str = "corners") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(theta_h, theta_d, phi_d) of every MERL table entry, each of shape (90, 90, 180).

    W. Matusik, H. Pfister, M. Brand, L. McMillan, "A data-driven reflectance model",
    SIGGRAPH 2003, and MERL's reference reader ``BRDFRead.cpp``: entry (i, j, k), stored at
    flat index k + 180 (j + 90 i), is looked up from

        i = floor(sqrt(theta_h / (pi/2)) * 90),  j = floor(theta_d / (pi/2) * 90),
        k = floor(phi_d / pi * 180)  with phi_d folded into [0, pi) by reciprocity,

    each clamped to the table. The reader says which cell a direction falls in, not where in the
    cell the entry was measured. With ``positions="corners"`` (the documented convention) entry
    (i, j, k) sits where those indices are exactly i, j and k: theta_h = (i / 90)^2 pi/2 (finer
    near the specular peak), theta_d = j / 90 pi/2, phi_d = k / 180 pi; with ``"centres"`` at
    i + 1/2, j + 1/2 and k + 1/2.
    """
    return np.meshgrid(*merl_axes(positions), indexing="ij")


def merl_grid(positions: str = "corners") -> tuple[np.ndarray, np.ndarray]:
    """(wi, wo), each of shape (1458000, 3) float64, at the positions of :func:`merl_angles` in
    table order, with phi_h = 0 (MERL materials are isotropic). Many pairs have wi or wo below
    the horizon (with phi_d near 0 or pi, as soon as theta_h + theta_d > pi/2), where every
    BRDF is 0."""
    theta_h, theta_d, phi_d = (a.ravel() for a in merl_angles(positions))
    return half_diff_to_dirs(theta_h, 0.0, theta_d, phi_d)
