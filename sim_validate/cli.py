"""The command line: parses, calls the Python API, prints, maps outcomes to exit codes.

Exit codes: 0 every verdict passed; 1 a verdict failed; 2 bad usage or bad input (one
line on stderr naming the problem and the fix, never a traceback); 130 / 143 interrupted
by SIGINT / SIGTERM (outputs of finished models stay intact).
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import NoReturn

from analytic.errors import SimValidateError
from mjcf.kinds import KINDS, kind_record
from sim_validate import __version__
from sim_validate.errors import UsageError
from sim_validate.outputs import OutputWriter
from sim_validate.scenario import Scenario

EXIT_PASSED, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

DEFAULT = Scenario()  # the defaults of every scenario option

RUN_EXAMPLE = """examples:
  sim-validate run                          # every bundled model, table, logs/
  sim-validate run cylinder-crank --json    # one bundled model, summary on stdout
  sim-validate run my_linkage.xml --out /tmp/out
"""
CHECK_EXAMPLE = """examples:
  sim-validate check my_crank.xml           # what is wrong with it, in words
  sim-validate new cylinder-crank --l1 0.5 --l2 0.3 --e 0.05 -o my_crank.xml
  sim-validate check my_crank.xml --out /tmp/out
"""
NEW_EXAMPLE = """parameters by kind (metres; alpha in radians):
  cylinder-crank  --l1 --l2 --e
  four-bar        --l1 --l2 --l3 --l4
  slider-crank    --l2 --l3 --e
  excavator       --l1 --l2 --e --out.l1 --out.l2 --out.l3 --out.l4 --alpha

examples:
  sim-validate new cylinder-crank --l1 0.5 --l2 0.3 --e 0.05 -o my_crank.xml
  sim-validate new four-bar --l1 0.5 --l2 0.2 --l3 0.6 --l4 0.4 --branch -1 -o fb.xml
"""


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad usage as one line and exit 2, the suite's convention."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def _scenario_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        type=Path,
        default=Path("logs"),
        metavar="DIR",
        help="output directory for summary.json, NAME.rrd, NAME.png (default: logs)",
    )
    p.add_argument("--json", action="store_true", help="print summary.json instead of the table")
    p.add_argument(
        "--duration",
        type=float,
        default=DEFAULT.duration,
        metavar="S",
        help=f"simulated time of the stroke scenario [s] (default: {DEFAULT.duration:g})",
    )
    p.add_argument(
        "--dt",
        type=float,
        default=DEFAULT.timestep,
        metavar="S",
        help="timestep [s]; the dynamics verdict repeats at dt/2 (default: the model's own "
        "<option timestep>)",
    )
    p.add_argument(
        "--target",
        type=float,
        default=None,
        metavar="X",
        help="input value the drive reaches at half time, within the actuator's "
        "stroke (default: the far stroke end less a margin)",
    )
    p.add_argument("--no-gravity", action="store_true", help="simulate without gravity")


SWEEP_EXAMPLE = """examples:
  sim-validate sweep cylinder-crank --n 1000 --seed 1     # 1000 random designs, both cores
  sim-validate sweep slider-crank --n 50 --seed 7 --json  # summary as JSON on stdout
"""
BENCH_EXAMPLE = """examples:
  sim-validate bench                                     # cylinder-crank, 5 repeats
  sim-validate bench --model four-bar --repeat 20 --json
