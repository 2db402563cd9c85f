"""``vcnav compare``: planners side by side on scenarios."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from .._shared.errors import InputError
from .._shared.files import OutputFolder
from .._shared.resources import resolve_all
from ..batch.compare import check_unique_names, run_comparison
from ..output.report import format_table
from ..registry import PAPER_PLANNERS
from ..registry import planners as registered
from .options import (
    _add,
    _add_camera_options,
    _add_cone_options,
    _add_executor_options,
    _add_prediction_option,
    _executor,
    _json_flag,
    _print_json,
    _progress,
    _quiet,
    _scenario,
)

__all__: list[str] = []

#: What ``--help`` ends with.
EXAMPLE = (
    "vcnav compare fig10_crowd_a fig11_crowd_b --planners vcone,wsg "
    "--perception spheres --out vcnav-compare"
)


def _cmd_compare(args: argparse.Namespace) -> int:
    planners = [p for p in args.planners.split(",") if p]
    if not planners:
        raise InputError("needs at least one planner", field="--planners")
    for name in planners:
        registered.lookup(name, field="--planners")
    paths = [p for spec in args.scenarios for p in resolve_all("scenario", spec)]
    scenarios = [_scenario(p, args) for p in paths]
    check_unique_names(scenarios)
    folder = OutputFolder(args.out, field="--out")
    folder.claim("compare")  # before any flight: never into another command's folder
    out = folder.root
    summaries = run_comparison(
        scenarios, planners, out, perception=args.perception, run_plots=not args.no_run_plots,
        progress=_progress(args), title="vcnav compare", resume=args.resume, **_executor(args),
    )  # fmt: skip
    if args.json:
        _print_json({"summaries": summaries, "out": out})
        return 0
    print(format_table(summaries), end="")
    print(f"wrote comparison.md, comparison.csv and figures to {out}/")
    return 0


def _add_compare_parser(sub: Any, planner_names: Sequence[str], perception_names: Sequence[str]
                        ) -> None:  # fmt: skip
    p = _add(
        sub, "compare", "planners side by side on scenarios: table and figures", example=EXAMPLE
    )
    p.add_argument(
        "scenarios",
        nargs="+",
        help="scenario files, built-in names or quoted glob patterns ('crossing/*')",
    )
    p.add_argument(
        "--planners",
        default=",".join(PAPER_PLANNERS),
        help=f"comma-separated, of {', '.join(planner_names)} (default: the paper's four)",
    )
    p.add_argument(
        "--perception",
        choices=perception_names,
        help="for the vcone planners (default: the scenario's)",
    )
    _add_prediction_option(p)
    p.add_argument(
        "--out",
        default="vcnav-compare",
        metavar="DIR",
        help="output directory (default %(default)s)",
    )
    p.add_argument(
        "--no-run-plots", action="store_true", help="only the comparison figures, not each run's"
    )
    _json_flag(p, "every run's summary")
    _quiet(p)
    _add_cone_options(p)
    _add_camera_options(p)
    _add_executor_options(p, resume="keep the finished runs in --out whose inputs match")
    p.set_defaults(func=_cmd_compare)
