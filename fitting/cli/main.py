"""``python -m fitting``: list lobes, evaluate a BRDF, check its albedo (docs/cli.md).

Bad input (a missing file, an invalid field, a malformed array) ends with exit code 2 and one
line ``error: ...`` on stderr that names the file and the field; tracebacks are for bugs only.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .. import albedo, lobes, stackfile
from ..coords import MERL_POSITIONS
from ..files import write_atomic
from ..sources import source_albedo
from ..sources.base import Source, SourceError
from ..sources.open import KINDS as SOURCE_KINDS
from ..sources.open import PRESET_PREFIX, open_source
from ..sources.stack_source import StackSource
from ..stack import StackError
from ..stackfile import StackFileError
from . import codegen, fit, gallery, native, simulate, views
from .common import CliError, merl_positions_option, output_file

#: A direction pair in an --dirs file is refused when a vector's length is further from 1.
UNIT_TOLERANCE = 1e-3


# -- sources ----------------------------------------------------------------------------------


def _values(source: Source, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    """f as the CLI prints it: 0 below the horizon (the convention of every stack), NaN only where
    a measured or tabulated source has no data."""
    if isinstance(source, StackSource):
        return source.stack.eval(wi, wo)
    values = source.eval(wi, wo)
    below = (wi[..., 2] <= 0.0) | (wo[..., 2] <= 0.0)
    values[below] = 0.0
    return values


def _channel_labels(source: Source) -> list[str]:
    if isinstance(source, StackSource) and not source.stack.channel_names:
        return [f"channel {c}" for c in range(source.channels)]
    return list(source.channel_names)


# -- lobes ------------------------------------------------------------------------------------


def _isotropy(lt: lobes.LobeType) -> str:
    """'always', or 'depends' when moving any one parameter to an end of its range breaks it."""
    defaults = lt.defaults()
    probes = [{**defaults, p.name: end} for p in lt.params for end in (p.lo, p.hi)]
    return "always" if all(lt.isotropic_when(q) for q in [defaults, *probes]) else "depends"


def _lobe_record(lt: lobes.LobeType) -> dict:
    return {
        "id": lt.id,
        "title": lt.title,
        "params": [{"name": p.name, "default": p.default, "min": p.lo, "max": p.hi, "meaning": p.doc}
                   for p in lt.params],
        "options": {name: {"values": list(values), "default": values[0]} for name, values in lt.options.items()},
        "isotropic": _isotropy(lt),
        "reciprocal": lt.reciprocal,
        "mirror_symmetric": lt.mirror_symmetric,
        "energy": lt.energy,
        "albedo_bound": lt.albedo_bound,
        "reference": lt.reference,
    }


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def _num(x: float) -> str:
    return f"{x:g}"


def _isotropy_text(lt: lobes.LobeType) -> str:
    if _isotropy(lt) == "always":
        return "always"
    return "depends on the parameters (" + ("yes" if lt.isotropic_when(lt.defaults()) else "no") + " at the defaults)"


def _options_text(lt: lobes.LobeType) -> list[str]:
    return [f"{name} = {' | '.join(values)} (default {values[0]})" for name, values in lt.options.items()]


def lobes_text() -> str:
    out = []
    for lt in lobes.LOBES.values():
        out.append(f"{lt.id}: {lt.title}")
        if lt.params:
            width = max(len(p.name) for p in lt.params)
            for p in lt.params:
                out.append(f"  {p.name:<{width}}  default {_num(p.default):<6}  "
                           f"range {'[' + _num(p.lo) + ', ' + _num(p.hi) + ']':<16}  {p.doc}")
        else:
            out.append("  no parameters")
        out += [f"  option {text}" for text in _options_text(lt)]
        out.append(f"  isotropic: {_isotropy_text(lt)}; reciprocal: {_yes(lt.reciprocal)}; "
                   f"mirror symmetric: {_yes(lt.mirror_symmetric)}")
        out.append(f"  energy: {lt.energy}")
        out.append(f"  reference: {lt.reference}")
        out.append("")
    return "\n".join(out)


def lobes_markdown() -> str:
    """The lobe reference of docs/stack-format.md, generated so it cannot drift from the registry."""
    out = []
    for lt in lobes.LOBES.values():
        out += [f"### `{lt.id}`: {lt.title}", ""]
        if lt.params:
            out += ["| parameter | default | range | meaning |", "|---|---|---|---|"]
            out += [f"| `{p.name}` | {_num(p.default)} | [{_num(p.lo)}, {_num(p.hi)}] | {p.doc.replace('|', '/')} |"
                    for p in lt.params]
        else:
            out.append('No parameters: `"params": {}` (or leave `params` out).')
        out.append("")
        out += [f"- Option `{name}`: " + ", ".join(f"`{v}`" for v in values) + f" (default `{values[0]}`)."
                for name, values in lt.options.items()]
        out.append(f"- Isotropic: {_isotropy_text(lt)}. Reciprocal: {_yes(lt.reciprocal)}. "
                   f"Mirror symmetric: {_yes(lt.mirror_symmetric)}.")
        out.append(f"- Energy: {lt.energy}")
        out.append(f"- Reference: {lt.reference}")
        out.append("")
    return "\n".join(out)


def _cmd_lobes(args: argparse.Namespace) -> None:
    if args.json:
        print(json.dumps({"lobes": [_lobe_record(lt) for lt in lobes.LOBES.values()]}, indent=2))
    elif args.markdown:
        print(lobes_markdown(), end="")
    else:
        print(lobes_text(), end="")


# -- eval -------------------------------------------------------------------------------------


def _angles(text: str) -> tuple[float, float]:
    """'THETA,PHI' in degrees; theta in [0, 180] (beyond 90 is below the horizon, where f = 0)."""
    parts = text.split(",")
    try:
        theta, phi = (float(s) for s in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected THETA,PHI in degrees (two numbers), got {text!r}") from None
    if not (math.isfinite(theta) and math.isfinite(phi)):
        raise argparse.ArgumentTypeError(f"angles must be finite, got {text!r}")
    if not 0.0 <= theta <= 180.0:
        raise argparse.ArgumentTypeError(f"theta must be in [0, 180] degrees, got {theta:g}")
    return theta, phi


def read_directions(path: str) -> np.ndarray:
    """An N x 6 array of unit direction pairs (wi.xyz, wo.xyz) from a .npy file, as float64."""
    try:
        with open(path, "rb") as f:
            array = np.lib.format.read_array(f, allow_pickle=False)
    except (ValueError, EOFError) as e:
        raise CliError(f"{path}: not a readable .npy array ({e})") from None
    if array.dtype.kind != "f":
        raise CliError(f"{path}: expected a float array, got dtype {array.dtype}")
    if array.ndim != 2 or array.shape[1] != 6:
        raise CliError(f"{path}: expected shape (N, 6) (wi.xyz, wo.xyz per row), got {array.shape}")
    array = array.astype(np.float64)
    rows = np.flatnonzero(~np.isfinite(array).all(axis=1))
    if rows.size:
        raise CliError(f"{path}: row {rows[0]} is not finite (NaN or infinity){_more(rows)}")
    for name, vectors in (("wi", array[:, :3]), ("wo", array[:, 3:])):
        length = np.linalg.norm(vectors, axis=1)
        rows = np.flatnonzero(np.abs(length - 1.0) > UNIT_TOLERANCE)
        if rows.size:
            raise CliError(f"{path}: row {rows[0]}: {name} has length {length[rows[0]]:.6g}, not 1 "
                           f"(tolerance {UNIT_TOLERANCE:g}){_more(rows)}")
    return array


def _more(rows: np.ndarray) -> str:
    return f" (and {rows.size - 1} more rows)" if rows.size > 1 else ""


def _cmd_eval(args: argparse.Namespace) -> None:
    pair = args.wi is not None or args.wo is not None
    table = args.dirs is not None or args.out is not None
    if pair == table:
        raise CliError("give either --wi and --wo, or --dirs and --out")
    if pair and (args.wi is None or args.wo is None):
        raise CliError("--wi and --wo go together")
    if table and (args.dirs is None or args.out is None):
        raise CliError("--dirs and --out go together")
    source = _open(args)
    if pair:
        values = _values(source, albedo.direction(*args.wi), albedo.direction(*args.wo))
        labels = _channel_labels(source)
        width = max(map(len, labels))
        for label, value in zip(labels, values):
            print(f"{label:<{width}}  {float(value)!r}")
        return
    dirs = read_directions(args.dirs)
    values = np.ascontiguousarray(_values(source, dirs[:, :3], dirs[:, 3:]), dtype=np.float64)
    write_atomic(args.out, lambda f: np.save(f, values, allow_pickle=False))
    missing = int(np.isnan(values).any(axis=1).sum())
    note = f" ({missing} rows without data: NaN)" if missing else ""
    print(f"wrote {args.out}: {values.shape[0]} x {values.shape[1]} float64{note}")


# -- albedo -----------------------------------------------------------------------------------


def _cmd_albedo(args: argparse.Namespace) -> None:
    if args.normalize != (args.output is not None):
        raise CliError("--normalize and -o/--output go together")
    source = _open(args)
    if not isinstance(source, StackSource):
        if args.normalize:
            kind = SOURCE_KINDS.get(Path(args.source).suffix.lower(), "data")
            raise CliError(f"{args.source}: --normalize rescales a stack's lobes; this source is a {kind}, "
                           f"not a stack")
        return _measured_albedo(source)
    stack = source.stack
    result = albedo.max_albedo(stack)
    labels = _channel_labels(source)
    width = max(map(len, labels + ["channel"]))
    print(f"{'channel':<{width}}  max albedo  theta (deg)  phi (deg)")
    for label, value, theta, phi in zip(labels, result.values, result.theta_deg, result.phi_deg):
        print(f"{label:<{width}}  {value:10.4f}  {theta:11.2f}  {phi:9.2f}")
    conserved = albedo.conserves_energy(stack, result=result)
    print(f"energy conserved: {'yes' if conserved else 'no'} (maximum albedo {result.overall:.4f}, "
          f"limit 1 within {albedo.ENERGY_TOLERANCE:g})")
    if args.normalize:
        scaled = albedo.normalized(stack, result=result)
        stackfile.save(scaled, args.output)
        change = "unchanged: already at most 1" if scaled is stack else "scales reduced so max albedo <= 1"
        print(f"wrote {args.output} ({change})")


def _measured_albedo(source: Source) -> None:
    result = source_albedo.max_albedo(source)
    labels = _channel_labels(source)
    width = max(map(len, labels + ["channel"]))
    print(f"{'channel':<{width}}  max albedo  theta (deg)  phi (deg)  coverage")
    for label, value, theta, phi, cover in zip(labels, result.values, result.theta_deg, result.phi_deg,
                                               result.coverage):
        print(f"{label:<{width}}  {value:10.4f}  {theta:11.2f}  {phi:9.2f}  {cover:8.4f}")
    partial = min(result.coverage, default=1.0) < 1.0
    where = " over the part of the hemisphere with data" if partial else ""
    conserved = result.overall <= 1.0 + source_albedo.ENERGY_TOLERANCE
    print(f"energy conserved: {'yes' if conserved else 'no'} (maximum albedo {result.overall:.4f}{where}, "
          f"limit 1 within {source_albedo.ENERGY_TOLERANCE:g})")


# -- info -------------------------------------------------------------------------------------


def _info_lines(facts: dict, indent: str = "") -> list[str]:
    out = []
    for key, value in facts.items():
        if isinstance(value, dict) and key != "reference":
            out.append(f"{indent}{key}:")
            out += _info_lines(value, indent + "  ")
        elif isinstance(value, bool):
            out.append(f"{indent}{key}: {'yes' if value else 'no'}")
        elif isinstance(value, list) and all(isinstance(v, str) for v in value):
            out.append(f"{indent}{key}: {', '.join(value)}")
        elif isinstance(value, (dict, list)):
            out.append(f"{indent}{key}: {json.dumps(value, allow_nan=False)}")
        else:
            out.append(f"{indent}{key}: {value}")
    return out


def _cmd_info(args: argparse.Namespace) -> None:
    facts = _open(args).describe()
    if args.json:
        print(json.dumps(facts, indent=2, allow_nan=False))
    else:
        print("\n".join(_info_lines(facts)))


# -- convert ----------------------------------------------------------------------------------

#: Output suffix -> what convert writes.
CONVERT_TO = {".binary": "MERL table", ".npz": "tabulated BRDF"}


def _cmd_convert(args: argparse.Namespace) -> None:
    from ..sources import merl, tabulated

    kind = Path(args.output).suffix.lower()
    if kind not in CONVERT_TO:
        known = ", ".join(f"*{s} ({what})" for s, what in CONVERT_TO.items())
        raise CliError(f"{args.output}: unknown kind of output (known: {known})")
    if args.resolution is not None and kind != ".npz":
        raise CliError("--resolution applies to *.npz output only")
    if args.output_positions is not None and kind != ".binary":
        raise CliError("--output-positions applies to *.binary output only")
    source = _open(args)
    if kind == ".binary":
        positions = args.output_positions or merl.DOCUMENTED_POSITIONS
        merl.save(source, args.output, positions)
        written = merl.load(args.output, positions=positions)
        note = "; anisotropic source sampled at phi_h = 0" if not source.isotropic else ""
        print(f"wrote {args.output}: MERL table, {int(written.valid_entries.sum())} of {merl.ENTRIES} "
              f"entries valid, entries at the cells' {positions}{note}")
        return
    if isinstance(source, tabulated.TabulatedSource) and args.resolution is None:
        table = source
    else:
        table = tabulated.tabulate(source, args.resolution)
    tabulated.save(table, args.output)
    print(f"wrote {args.output}: {table.parameterization} table, {table.describe()['grid']}, "
          f"channels {', '.join(table.channel_names)}")


def _resolution(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if n < 2:
        raise argparse.ArgumentTypeError(f"must be at least 2, got {n}")
    return n


# -- entry point ------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line, like every other error of this CLI."""

    def error(self, message: str):
        self.exit(2, f"error: {message} (see {self.prog} --help)\n")


