"""What a lobe is: its formula, parameters, sampler and energy facts, declared once.

A lobe module imports the math interface of :mod:`fitting.expr` as ``m`` (every lobe names
it so) and defines three functions over it and one :class:`LobeType` that names them:

- ``brdf(wi, wo, p, opt)``: f in 1/sr, without the cosine. ``wi`` and ``wo`` point away
  from the surface; their z components arrive clamped to at least :data:`fitting.expr.TINY`,
  so cosines can be divided by freely. The horizon mask (f = 0 when either direction is at or
  below the horizon) is applied by :meth:`LobeType.value`, not by the lobe.
- ``sample(wi, u1, u2, p, opt)``: a direction ``wo`` from two uniforms in [0, 1).
- ``pdf(wi, wo, p, opt)``: the density of ``sample`` per unit solid angle over the whole
  sphere (directions that ``sample`` sends below the horizon count too, so it integrates to 1).

``p`` maps parameter names to expressions and ``opt`` holds the lobe's options (strings).
Both branches of every ``select`` are evaluated by vectorised backends, so a lobe keeps
every intermediate finite for any input, including directions below the horizon.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cached_property

from .. import expr as m
from ..expr import Expr, Vec3


@dataclass(frozen=True)
class Param:
    """One lobe parameter: its stack-file name, default, closed range and meaning."""

    name: str
    default: float
    lo: float
    hi: float
    doc: str


@dataclass(frozen=True)
class LobeType:
    id: str
    title: str
    params: tuple[Param, ...]
    brdf: Callable[..., Expr]
    sample: Callable[..., Vec3]
    pdf: Callable[..., Expr]
    reference: str
    #: What the parameters (and the lobe's scale) must satisfy for directional albedo <= 1.
    energy: str
    #: A proven upper bound of the lobe's directional albedo over its whole parameter box,
    #: or None where the albedo is unbounded or known only by quadrature.
    albedo_bound: float | None
    #: Option name -> allowed values; the first value is the default.
    options: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    #: Parameters that set a peak's width on a linear scale (Blender's Roughness sockets): the
    #: fitter's start screens them like the parameters it optimises in log space.
    widths: tuple[str, ...] = ()
    #: Parameters that only choose between branches (f does not vary with them within one: their
    #: derivative is 0 wherever it exists), such as the Principled's test for a Fresnel of 0.
    switches: tuple[str, ...] = ()
    #: Whether the lobe is isotropic (invariant under rotation about the normal) for params.
    isotropic_when: Callable[[Mapping[str, float]], bool] = lambda params: True
    reciprocal: bool = True
    #: f(M a, M b) == f(a, b) for every parameter value, M the mirror y -> -y: true of isotropic
    #: lobes and of anisotropic ones whose axes are x and y; a parameter that turns the axes
    #: about the normal breaks it. With ``reciprocal``, f is then the same at (wi, wo) and at
    #: (M wo, M wi), which the error report uses on tables that hold both (fitting.fit.metrics).
    mirror_symmetric: bool = True
    #: For lobes whose parameters can trade magnitude with the scale: params -> (canonical
    #: params, factor) with lobe(params) == factor * lobe(canonical params), so that fits
    #: return one representative of each equivalent family.
    canonical: Callable[[Mapping[str, float]], tuple[dict[str, float], float]] | None = None
    #: f is the same for every pair of directions (the Lambertian lobe): under an environment
    #: its radiance is its albedo pi f times the irradiance map E / pi at the normal, whatever
    #: the view, so one irradiance map serves it where other lobes need prefiltered maps.
    constant: bool = False

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    @cached_property
    def anisotropy_pairs(self) -> tuple[tuple[str, str], ...]:
        """Parameter pairs (a, b) such that a != b breaks the lobe's isotropy and a == b
        restores it (Lafortune's cx and cy, a microfacet lobe's alpha_x and alpha_y), found by
        probing :attr:`isotropic_when`, so a new lobe needs no extra metadata. A fit to an
        isotropic source ties each pair; environment maps filter by the pair's geometric mean."""
        defaults = self.defaults()
        if not self.isotropic_when(defaults):
            return ()
        pairs = []
        for a, b in itertools.combinations(self.params, 2):
            if (a.lo, a.hi) != (b.lo, b.hi):
                continue
            # A probe value well away from the default, inside the range.
            v = a.lo + 0.37 * (a.hi - a.lo)
            if v == defaults[a.name]:
                v = a.lo + 0.71 * (a.hi - a.lo)
            broken = not self.isotropic_when({**defaults, a.name: v})
            restored = self.isotropic_when({**defaults, a.name: v, b.name: v})
            if broken and restored:
                pairs.append((a.name, b.name))
        return tuple(pairs)

    def defaults(self) -> dict[str, float]:
        return {p.name: p.default for p in self.params}

    def default_options(self) -> dict[str, str]:
        return {name: values[0] for name, values in self.options.items()}

    def value(self, wi: Vec3, wo: Vec3, p: Mapping[str, Expr], opt: Mapping[str, str]) -> Expr:
        """f(wi, wo) with the horizon mask; the expression every backend evaluates."""
        above = m.land(m.gt(wi.z, 0.0), m.gt(wo.z, 0.0))
        body = self.brdf(clamp_z(wi), clamp_z(wo), p, opt)
        return m.select(above, body, 0.0)

    def sample_dir(self, wi: Vec3, u1: Expr, u2: Expr, p: Mapping[str, Expr], opt: Mapping[str, str]) -> Vec3:
        return self.sample(clamp_z(wi), u1, u2, p, opt)

    def pdf_value(self, wi: Vec3, wo: Vec3, p: Mapping[str, Expr], opt: Mapping[str, str]) -> Expr:
        return self.pdf(clamp_z(wi), wo, p, opt)


def clamp_z(v: Vec3) -> Vec3:
    """``v`` with z at least TINY: unchanged above the horizon, and below it keeps every
    cosine positive and ``normalize(wi + wo)`` a unit vector, so lobe bodies stay finite."""
    return Vec3(v.x, v.y, m.max(v.z, m.TINY))