"""


def _add_sweep_and_bench(sub: argparse._SubParsersAction[_Parser]) -> None:
    """The `sweep` and `bench` commands (sim_validate.sweep, sim_validate.bench)."""
    sweep = sub.add_parser(
        "sweep",
        help="validate N random designs of a chain kind (both cores)",
        epilog=SWEEP_EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sweep.add_argument("kind", metavar="KIND", help=f"the chain kind: {', '.join(KINDS)}")
    sweep.add_argument("--n", type=int, required=True, help="number of designs")
    sweep.add_argument("--seed", type=int, required=True, help="seed of the design draws")
    sweep.add_argument("--json", action="store_true", help="print the summary as JSON")
    sweep.add_argument(
        "--dt",
        type=float,
        default=DEFAULT.timestep,
        metavar="S",
        help="timestep [s] (default: the model's own, the builder's 1 ms)",
    )
    sweep.add_argument(
        "--duration", type=float, default=DEFAULT.duration, metavar="S", help="simulated time [s]"
    )
    sweep.add_argument(
        "--executor",
        choices=("processes", "threads"),
        default="processes",
        help="a pool of --jobs processes (default) or --jobs rollout threads in this one",
    )
    sweep.add_argument("--jobs", type=int, default=2, help="processes or threads (default 2)")
    bench = sub.add_parser(
        "bench",
        help="time the harness next to raw MuJoCo on one model",
        epilog=BENCH_EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    bench.add_argument(
        "--model", default=None, metavar="NAME", help="bundled model (default: the first)"
    )
    bench.add_argument("--repeat", type=int, default=5, metavar="R", help="repeats (default 5)")
    bench.add_argument("--json", action="store_true", help="print the figures as JSON")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="sim-validate",
        description="Prove that a MuJoCo model of a closed chain moves as its Jacobian says.",
        epilog=RUN_EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    run = sub.add_parser(
        "run",
        help="validate the bundled models or given model files",
        epilog=RUN_EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument(
        "models",
        nargs="*",
        metavar="NAME|PATH",
        help="bundled model names (cylinder-crank, four-bar, slider-crank, "
        "excavator) or model files; default: every bundled model",
    )
    _scenario_options(run)

    check = sub.add_parser(
        "check",
        help="check one model you are authoring, and say what is wrong",
        epilog=CHECK_EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    check.add_argument("model", metavar="PATH.xml", help="the model file to check")
    _scenario_options(check)

    new = sub.add_parser(
        "new",
        help="write a new model of a known kind from its parameters",
        epilog=NEW_EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    new.add_argument("kind", metavar="KIND", help=f"the chain kind: {', '.join(KINDS)}")
    new.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="FILE",
        help="the model file to write (refuses to overwrite without --force)",
    )
    new.add_argument(
        "--branch",
        type=int,
        default=None,
        metavar="+1|-1",
        help="assembly branch (default: the kind's; chains in series take a pair: "
        "--branch 1 --branch2 -1)",
    )
    new.add_argument(
        "--branch2",
        type=int,
        default=None,
        metavar="+1|-1",
        help="branch of the second chain of a series (default: the kind's, e.g. -1 for the "
        "excavator: the crossed bucket four-bar of the bundled one)",
    )
    new.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    _add_sweep_and_bench(sub)
    return parser


def _new_parameters(extra: Sequence[str]) -> dict[str, float]:
    """`--NAME VALUE` pairs after the known options of `new`, as floats."""
    params: dict[str, float] = {}
    it = iter(extra)
    for flag in it:
        if not flag.startswith("--") or len(flag) < 3:
            raise _usage(f"unexpected argument '{flag}': parameters are given as --NAME VALUE")
        key = flag[2:]
        if key in params:
            raise _usage(f"parameter --{key} given twice")
        value = next(it, None)
        if value is None:
            raise _usage(f"parameter --{key} has no value: give it as --{key} VALUE (metres)")
        try:
            params[key] = float(value)
        except ValueError:
            raise _usage(f"parameter --{key} must be a number, got '{value}'") from None
    return params


def _usage(message: str) -> SimValidateError:
    return UsageError(message)


def _scenario(args: argparse.Namespace) -> Scenario:
    return Scenario(
        duration=args.duration, timestep=args.dt, target=args.target, gravity=not args.no_gravity
    )


def _cmd_run(args: argparse.Namespace, targets: Sequence[str]) -> int:
    scenario = _scenario(args)
    writer = OutputWriter()  # forked before the harness imports MuJoCo: see outputs.py
    from sim_validate.runner import resolve, run_models
    from sim_validate.summary import summary_document, table, to_json_text

    reports = run_models(resolve(targets), scenario=scenario, out=args.out, writer=writer)
    if args.json:
        sys.stdout.write(to_json_text(summary_document(reports, scenario)))
    else:
        print(table(reports))
        for r in reports:
            if not r.passed:
                print(r.explain())
        print(
            f"outputs in {args.out}/ (summary.json, NAME.rrd, NAME.png); "
            f"open a recording with: rerun {args.out}/NAME.rrd"
        )
    return EXIT_PASSED if all(r.passed for r in reports) else EXIT_FAILED


def _cmd_check(args: argparse.Namespace) -> int:
    scenario = _scenario(args)
    writer = OutputWriter()  # forked before the harness imports MuJoCo: see outputs.py
    from sim_validate.runner import ModelRef, run_models
    from sim_validate.summary import summary_document, table, to_json_text
    from sim_validate.validate import model_name

    path = Path(args.model)
    refs = [ModelRef(model_name(path), path)]
    (report,) = run_models(refs, scenario=scenario, out=args.out, writer=writer)
    if args.json:
        sys.stdout.write(to_json_text(summary_document([report], scenario)))
        return EXIT_PASSED if report.passed else EXIT_FAILED
    print(table([report]))
    if report.passed:
        print(
            f"{path}: the model reproduces the {report.kind} it declares "
            "(geometry, kinematics and dynamics agree with the analytic chain)"
        )
        return EXIT_PASSED
    print(f"{path}: the model does NOT reproduce the {report.kind} it declares:")
    print(report.explain())
    return EXIT_FAILED


def _cmd_new(args: argparse.Namespace, extra: Sequence[str]) -> int:
    from mjcf.builder import new_model

    params = _new_parameters(extra)
    default = kind_record(args.kind).default_branch
    branch: object = default
    if isinstance(default, tuple):  # chains in series: --branch and --branch2
        branch = (
            default[0] if args.branch is None else args.branch,
            default[1] if args.branch2 is None else args.branch2,
        )
    elif args.branch2 is not None:
        raise _usage(
            f"--branch2 is for chains in series only ({args.kind} has one branch: --branch)"
        )
    elif args.branch is not None:
        branch = args.branch
    out: Path = args.output
    if out.is_dir():
        raise _usage(f"'{out}' is a directory; give -o the model FILE to write in it")
    if out.exists() and not args.force:
        raise _usage(f"'{out}' exists; choose another -o FILE or pass --force to overwrite it")
    from mjcf.atomic import check_output_dir

    check_output_dir(out.parent)  # before building: a missing directory is a one-line error
    new_model(args.kind, params, branch=branch, path=out)
    written = out
    print(
        f"wrote {written}; check it with: sim-validate check {written}\n"
        f"view it with: python -m mujoco.viewer --mjcf {written}"
    )
    return EXIT_PASSED


def _terminate(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(signum)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args, extra = parser.parse_known_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_PASSED
    if extra and args.command != "new":
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    # SIGTERM unwinds like Ctrl-C, so that temporary files are removed on the way out.
    signal.signal(signal.SIGTERM, _terminate)
    try:
        if args.command == "run":
            return _cmd_run(args, args.models)
        if args.command == "check":
            return _cmd_check(args)
        if args.command == "sweep":
            from sim_validate.sweep import command as sweep_command

            return sweep_command(args)
        if args.command == "bench":
            from sim_validate.bench import command as bench_command

            return bench_command(args)
        return _cmd_new(args, extra)
    except SimValidateError as exc:
        print(f"sim-validate: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt as exc:
        signum = exc.args[0] if exc.args else signal.SIGINT
        print("sim-validate: interrupted; outputs of finished models are intact", file=sys.stderr)
        return 128 + int(signum)


if __name__ == "__main__":
    sys.exit(main())
