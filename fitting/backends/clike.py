"""Emit expression graphs as C-like source (OSL and GLSL share everything but a few spellings).

A node used more than once, or whose inline text would be long, becomes a named local;
everything else is written inline, so the output reads like the formula it came from.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .. import lobes
from ..evaluate import param_vars
from ..expr import TABLES, Expr, direction_vars, topological, var
from ..stack import Stack
from ..stack_graph import stack_graph
from .variants import lobe_variants, variant_name

_INFIX = {"add": "+", "sub": "-", "mul": "*", "div": "/", "gt": ">", "land": "&&"}
_CALLS = {"sqrt": "sqrt", "exp": "exp", "log": "log", "sin": "sin", "cos": "cos", "floor": "floor",
          "pow": "pow", "max": "max", "min": "min"}
_MAX_INLINE = 72


@dataclass(frozen=True)
class Dialect:
    name: str
    float_type: str
    bool_type: str
    vec3_type: str
    #: Qualifier of an output parameter ("output" in OSL, "out" in GLSL).
    out: str
    #: How a direction component reads: (vector, axis index 0..2) -> "wi[0]" or "wi.x".
    component: Callable[[str, int], str]
    #: A table's definition: (name, entries) -> source defining ``texel_<name>(i, j, ...)``.
    table: Callable[[str, np.ndarray], str]

    def variable(self, name: str) -> str:
        """An input variable in a function body: direction components of the ``wi`` and ``wo``
        arguments, everything else (parameters) by its own name."""
        prefix, _, axis = name.rpartition("_")
        if prefix in ("wi", "wo") and axis in ("x", "y", "z"):
            return self.component(prefix, "xyz".index(axis))
        return name


def literal(value: float) -> str:
    """A float literal both languages read as float: always with a '.' or an exponent."""
    text = repr(float(value))
    if "e" in text or "." in text:
        return text
    return text + ".0"


def emit_body(outputs: Sequence[Expr], dialect: Dialect, indent: str = "    ") -> tuple[list[str], list[str]]:
    """Statements defining locals, and one expression per output that uses them."""
    order = topological(outputs)
    uses = Counter(id(a) for n in order for a in n.args)
    for o in outputs:
        uses[id(o)] += 1
    text: dict[int, str] = {}
    lines: list[str] = []
    count = 0
    for node in order:
        if node.op == "const":
            text[id(node)] = literal(node.value)
            continue
        if node.op == "bconst":
            text[id(node)] = "true" if node.value else "false"
            continue
        if node.op == "var":
            text[id(node)] = dialect.variable(node.value)
            continue
        code = _expression(node, text)
        if uses[id(node)] > 1 or len(code) > _MAX_INLINE:
            kind = dialect.bool_type if node.is_bool else dialect.float_type
            name = f"t{count}"
            count += 1
            lines.append(f"{indent}{kind} {name} = {_strip(code)};")
            code = name
        text[id(node)] = code
    return lines, [_strip(text[id(o)]) for o in outputs]


def _strip(code: str) -> str:
    """Drop one pair of outer parentheses where they enclose the whole expression."""
    if code.startswith("(") and code.endswith(")"):
        depth = 0
        for i, ch in enumerate(code):
            depth += ch == "("
            depth -= ch == ")"
            if depth == 0 and i < len(code) - 1:
                return code
        return code[1:-1]
    return code


def _expression(node: Expr, text: dict[int, str]) -> str:
    args = [text[id(a)] for a in node.args]
    op = node.op
    if op in _INFIX:
        return f"({args[0]} {_INFIX[op]} {args[1]})"
    if op == "neg":
        return f"(-{args[0]})"
    if op == "select":
        return f"({args[0]} ? {_strip(args[1])} : {_strip(args[2])})"
    if op == "texel":
        return f"texel_{node.value}({', '.join(_strip(a) for a in args)})"
    return f"{_CALLS[op]}({', '.join(_strip(a) for a in args)})"


def tables_used(outputs: Sequence[Expr]) -> list[str]:
    """Names of the tables ``outputs`` read, sorted."""
    return sorted({n.value for n in topological(outputs) if n.op == "texel"})


def table_definitions(dialect: Dialect, names: Sequence[str]) -> str:
    """Each table's definition, inside an include guard, so that a library and a stack
    function that both carry one can be pasted together."""
    parts = []
    for name in names:
        guard = f"BRDF_TABLE_{name.upper()}"
        parts.append(f"#ifndef {guard}\n#define {guard}\n{dialect.table(name, TABLES[name])}\n#endif")
    return "\n\n".join(parts)


def table_index(data: np.ndarray, cast: Callable[[str], str]) -> str:
    """The flat index of entry (i, j, k) of ``data`` (x first) in C-like source."""
    sizes = data.shape[::-1]
    terms, stride = [], 1
    for axis, size in zip("ijk", sizes):
        terms.append(cast(axis) if stride == 1 else f"{cast(axis)} * {stride}")
        stride *= size
    return " + ".join(terms)


def table_entries(data: np.ndarray) -> str:
    """The entries, row by row (x fastest), as float literals, 8 to a line."""
    flat = [literal(v) for v in np.asarray(data, np.float64).ravel()]
    return ",\n        ".join(", ".join(flat[k:k + 8]) for k in range(0, len(flat), 8))


def function(dialect: Dialect, signature: str, outputs: Sequence[Expr], returns: str) -> str:
    """A function whose body computes ``outputs`` and returns ``returns.format(*outputs)``."""
    lines, results = emit_body(outputs, dialect)
    return "\n".join([signature + " {", *lines, f"    return {returns.format(*results)};", "}"])


def lobe_functions(dialect: Dialect, type_id: str, options: tuple[tuple[str, str], ...]) -> str:
    """``brdf_``, ``sample_`` and ``pdf_`` functions of one lobe variant, parameters as arguments."""
    lt = lobes.get(type_id)
    opt = dict(options)
    name = variant_name(type_id, options)
    p = param_vars(lt)
    wi, wo = direction_vars("wi"), direction_vars("wo")
    f, v3 = dialect.float_type, dialect.vec3_type
    params = "".join(f", {f} {n}" for n in lt.param_names)
    variant = f" ({', '.join(f'{k}={v}' for k, v in options)})" if options else ""
    return "\n\n".join([
        f"// {lt.title}{variant}: {lt.reference}",
        function(dialect, f"{f} brdf_{name}({v3} wi, {v3} wo{params})", [lt.value(wi, wo, p, opt)], "{0}"),
        function(dialect, f"{v3} sample_{name}({v3} wi, {f} u1, {f} u2{params})",
                 list(lt.sample_dir(wi, var("u1"), var("u2"), p, opt)), v3 + "({0}, {1}, {2})"),
        function(dialect, f"{f} pdf_{name}({v3} wi, {v3} wo{params})", [lt.pdf_value(wi, wo, p, opt)], "{0}"),
    ])


def library(dialect: Dialect, preamble: str) -> str:
    """Every lobe variant's functions after ``preamble`` and the tables they read."""
    functions = [lobe_functions(dialect, type_id, options) for type_id, options in lobe_variants()]
    names = library_tables()
    parts = [preamble.rstrip("\n")] + ([table_definitions(dialect, names)] if names else []) + functions
    return "\n\n".join(parts) + "\n"


