"""The ``vcnav`` command line: the dispatcher (one module per subcommand beside it).

Exit codes: 0 success, 2 bad input (one line on stderr naming the file and field, no
traceback), 1 an unexpected internal error.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from .._shared.errors import InputError
from .._shared.resources import builtin_names
from .._shared.version import __version__
from ..registry import perceptions, planners
from . import accuracy, bench, compare, demo, generate, listing, montecarlo, run, sequence, simulate
from .options import _Parser

__all__ = ["main"]


#: One example per subcommand, shown at the end of its ``--help`` (and of ``vcnav --help``).
EXAMPLES: dict[str, str] = {
    "simulate": simulate.EXAMPLE,
    "demo": demo.EXAMPLE,
    "compare": compare.EXAMPLE,
    "bench step": bench.EXAMPLES["bench step"],
    "bench sequence": bench.EXAMPLES["bench sequence"],
    "sequence": sequence.EXAMPLE,
    "run": run.EXAMPLE,
    "accuracy": accuracy.EXAMPLE,
    "generate": generate.EXAMPLE,
    "montecarlo": montecarlo.EXAMPLE,
    "bench scaling": bench.EXAMPLES["bench scaling"],
    "list": listing.EXAMPLE,
}


def _builtins_epilog() -> str:
    """The built-in scenarios and pipelines, and an example per subcommand."""
    examples = "\n".join(f"  {line}" for line in EXAMPLES.values())
    return (
        f"built-in scenarios: {', '.join(builtin_names('scenario'))}\n"
        f"built-in pipelines: {', '.join(builtin_names('pipeline'))}\n"
        "(vcnav list shows them with their descriptions, and the meshes, planners and "
        "perception backends)\n\n"
        f"examples:\n{examples}"
    )


def _build_parser() -> argparse.ArgumentParser:
    planner_names, perception_names = planners.names(), perceptions.names()
    parser = _Parser(
        prog="vcnav",
        description="3D vision-cone navigation among moving mesh obstacles "
        "(Ming & Huang, Drones 2021).",
        epilog=_builtins_epilog(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    simulate._add_simulate_parser(sub, planner_names, perception_names)
    demo._add_demo_parser(sub, perception_names)
    compare._add_compare_parser(sub, planner_names, perception_names)
    benches = bench._add_bench_parser(sub, perception_names)
    sequence._add_sequence_parser(sub)
    bench._add_bench_sequence_parser(benches)
    run._add_run_parser(sub)
    accuracy._add_accuracy_parser(sub)
    generate._add_generate_parser(sub)
    montecarlo._add_montecarlo_parser(sub, planner_names, perception_names)
    listing._add_list_parser(sub)
    return parser


def _version() -> str:
    return __version__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``vcnav``; returns the exit code."""
    logging.basicConfig(format="vcnav: %(message)s", level=logging.WARNING)
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except InputError as exc:
        print(f"vcnav: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vcnav: interrupted" + _kept(args), file=sys.stderr)
        return 130


def _kept(args: argparse.Namespace) -> str:
    """After Ctrl-C: where a command that resumes keeps what it finished, and how to go on."""
    out = getattr(args, "out", None)
    if not hasattr(args, "resume") or out is None:
        return ""
    return f"; what finished is kept in {out}: the same command with --resume continues"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