#: Modules that add their own subcommand: each has ``add_command(subparsers, source_help)``,
#: which registers a parser whose ``run`` default takes the parsed arguments.
COMMAND_MODULES = (simulate, fit, native, codegen, views, gallery)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m fitting", description="BRDF Workbench: lobes, sources and albedo.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    source_help = (f"a stack file (*.json), {PRESET_PREFIX}NAME ({', '.join(stackfile.preset_names())}), "
                   f"a MERL table (*.binary), a UTIA table (*.bin), a tabulated BRDF (*.npz) or "
                   f"gonioreflectometer measurements (*.csv)")

    p = commands.add_parser("lobes", help="list the lobe types and their parameters")
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="machine-readable output")
    fmt.add_argument("--markdown", action="store_true", help="the reference tables of docs/stack-format.md")
    p.set_defaults(run=_cmd_lobes)

    p = commands.add_parser("info", help="describe a source: kind, channels, grid, coverage, reference")
    p.add_argument("source", metavar="SOURCE", help=source_help)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    merl_options(p)
    p.set_defaults(run=_cmd_info)

    p = commands.add_parser("eval", help="evaluate f per channel (1/sr, without the cosine)")
    p.add_argument("source", metavar="SOURCE", help=source_help)
    p.add_argument("--wi", type=_angles, metavar="THETA,PHI", help="incident direction in degrees")
    p.add_argument("--wo", type=_angles, metavar="THETA,PHI", help="outgoing direction in degrees")
    p.add_argument("--dirs", metavar="IN.npy", help="N x 6 float array: wi.xyz, wo.xyz unit vectors per row")
    p.add_argument("--out", metavar="OUT.npy", type=output_file(".npy", "a .npy array"),
                   help="where to write the N x C float64 values")
    merl_options(p)
    p.set_defaults(run=_cmd_eval)

    p = commands.add_parser("albedo", help="maximum directional albedo per channel, and where")
    p.add_argument("source", metavar="SOURCE", help=source_help)
    p.add_argument("--normalize", action="store_true", help="write the stack scaled so max albedo <= 1")
    p.add_argument("-o", "--output", metavar="OUT.json", type=output_file(".json", "a stack file"),
                   help="where --normalize writes the stack")
    merl_options(p)
    p.set_defaults(run=_cmd_albedo)

    p = commands.add_parser("convert", help="write a source as a MERL table or a tabulated .npz file")
    p.add_argument("source", metavar="SOURCE", help=source_help)
    p.add_argument("-o", "--output", metavar="OUT.binary|OUT.npz", required=True,
                   help="the file to write; its suffix chooses the format")
    p.add_argument("--resolution", type=_resolution, metavar="N",
                   help="theta samples per direction when resampling into *.npz (default "
                        "46 for isotropic sources, 19 for anisotropic ones)")
    p.add_argument("--output-positions", choices=MERL_POSITIONS, metavar="corners|centres",
                   help="where the entries of a *.binary output sit in their cells (default corners, "
                        "the documented convention)")
    merl_options(p)
    p.set_defaults(run=_cmd_convert)

    for module in COMMAND_MODULES:
        module.add_command(commands, source_help)
    return parser


def merl_options(p: argparse.ArgumentParser) -> None:
    """``--interpolation`` and ``--merl-positions``: how a command reads a MERL table (refused
    for other sources when given; see :func:`_open`)."""
    p.add_argument("--interpolation", choices=("linear", "nearest"),
                   help="lookup of MERL tables: trilinear (default) or the reference reader's nearest entry")
    merl_positions_option(p)


def _open(args: argparse.Namespace) -> Source:
    """The command's SOURCE, read as its MERL options say."""
    return open_source(args.source, args.interpolation, args.merl_positions)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.run(args)
    except (CliError, SourceError, StackFileError, StackError) as e:
        return _fail(str(e))
    except BrokenPipeError:  # the reader went away (`| head`): stop quietly, as other tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as e:
        where = f"{e.filename}: " if e.filename else ""
        return _fail(f"{where}{e.strerror or e}")
    except KeyboardInterrupt:
        return 130
    return 0


def _fail(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2
