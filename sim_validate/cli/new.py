"""`sim-validate new KIND`: write a new model of a known kind from its parameters.

Each kind is a sub-command of its own whose parameters are real options, so
`new four-bar --l1=0.5 ...` parses like every other option of the suite (strictly, see
`sim_validate.cli.arguments`) and `new four-bar --help` lists that kind's parameters, each with
the link it is and its unit; `new --help` lists them for every kind.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mjcf.kinds import KINDS, kind_record
from sim_validate.cli.arguments import finite_float, integer
from sim_validate.errors import UsageError

# Prefix of the argparse destinations holding a kind's parameters.
_PREFIX = "parameter:"


def parameter_help(kind: str) -> dict[str, str]:
    """Parameter name -> one line saying which link it is, with its unit, for `kind`
    (both from the kind's record, mjcf.kinds)."""
    return {n: f"{p.description} [{p.unit}]" for n, p in KINDS[kind].parameters.items()}


def _new_epilog() -> str:
    lines = ["parameters by kind (SI units; --NAME VALUE or --NAME=VALUE):"]
    for kind, record in KINDS.items():
        lines.append(f"  {kind}: {record.description}")
        lines += [f"    --{n:<8} {h}" for n, h in parameter_help(kind).items()]
    lines += [
        "",
        "examples:",
        "  sim-validate new cylinder-crank --l1 0.5 --l2 0.3 --e 0.05 -o my_crank.xml",
        "  sim-validate new four-bar --l1=0.5 --l2=0.2 --l3=0.6 --l4=0.4 --branch -1 -o fb.xml",
        "  sim-validate new four-bar --help      # one kind's parameters",
    ]
    return "\n".join(lines)


def add_new_parser(sub: Any) -> None:
    """`new KIND --PARAM VALUE ... -o FILE`: one sub-command per kind, its parameters real
    options (so `--l1=0.5` works and `new KIND --help` lists them)."""
    new = sub.add_parser(
        "new", help="write a new model of a known kind from its parameters", epilog=_new_epilog()
    )
    kinds = new.add_subparsers(dest="kind", metavar="KIND", parser_class=type(new))
    for kind, record in KINDS.items():
        p = kinds.add_parser(kind, help=record.description, description=record.description)
        group = p.add_argument_group(f"parameters of the {kind}")
        for name, text in parameter_help(kind).items():
            unit = KINDS[kind].units[name]
            group.add_argument(
                f"--{name}", dest=f"{_PREFIX}{name}", type=finite_float, metavar=unit.upper(),
                help=text,
            )  # fmt: skip
        p.add_argument(
            "-o", "--output", type=Path, required=True, metavar="FILE",
            help="the model file to write (refuses to overwrite without --force)",
        )  # fmt: skip
        default = record.default_branch
        series = isinstance(default, tuple)  # chains in series take a pair of branches
        first = default[0] if series else default
        p.add_argument(
            "--branch", type=integer, default=None, metavar="+1|-1",
            help=f"assembly branch (default {first:+d})"
            + ("; of the first chain, --branch2 the second's" if series else ""),
        )  # fmt: skip
        p.add_argument(
            "--branch2", type=integer, default=None, metavar="+1|-1",
            help=f"branch of the second chain (default {default[1]:+d})"
            if series else argparse.SUPPRESS,
        )  # fmt: skip
        p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")


def command(args: argparse.Namespace) -> int:
    """Write the model `args` describe; exit 0, or UsageError / ParameterError (exit 2)."""
    from mjcf.build.builder import new_model

    params = {
        k[len(_PREFIX) :]: v
        for k, v in vars(args).items()
        if k.startswith(_PREFIX) and v is not None
    }
    default = kind_record(args.kind).default_branch
    branch: object = default
    if isinstance(default, tuple):  # chains in series: --branch and --branch2
        branch = (
            default[0] if args.branch is None else args.branch,
            default[1] if args.branch2 is None else args.branch2,
        )
    elif args.branch2 is not None:
        raise UsageError(
            f"--branch2 is for chains in series only ({args.kind} has one branch: --branch)"
        )
    elif args.branch is not None:
        branch = args.branch
    out: Path = args.output
    if out.is_dir():
        raise UsageError(f"'{out}' is a directory; give -o the model FILE to write in it")
    if out.exists() and not args.force:
        raise UsageError(f"'{out}' exists; choose another -o FILE or pass --force to overwrite it")
    from mjcf.io.atomic import check_output_dir, check_target

    # Before building: a missing directory, or a name that is not a regular file (a
    # device, a FIFO, a symlink, /proc), is a one-line error and nothing is touched.
    check_output_dir(out.parent)
    check_target(out)
    built = new_model(args.kind, params, branch=branch)
    _check_would_accept(built, args.kind, params, out)
    built.write(out)
    print(
        f"wrote {out}; check it with: sim-validate check {out}\n"
        f"view it with: python -m mujoco.viewer --mjcf {out}"
    )
    return 0


def _check_would_accept(built: Any, kind: str, params: dict[str, float], out: Path) -> None:
    """UsageError, nothing written, for a model `sim-validate check` would refuse: its
    pre-checks (assembly, mobility, roles, stroke) run on the built model in memory."""
    from analytic.errors import SimValidateError
    from sim_validate.harness.found import subjects_of_spec
    from sim_validate.harness.scenario import Scenario

    try:
        found = subjects_of_spec(
            built.spec, where=str(out), name=kind, scenario=Scenario(), drawing=False
        )
        if found.refused:  # a chain of several inputs: every one must be judged
            chain, why = next(iter(found.refused.items()))
            raise SimValidateError(f"its chain {chain!r}: {why}")
    except SimValidateError as exc:
        given = " ".join(f"--{k} {v:g}" for k, v in params.items())
        raise UsageError(
            f"'{out}' not written: sim-validate check would refuse this {kind} ({exc}); "
            f"change its parameters ({given}; see 'sim-validate new {kind} --help')"
        ) from exc