def library_tables() -> list[str]:
    """Names of the tables any lobe variant reads, sorted: those a library carries."""
    return sorted({name for type_id, options in lobe_variants() for name in _variant_tables(type_id, options)})


def _variant_tables(type_id: str, options: tuple[tuple[str, str], ...]) -> list[str]:
    lt = lobes.get(type_id)
    p = param_vars(lt)
    wi, wo = direction_vars("wi"), direction_vars("wo")
    return tables_used([lt.value(wi, wo, p, dict(options)), lt.pdf_value(wi, wo, p, dict(options))])


def stack_function(dialect: Dialect, stack: Stack, name: str, binding: str = "constants") -> str:
    """``void brdf_stack_<name>(wi, wo, [inputs,] out float f[C])``. With the ``constants``
    binding every parameter is folded in: only the stack's own lobes appear, and zero scales and
    unused channels cost nothing. With ``variables`` every parameter and scale is an argument
    (named as in :mod:`fitting.stack_graph`), in the order of ``stack_graph(...).inputs``."""
    graph = stack_graph(stack, binding)
    lines, results = emit_body(list(graph.channels), dialect)
    f, v3 = dialect.float_type, dialect.vec3_type
    args = "".join(f", {f} {n}" for n in graph.inputs)
    signature = f"void brdf_stack_{name}({v3} wi, {v3} wo{args}, {dialect.out} {f} f[{stack.channels}])"
    body = lines + [f"    f[{c}] = {r};" for c, r in enumerate(results)]
    names = tables_used(list(graph.channels))
    tables = [table_definitions(dialect, names)] if names else []
    return "\n\n".join([*tables, "\n".join([signature + " {", *body, "}"])])
