"""Every backend gives the numbers numpy gives (issue 3, "Proof of equality").

Subjects: every lobe variant (one function of the generated library each; as a node group,
the one-lobe stack with scale 1), a 3-lobe Linear RGB stack, and a Fixed stack with other
lobes in every channel (both with the "variables" binding, so every case has its own
parameters and scales). Backends, all in float32, all fed the same float32 cases:

- ``osl_cycles``: the OSL library (or the stack's generated function) in a Script node,
  rendered by Cycles, one pixel per case;
- ``glsl``: the GLSL library (or stack function) in a compute shader run by moderngl on EGL;
- ``geometry_nodes``: the stack's geometry-nodes evaluator on a point cloud;
- ``shader_nodes_cycles``: the stack's shader node group rendered by Cycles (SVM);
- ``shader_nodes_eevee``: the same group rendered by EEVEE, for a smaller sample.

The reference is the foundation's numpy float64 evaluation, per lobe, of the very float32
inputs the backends get (so input rounding is no error source), summed with the scales here.

Random cases (10,000 per subject): directions uniform over the upper hemisphere, wo drawn from
a lobe's own sampler for half of them (so sharp lobes are seen where they are not negligible),
5 % with a direction below the horizon; exponents log-uniform in [1, 300], roughness
log-uniform in [0.02, 1] (Blender's roughness, alpha = roughness^2, and anisotropy, within
[-0.3, 0.3], so that the stretched alphas stay in that range), everything else uniform over its
range, scales uniform in [0, 1].
Asserted (the issue's bar): relative error <= 1e-4 where f > 1e-6, absolute <= 1e-6 below,
f finite and >= 0; plus, for random and stress cases alike, FLOAT32_FACTOR times how far
numpy's own float32 evaluation of the same formula is from its float64 one: where a formula
cancels (an F82 Fresnel near its zero, Multiscatter GGX's energy terms) no float32 backend can
do better than float32 arithmetic, in whatever order it rounds; elsewhere that term is ~1e-7.
Where that float32 term alone is more than half of f itself (UNRESOLVED_SHARE), float32 does
not resolve the value (another rounding order may land anywhere between 0 and twice f): a Principled thin film at a grazing view, whose Airy sum
divides by 1 - r21 r23 close to 0, leaves 1 - its estimate to float32's noise times a large
diffuse (measured: numpy float64 0.252, float32 0.311, Cycles' nodes 1.5e-4). There (stress
cases only, f above 1e-6) a value is asserted finite and between 0 and 2 f plus the bar: every
value the bar accepts still passes, and no value above that range does.

Stress cases (the foundation issue's list: theta up to 89.999 deg, wi = wo, mirror pairs, near
mirror pairs, below the horizon, n up to 1e6, alpha down to 1e-4, negative cz, f0 over
[0, 1], zero scales): finite, >= 0, and

    |f_backend - f| <= max(1e-4 |f|, 1e-6) + ULPS * (S_inputs + S_pow)

because float32 cannot do better there, whatever the backend:

- S_inputs = sum over every scalar input x_j of |f(x + d_j) - f(x - d_j)| / 2 with d_j one
  float32 ulp of x_j (2^-24 for a direction component, 2^-24 |x_j| for a parameter): how far f
  moves when the inputs move by the rounding every float32 evaluation commits on its way
  (alpha = 1e-4 makes D change by ~1e-3 per ulp of the half vector);
- S_pow = sum over lobes of |s_k f_k| n_k 2^-24 with n_k the lobe's largest exponent (n, nu,
  nv): the condition number of x^n is n, and the base x (n . h, the Lafortune product) carries
  a rounding error of its own that no input perturbation reproduces (at the mirror pair n . h is
  1 to first order in every input, yet float32 normalize gives 1 - 2^-24, and (1 - 2^-24)^1e4
  is 1 - 6e-4);
- ULPS = 16: the bases and arguments are the result of about ten float32 operations
  (normalize, dots, sums), each rounding by half an ulp, and pow, exp and sqrt add a few ulps
  of their own (Mesa's pow is exp2(n log2 x)). exp(-E) (Ward, Beckmann) amplifies E's
  relative error by E, which stays below 40 wherever f > 1e-6, inside the 1e-4 term.

EEVEE keeps its film in half floats, so its material emits each value in three parts that
half floats hold exactly (see :mod:`tests.blender.bpy_harness`), after multiplying it by a power of two
taken from the reference that brings it near 1. That product is exact, so the comparison is
not weakened: the parts hold a value to 2^-32 while it is within a factor 2 of the reference,
and to 2^-11 beyond, far outside every tolerance. The worst errors of every backend are
printed at the end of the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pytest

from fitting.backends.variants import lobe_variants, variant_name
from tests.blender import bpy_harness
from tests.blender.bpy_harness import Cases
from tests.fitting.test_stress import EXTREMES, degenerate_pairs
from tests.helpers import sph, upper_hemisphere

N_RANDOM = 10_000
N_STRESS = 2_000
N_EEVEE_RANDOM = 1_024
N_EEVEE_STRESS = 256
EXPONENTS = ("n", "nu", "nv", "b")  # b: the sharpness of the Löw lobes
ROUGHNESS = ("alpha_x", "alpha_y")
EPS32 = 2.0**-24
ULPS = 16
#: Times numpy's own float32 evaluation's distance from its float64 one, added to both bars.
FLOAT32_FACTOR = 4
#: The bar's float32 term, as a share of |f|, beyond which float32 does not resolve f (module docs).
UNRESOLVED_SHARE = 0.5
REL_TOL = 1e-4
ABS_TOL = 1e-6
STRESS_THETAS = (0.0, 30.0, 60.0, 85.0, 89.0, 89.9, 89.99, 89.999)
BELOW_THETAS = (90.001, 90.1, 100.0, 135.0, 180.0)

ext = bpy_harness.extension_module

SUBJECTS = [variant_name(t, o) for t, o in lobe_variants()] + ["linear_stack", "fixed_stack"]
BACKENDS = ["osl_cycles", "glsl", "geometry_nodes", "shader_nodes_cycles", "shader_nodes_eevee"]


def make_stacks() -> dict:
    """Every subject's stack, built with the installed extension's classes."""
    Lobe, Stack = ext("fitting.stack").Lobe, ext("fitting.stack").Stack
    stacks = {variant_name(t, o): Stack.linear([Lobe.make(t, [1.0], dict(o))]) for t, o in lobe_variants()}
    stacks["linear_stack"] = Stack.linear([
        Lobe.make("lambert", [0.2, 0.3, 0.1]),
        Lobe.make("lafortune", [0.6, 0.5, 0.4], cx=-0.9, cy=-0.8, cz=0.9, n=20.0),
        Lobe.make("cook_torrance", [0.3, 0.4, 0.5], {"distribution": "beckmann"}, alpha_x=0.3, alpha_y=0.1),
    ])
    stacks["fixed_stack"] = Stack.fixed([
        [Lobe.make("ward", 0.4, alpha_x=0.2, alpha_y=0.35), Lobe.make("ashikhmin_shirley_diffuse", 0.5)],
        [Lobe.make("ashikhmin_shirley", 0.8, nu=40.0, nv=15.0)],
        [Lobe.make("blinn_phong", 0.3, n=60.0), Lobe.make("cook_torrance", 0.6, alpha_x=0.15, alpha_y=0.4)],
    ])
    assert list(stacks) == SUBJECTS
    return stacks


@dataclass(frozen=True)
class Role:
    """What a graph input of the "variables" binding is: a lobe parameter or a scale."""

    term: int
    param: object | None  # the lobe's Param, or None for a scale
    channel: int  # the channel a scale weights


@dataclass
class Subject:
    """One function under test, its float32 cases and the float64 reference on them."""

    name: str
    stack: object

    @property
    def channels(self) -> int:
        return self.stack.channels

    @property
    def variant(self) -> tuple[str, tuple] | None:
        """(type id, options) when the subject is a single library function."""
        if self.name.endswith("_stack"):
            return None
        lobe = self.stack.lobes[0]
        return lobe.type, lobe.options_key

    @cached_property
    def terms(self) -> list:
        return list(self.stack.terms(include_zero=True))

    @cached_property
    def inputs(self) -> list[str]:
        """Graph inputs in the order the generated stack functions take them."""
        return list(ext("fitting.stack_graph").stack_graph(self.stack, "variables").inputs)

    @cached_property
    def roles(self) -> dict[str, Role]:
        sg = ext("fitting.stack_graph")
        roles = {}
        for k, term in enumerate(self.terms):
            for p in term.lobe.lobe_type.params:
                roles[sg.param_name(k, p.name)] = Role(k, p, -1)
            for c in range(len(term.lobe.scale)):
                roles[sg.scale_name(k, c)] = Role(k, None, c if term.channel is None else term.channel)
        assert set(roles) == set(self.inputs), "stack_graph names its inputs as param_name/scale_name say"
        return roles

    @cached_property
    def library_args(self) -> list[str]:
        """A single lobe's inputs in the order its library function takes them."""
        lobe = self.stack.lobes[0]
        return [ext("fitting.stack_graph").param_name(0, p) for p in lobe.lobe_type.param_names]

    def term_params(self, k: int, inputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {r.param.name: inputs[name] for name, r in self.roles.items() if r.term == k and r.param}

    # -- the reference ----------------------------------------------------------------------

    def reference(self, wi, wo, inputs, dtype=np.float64) -> tuple[np.ndarray, np.ndarray]:
        """f (n, C) evaluated by numpy in ``dtype`` (summed in float64), and S_pow (n, C) of
        the module docstring."""
        ev = ext("fitting.evaluate")
        dirs = ev.Directions(np.asarray(wi, dtype), np.asarray(wo, dtype), dtype)
        inputs = {name: np.asarray(v, dtype) for name, v in inputs.items()}
        f = np.zeros((len(dirs.env["wi_x"]), self.channels))
        s_pow = np.zeros_like(f)
        for k, term in enumerate(self.terms):
            params = self.term_params(k, inputs)
            value = ev.lobe_value(term.lobe.type, params, dirs, term.lobe.options)
            exponent = np.max([params[p] for p in EXPONENTS if p in params], axis=0, initial=0.0)
            for name, r in self.roles.items():
                if r.term == k and r.param is None:
                    f[:, r.channel] += inputs[name] * value
                    s_pow[:, r.channel] += np.abs(inputs[name] * value) * exponent * EPS32
        return f, s_pow

    def sensitivity(self, cases: Cases) -> np.ndarray:
        """S_inputs + S_pow (n, C) of the module docstring, at float32 resolution."""
        wi, wo = cases.wi.astype(np.float64), cases.wo.astype(np.float64)
        inputs = {name: v.astype(np.float64) for name, v in cases.inputs.items()}
        _, total = self.reference(wi, wo, inputs)
        for vector in ("wi", "wo"):
            for axis in range(3):
                moved = []
                for sign in (1.0, -1.0):
                    w = {"wi": wi.copy(), "wo": wo.copy()}
                    w[vector][:, axis] += sign * EPS32
                    moved.append(self.reference(w["wi"], w["wo"], inputs)[0])
                total += np.abs(moved[0] - moved[1]) / 2.0
        for name in self.inputs:
            moved = []
            for sign in (1.0, -1.0):
                changed = dict(inputs)
                changed[name] = inputs[name] * (1.0 + sign * EPS32)
                moved.append(self.reference(wi, wo, changed)[0])
            total += np.abs(moved[0] - moved[1]) / 2.0
        return total

    # -- cases ------------------------------------------------------------------------------

    def random_cases(self, rng: np.random.Generator, n: int) -> Cases:
        inputs = {}
        for name, r in self.roles.items():
            if self.variant and r.param is None:
                inputs[name] = np.ones(n)  # a library function has no scale
            elif r.param is None:
                inputs[name] = rng.uniform(0.0, 1.0, n)
            elif r.param.name in EXPONENTS:
                inputs[name] = np.exp(rng.uniform(np.log(1.0), np.log(300.0), n))
            elif r.param.name in ROUGHNESS:
                inputs[name] = np.exp(rng.uniform(np.log(0.02), np.log(1.0), n))
            elif r.param.name == "roughness":  # Blender's, alpha = roughness^2: alphas as above
                inputs[name] = np.exp(rng.uniform(np.log(math.sqrt(0.02 / 0.7)), 0.0, n))
            elif r.param.name == "anisotropy":  # ... once stretched by anisotropy within +-0.3
                inputs[name] = rng.uniform(max(r.param.lo, -0.3), min(r.param.hi, 0.3), n)
            else:
                inputs[name] = rng.uniform(r.param.lo, r.param.hi, n)
        wi, wo = upper_hemisphere(rng, n), upper_hemisphere(rng, n)
        sampled = rng.random(n) < 0.5
        which = rng.integers(len(self.terms), size=n)
        u = rng.random((n, 2))
        for k, term in enumerate(self.terms):
            mask = sampled & (which == k)
            params = {p: v[mask] for p, v in self.term_params(k, inputs).items()}
            wo[mask] = ext("fitting.evaluate").lobe_sample(
                term.lobe.type, params, wi[mask], u[mask], term.lobe.options)
        wo /= np.linalg.norm(wo, axis=-1, keepdims=True)
        below = rng.random(n) < 0.05
        flip_wi = below & (rng.random(n) < 0.5)
        wi[flip_wi, 2] *= -1.0
        wo[below & ~flip_wi, 2] = -np.abs(wo[below & ~flip_wi, 2])
        return _float32_cases(wi, wo, inputs)

    def stress_cases(self, rng: np.random.Generator, n: int) -> Cases:
        """Half the foundation's degenerate pairs (tests/fitting/test_stress.py), half pairs at its
        grazing angles: independent, near the mirror direction, one below the horizon.
        Parameters mostly at the foundation's extremes, scales 0 or 1 or in between."""
        inputs = {}
        for name, r in self.roles.items():
            if r.param is None:
                scale = np.where(rng.random(n) < 0.5, rng.choice([0.0, 1.0], n), rng.uniform(0.0, 1.0, n))
                inputs[name] = np.ones(n) if self.variant else scale
            else:
                inputs[name] = _stress_values(r.param, rng, n)
        pair_wi, pair_wo = degenerate_pairs()
        pick = rng.integers(len(pair_wi), size=n)
        wi, wo = pair_wi[pick], pair_wo[pick]
        own = np.arange(n) >= n // 2
        kind = rng.integers(3, size=n)
        a = sph(rng.choice(STRESS_THETAS, n), rng.uniform(0.0, 360.0, n))
        mirrored = a * [-1.0, -1.0, 1.0]
        nudge = rng.normal(size=(n, 3)) * np.exp(rng.uniform(np.log(1e-5), np.log(1e-2), n))[:, None]
        b = np.select([kind[:, None] == 0, kind[:, None] == 1],
                      [sph(rng.choice(STRESS_THETAS, n), rng.uniform(0.0, 360.0, n)),
                       (mirrored + nudge) / np.linalg.norm(mirrored + nudge, axis=-1, keepdims=True)],
                      sph(rng.choice(BELOW_THETAS, n), rng.uniform(0.0, 360.0, n)))
        swap = rng.random(n) < 0.5
        wi[own] = np.where(swap[:, None], b, a)[own]
        wo[own] = np.where(swap[:, None], a, b)[own]
        return _float32_cases(wi, wo, inputs)


def _stress_values(param, rng: np.random.Generator, n: int) -> np.ndarray:
    """The foundation's extremes of a parameter (clipped to its range) for 3 cases in 4, the
    rest spread over the range (log-uniformly for exponents)."""
    extremes = np.clip(EXTREMES[param.name], param.lo, param.hi)
    if param.name in EXPONENTS:
        lo = max(param.lo, 1e-3)
        spread = np.exp(rng.uniform(np.log(lo), np.log(param.hi), n))
    else:
        spread = rng.uniform(param.lo, param.hi, n)
    return np.where(rng.random(n) < 0.75, rng.choice(extremes, n), spread)


def _float32_cases(wi, wo, inputs) -> Cases:
    return Cases(wi.astype(np.float32), wo.astype(np.float32),
                 {name: np.asarray(v, np.float32) for name, v in inputs.items()})


@dataclass
class Prepared:
    """A subject's cases (random then stress), reference and stress tolerance."""

    subject: Subject
    cases: Cases
    n_random: int
    reference: np.ndarray  # (n, C) float64
    tolerance: np.ndarray  # (n, C): the random cases' bar, then the stress cases' bound
    unresolved: np.ndarray  # (n, C): values float32 does not resolve (module docs)

    def head(self, n_random: int, n_stress: int) -> np.ndarray:
        """Indices of the first n_random random and n_stress stress cases."""
        return np.r_[0:n_random, self.n_random:self.n_random + n_stress]


def concat(a: Cases, b: Cases) -> Cases:
    return Cases(np.vstack([a.wi, b.wi]), np.vstack([a.wo, b.wo]),
                 {k: np.concatenate([a.inputs[k], b.inputs[k]]) for k in a.inputs})


def take(cases: Cases, index: np.ndarray) -> Cases:
    return Cases(cases.wi[index], cases.wo[index], {k: v[index] for k, v in cases.inputs.items()})


# ---------------------------------------------------------------------------------------------
# Fixtures: cases once, then every backend once for all subjects


@pytest.fixture(scope="module")
def prepared(workbench) -> dict[str, Prepared]:
    out = {}
    for seed, (name, stack) in enumerate(make_stacks().items()):
        subject = Subject(name, stack)
        rng = np.random.default_rng(1000 + seed)
        random, stress = subject.random_cases(rng, N_RANDOM), subject.stress_cases(rng, N_STRESS)
        cases = concat(random, stress)
        reference, _ = subject.reference(cases.wi, cases.wo, cases.inputs)
        with np.errstate(all="ignore"):
            spread = FLOAT32_FACTOR * np.abs(subject.reference(cases.wi, cases.wo, cases.inputs, np.float32)[0]
                                             - reference)
        r = reference[:N_RANDOM]
        random_tol = np.where(np.abs(r) > ABS_TOL, REL_TOL * np.abs(r), ABS_TOL) + spread[:N_RANDOM]
        s = reference[N_RANDOM:]
        stress_tol = (np.maximum(REL_TOL * np.abs(s), ABS_TOL) + ULPS * subject.sensitivity(stress)
                      + spread[N_RANDOM:])
        unresolved = (spread > UNRESOLVED_SHARE * np.abs(reference)) & (np.abs(reference) > ABS_TOL)
        unresolved[:N_RANDOM] = False  # the random cases keep their bar
        out[name] = Prepared(subject, cases, N_RANDOM, reference, np.vstack([random_tol, stress_tol]), unresolved)
    return out


def _osl_source(subject: Subject) -> str:
    osl = ext("fitting.backends.osl")
    params = "".join(f"    float {name} = 0,\n" for name in subject.inputs)
    if subject.variant:
        type_id, options = subject.variant
        args = ", ".join(subject.library_args)
        body = (f"    C = color(brdf_{variant_name(type_id, options)}(wi, wo{', ' if args else ''}{args}),"
                f" {bpy_harness.CASE_INDEX}, 0.0) * emission();")
        return (f"{osl.library()}\nshader brdf_case(\n    vector wi = 0,\n"
                f"    vector wo = 0,\n{params}    float {bpy_harness.CASE_INDEX} = 0,\n"
                f"    output closure color C = 0)\n{{\n{body}\n}}\n")
    args = "".join(f", {name}" for name in subject.inputs)
    return (f"{osl.stack_function(subject.stack, 'case', 'variables')}\n\n"
            f"shader brdf_case(\n    vector wi = 0,\n    vector wo = 0,\n{params}"
            f"    output closure color C = 0)\n{{\n    float f[3];\n    brdf_stack_case(wi, wo{args}, f);\n"
            f"    C = color(f[0], f[1], f[2]) * emission();\n}}\n")


def _colour_values(subject: Subject, pixels: np.ndarray, n: int) -> np.ndarray:
    """(n, C) from pixels; a single-channel subject has the case index in green: checked."""
    if subject.channels == 1:
        np.testing.assert_array_equal(pixels[:, 1], np.arange(n, dtype=np.float32),
                                      err_msg="pixels are not where their cases are")
    return pixels[:, : subject.channels].astype(np.float64)


@pytest.fixture(scope="module")
def osl_cycles(prepared, tmp_path_factory) -> dict[str, np.ndarray]:
    bpy_harness.reset_blender()
    blocks = [(bpy_harness.osl_material(f"osl {name}", _osl_source(p.subject),
                                        ["wi", "wo", *p.subject.inputs]
                                        + ([bpy_harness.CASE_INDEX] if p.subject.variant else [])),
               _with_index(p.cases)) for name, p in prepared.items()]
    pixels = bpy_harness.render_blocks("CYCLES", blocks, tmp_path_factory.mktemp("osl") / "osl.exr",
                                       width=512, osl=True)
    return {name: _colour_values(p.subject, px, len(p.cases)) for (name, p), px in zip(prepared.items(), pixels)}


def _with_index(cases: Cases) -> Cases:
    """The cases with their index within the block (what single-channel materials emit in green)."""
    index = np.arange(len(cases), dtype=np.float32)
    return Cases(cases.wi, cases.wo, {**cases.inputs, bpy_harness.CASE_INDEX: index})


@pytest.fixture(scope="module")
def glsl(prepared) -> dict[str, np.ndarray]:
    glsl_backend = ext("fitting.backends.glsl")
    out = {}
    for name, p in prepared.items():
        subject = p.subject
        if subject.variant:
            type_id, options = subject.variant
            args = "".join(f", input({subject.inputs.index(name)})" for name in subject.library_args)
            functions = glsl_backend.library()
            call = f"f[0] = brdf_{variant_name(type_id, options)}(wi, wo{args});"
        else:
            args = "".join(f", input({j})" for j in range(len(subject.inputs)))
            functions = glsl_backend.stack_function(subject.stack, "case", "variables")
            call = f"brdf_stack_case(wi, wo{args}, f);"
        out[name] = bpy_harness.glsl_eval(functions, call, p.cases, subject.inputs, subject.channels,
                                          glsl_backend.storage_buffers())
    return out


def _sockets(subject: Subject) -> dict[str, str]:
    """Case attribute -> the node group's input socket (wo excluded: positions carry it)."""
    labels = ext("brdf_addon.nodes.node_groups").socket_labels(subject.stack)
    return {"wi": "wi", **{name: labels[name] for name in subject.inputs}}


@pytest.fixture(scope="module")
def geometry_nodes(prepared) -> dict[str, np.ndarray]:
    bpy_harness.reset_blender()
    node_groups = bpy_harness.extension_module("brdf_addon.nodes.node_groups")
    out = {}
    for name, p in prepared.items():
        group = node_groups.build_geometry_evaluator(p.subject.stack, f"evaluate {name}")
        outputs = [f"brdf_{c}" for c in node_groups.channel_names(p.subject.stack)]
        out[name] = bpy_harness.geometry_nodes_eval(group, p.cases, _sockets(p.subject), outputs)
    return out


def _shader_group_blocks(prepared, split: bool, n_random: int, n_stress: int):
    node_groups = ext("brdf_addon.nodes.node_groups")
    labels = ext("brdf_addon.nodes.node_groups").socket_labels
    blocks = []
    for name, p in prepared.items():
        subject = p.subject
        group = node_groups.build_function_group(subject.stack, f"function {name}", node_groups.SHADER)
        sockets = [labels(subject.stack)[input_name] for input_name in subject.inputs]
        channels = node_groups.channel_names(subject.stack)
        material = bpy_harness.group_material(f"nodes {name}", group, sockets, channels, split)
        index = p.head(n_random, n_stress)
        if split:  # one pixel per case and channel
            c = subject.channels
            index = np.repeat(index, c)
            extra = {"mask": np.tile(np.eye(3, dtype=np.float32)[:c], (len(index) // c, 1)),
                     bpy_harness.SPLIT_SCALE: bpy_harness.split_scale(p.reference[index[::c]].ravel())}
        else:
            extra = {bpy_harness.CASE_INDEX: np.arange(len(index), dtype=np.float32)}
        cases = take(p.cases, index)
        inputs = bpy_harness.packed([cases.inputs[input_name] for input_name in subject.inputs])
        blocks.append((material, Cases(cases.wi, cases.wo, {**inputs, **extra})))
    return blocks


@pytest.fixture(scope="module")
def shader_nodes_cycles(prepared, tmp_path_factory) -> dict[str, np.ndarray]:
    bpy_harness.reset_blender()
    blocks = _shader_group_blocks(prepared, False, N_RANDOM, N_STRESS)
    pixels = bpy_harness.render_blocks("CYCLES", blocks, tmp_path_factory.mktemp("svm") / "svm.exr", width=512)
    return {name: _colour_values(p.subject, px, len(p.cases)) for (name, p), px in zip(prepared.items(), pixels)}


@pytest.fixture(scope="module")
def shader_nodes_eevee(prepared, tmp_path_factory) -> dict[str, np.ndarray]:
    """Values for the first N_EEVEE_RANDOM random and N_EEVEE_STRESS stress cases (NaN elsewhere)."""
    bpy_harness.reset_blender()
    blocks = _shader_group_blocks(prepared, True, N_EEVEE_RANDOM, N_EEVEE_STRESS)
    pixels = bpy_harness.render_blocks("EEVEE", blocks, tmp_path_factory.mktemp("eevee") / "eevee.exr",
                                       width=256)
    out = {}
    for (name, p), (_, cases), px in zip(prepared.items(), blocks, pixels):
        values = np.full(p.reference.shape, np.nan)
        index = p.head(N_EEVEE_RANDOM, N_EEVEE_STRESS)
        values[index] = bpy_harness.join_split(px, cases.inputs[bpy_harness.SPLIT_SCALE]).reshape(len(index), -1)
        out[name] = values
    return out


# ---------------------------------------------------------------------------------------------
# Tests


def test_pixels_are_their_cases(workbench, tmp_path) -> None:
    """A test pattern through all three renderers: pixel k of a 37 x 23 grid emits exactly
    (k, k / 2, k + 1/4) in Cycles (SVM and OSL); EEVEE's half-float film holds k and k / 2
    exactly (k < 2048) but rounds k + 1/4 above 512, which is why its values are split."""
    width, height = 37, 23
    n = width * height - 5  # a partly filled last row, as in the real renders
    k = np.arange(n, dtype=np.float64)
    expected = np.stack([k, k / 2, k + 0.25], axis=-1)
    for engine, osl in (("CYCLES", False), ("CYCLES", True), ("EEVEE", False)):
        bpy_harness.reset_blender()
        scene = bpy_harness.grid_scene(engine, width, height, osl)
        bpy_harness.grid_object(scene, width, height, {}, np.zeros(n, np.int32),
                                [bpy_harness.case_index_material()])
        pixels = bpy_harness.render_exr(scene, tmp_path / f"{engine}{osl}.exr").reshape(-1, 4)
        got = pixels[:n, :3].astype(np.float64)
        if engine == "EEVEE":
            np.testing.assert_array_equal(got[:, :2], expected[:, :2], err_msg="EEVEE pixel mapping")
            half = expected[:, 2].astype(np.float16).astype(np.float64)
            np.testing.assert_array_equal(got[:, 2], half, err_msg="EEVEE's film is not half float")
        else:
            np.testing.assert_array_equal(got, expected, err_msg=f"{engine} (OSL {osl}) pixel mapping")


def test_split_emission_round_trips_in_eevee(workbench, tmp_path) -> None:
    """Values from 1e-30 to 1e30 (and 0) emitted through the half-float split come back to
    within 4 float32 ulps: the split itself loses 2^-32, and EEVEE interpolates a face's
    attribute from its corners with barycentric weights whose float32 sum is 1 only to an ulp
    or two (so EEVEE's inputs, too, are its cases to within an ulp or two; the stress
    tolerance allows 16)."""
    bpy_harness.reset_blender()
    rng = np.random.default_rng(7)
    values = np.concatenate([[0.0, 1.0, 0.5, 1.5 - 2**-23], np.exp(rng.uniform(-69, 69, 500))]).astype(np.float32)
    material, tree = bpy_harness._new_material("split")
    bpy_harness.split_emission(tree, bpy_harness._attribute(tree, "value"))
    cases = Cases(np.zeros((len(values), 3), np.float32), np.zeros((len(values), 3), np.float32),
                  {"value": values, bpy_harness.SPLIT_SCALE: bpy_harness.split_scale(values)})
    (pixels,) = bpy_harness.render_blocks("EEVEE", [(material, cases)], tmp_path / "split.exr", width=64)
    got = bpy_harness.join_split(pixels, cases.inputs[bpy_harness.SPLIT_SCALE])
    np.testing.assert_allclose(got, values.astype(np.float64), rtol=4 * EPS32, atol=0)


@pytest.mark.parametrize("subject", SUBJECTS)
@pytest.mark.parametrize("backend", BACKENDS)
def test_backend_agrees_with_numpy(backend: str, subject: str, prepared, request) -> None:
    p = prepared[subject]
    values = request.getfixturevalue(backend)[subject]
    measured = np.ones(values.shape, bool)
    if backend == "shader_nodes_eevee":  # a smaller sample
        measured[:] = False
        measured[p.head(N_EEVEE_RANDOM, N_EEVEE_STRESS)] = True
    ref = p.reference
    error = np.abs(values - ref)
    problems = []
    bad_values = measured & ~(np.isfinite(values) & (values >= 0))
    if bad_values.any():
        problems.append(f"{bad_values.sum()} values NaN, infinite or negative, e.g. "
                        f"{values[bad_values][:5]} where numpy gives {ref[bad_values][:5]}")
    # Where float32 does not resolve f, any value between 0 and twice f (and the bar) is float32's.
    loose = p.unresolved & (values <= 2.0 * np.abs(ref) + p.tolerance)
    over = measured & ~loose & ~(error <= p.tolerance)
    for part, rows in (("random", slice(0, p.n_random)), ("stress", slice(p.n_random, None))):
        bad = np.argwhere(over[rows])
        if len(bad):
            i, c = bad[np.argmax((error[rows] / p.tolerance[rows])[over[rows]])]
            case = i + rows.start
            problems.append(
                f"{len(bad)} {part} values outside the tolerance; worst: case {case} channel {c}: "
                f"{values[case, c]!r} vs numpy {ref[case, c]!r} (tolerance {p.tolerance[case, c]:.3g}); "
                f"wi {p.cases.wi[case]}, wo {p.cases.wo[case]}, "
                f"inputs { {k: float(v[case]) for k, v in p.cases.inputs.items()} }")
    bpy_harness.MEASURED[(backend, subject)] = _worst(values, ref, p, measured)
    assert not problems, "\n".join(problems)


def _worst(values, ref, p: Prepared, measured) -> dict[str, float]:
    """What the summary prints: worst relative error above 1e-6 and absolute error below it
    (random cases), worst relative error above 1e-6 and error / tolerance (stress cases)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(np.abs(ref) > ABS_TOL, np.abs(values - ref) / np.abs(ref), 0.0)
        absolute = np.where(np.abs(ref) > ABS_TOL, 0.0, np.abs(values - ref))
        ratio = np.abs(values - ref) / p.tolerance
    random, stress = slice(0, p.n_random), slice(p.n_random, None)

    def peak(a, rows):
        a = np.where(measured[rows], a[rows], 0.0)
        return float(np.nanmax(a)) if a.size else 0.0

    return {"cases": int(measured[:, 0].sum()), "random_rel": peak(rel, random),
            "random_abs": peak(absolute, random), "stress_rel": peak(rel, stress),
            "stress_ratio": peak(ratio, stress)}


def test_stress_cases_cover_the_foundation_list(prepared) -> None:
    """The stress set holds what the foundation issue lists, in float32."""
    p = prepared["lafortune"]
    stress = take(p.cases, np.arange(p.n_random, len(p.cases)))
    wi, wo = stress.wi.astype(np.float64), stress.wo.astype(np.float64)
    theta = np.degrees(np.arccos(np.clip(np.concatenate([wi[:, 2], wo[:, 2]]), -1, 1)))
    assert np.any(np.isclose(theta, 89.999, atol=1e-4))
    assert np.any(np.all(wi == wo, axis=1))
    assert np.any(np.all(wo == wi * [-1, -1, 1], axis=1) & (wi[:, 2] < 1))
    assert np.any(wi[:, 2] < 0) and np.any(wo[:, 2] < 0)
    assert stress.inputs["l0_n"].max() == 1e6 and stress.inputs["l0_cz"].min() == -1.0
    ct = prepared["cook_torrance_ggx"].cases.inputs
    assert ct["l0_alpha_x"].min() == np.float32(1e-4)
    assert ct["l0_f0"].min() == 0.0 and ct["l0_f0"].max() == 1.0
    assert math.isclose(prepared["linear_stack"].cases.inputs["l0_scale0"][N_RANDOM:].min(), 0.0)
