"""``vcnav montecarlo``: planners on many random scenarios."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

from .._shared.errors import InputError
from .._shared.files import OutputFolder
from .._shared.limits import LIMITS, check_at_most, check_seed
from ..batch.montecarlo import parse_sweep, run_montecarlo
from ..registry import PAPER_PLANNERS
from ..registry import perceptions as backends
from .options import (
    _add,
    _add_executor_options,
    _add_generator_options,
    _executor,
    _generator_config,
    _generator_flag_error,
    _progress,
    _quiet,
)

__all__: list[str] = []

#: What ``--help`` ends with.
EXAMPLE = (
    "vcnav montecarlo --episodes 50 --planners vcone,wsg --perception rays "
    "--workers 2 --out vcnav-montecarlo"
)


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    # deferred: matplotlib: loaded only when the report is drawn
    from ..batch.montecarlo_report import format_paired, format_results, group_stats, paired_best

    planners = [p for p in args.planners.split(",") if p]
    perceptions = [p for p in args.perception.split(",") if p]
    sweeps = [parse_sweep(text) for text in args.sweep]
    if args.episodes is None or args.episodes < 1:
        raise InputError(f"must be >= 1, got {args.episodes}", field="--episodes")

    # counts, seed and generator first: a refusal touches nothing on disk
    check_at_most(args.episodes, LIMITS.episodes, what="episodes", field="--episodes")
    check_seed(args.seed, field="--seed")
    config = _generator_config(args)
    if config.sensor is not None:  # a sensor model acts on depth images only: say so
        blind = [p for p in perceptions if p in backends and backends[p].frames is False]
        if blind:
            print(f"vcnav: --sensor {config.sensor} acts on depth images; the "
                  f"{', '.join(blind)} runs fly without it", file=sys.stderr)  # fmt: skip
    executor = _executor(args)  # a cluster address that does not answer: refused here
    out = OutputFolder(args.out, field="--out")  # before any work
    out.claim("montecarlo", replace=args.overwrite, flag="--overwrite")
    t0 = time.perf_counter()
    try:
        lines = run_montecarlo(
            out, episodes=args.episodes, planners=planners, perceptions=perceptions,
            seed=args.seed, sweeps=sweeps, config=config, resume=args.resume,
            overwrite=args.overwrite, progress=_progress(args),
            **executor,
        )  # fmt: skip
    except InputError as exc:
        raise _generator_flag_error(exc) from exc
    stats = group_stats(lines)
    print(format_results(stats), end="")
    print()
    print(format_paired(paired_best(lines, stats)), end="")
    errors = sum(line.get("error") is not None for line in lines)
    print(
        f"{len(lines)} runs ({errors} raised) in {time.perf_counter() - t0:.1f} s; "
        f"wrote episodes.jsonl, report.md, stats.json and figures to {args.out}/"
    )
    return 0


def _add_montecarlo_parser(sub: Any, planner_names: Sequence[str], perception_names: Sequence[str]
                           ) -> None:  # fmt: skip
    p = _add(
        sub,
        "montecarlo",
        "planners on many random scenarios: rates with intervals, report",
        example=EXAMPLE,
    )
    p.add_argument(
        "--episodes", type=int, required=True, metavar="N",
        help="random scenarios, each flown by every planner (and sweep value)",
    )  # fmt: skip
    p.add_argument(
        "--planners", default=",".join(PAPER_PLANNERS),
        help=f"comma-separated, of {', '.join(planner_names)} (default: the paper's four)",
    )  # fmt: skip
    p.add_argument(
        "--perception", default="rays",
        help=f"comma-separated, of {', '.join(perception_names)}, for planners that scan "
        "(default rays)",
    )  # fmt: skip
    p.add_argument(
        "--seed", type=int, default=0, metavar="S", help="run seed (default %(default)s)"
    )
    p.add_argument(
        "--out", default="vcnav-montecarlo", metavar="DIR", help="default vcnav-montecarlo"
    )
    p.add_argument(
        "--sweep", action="append", default=[], metavar="PARAM=V1,V2",
        help="fly every episode at each value: clearance, cone_height, half_angles (5:10:15:20), "
        "boundaries, prediction (none,oracle,tracked), or a planner's parameter (wsg.margin, "
        "yab.bearing_deg); repeatable",
    )  # fmt: skip
    p.add_argument(
        "--overwrite", action="store_true", help="delete the run already in --out, then start"
    )
    _quiet(p)
    _add_executor_options(p, resume="continue the run in --out: fly only what is missing")
    _add_generator_options(p)
    p.set_defaults(func=_cmd_montecarlo)
