"""``vcnav demo``: the paper's crowd figures with every planner."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from .._shared.files import OutputFolder
from ..batch.demo import run_demo
from .options import _add, _progress, _quiet

__all__: list[str] = []

#: What ``--help`` ends with.
EXAMPLE = "vcnav demo --out vcnav-demo"


def _cmd_demo(args: argparse.Namespace) -> int:

    folder = OutputFolder(args.out, field="--out")
    folder.claim("demo")  # before any flight: never into another command's folder
    run_demo(
        folder.root,
        perception=args.perception,
        progress=_progress(args),
    )
    return 0


def _add_demo_parser(sub: Any, perception_names: Sequence[str]) -> None:
    p = _add(
        sub,
        "demo",
        "the built-in crowd scenarios with all planners; prints a comparison table",
        example=EXAMPLE,
    )
    p.add_argument(
        "--out", default="vcnav-demo", metavar="DIR", help="output directory (default %(default)s)"
    )
    p.add_argument(
        "--perception", choices=perception_names, default=None, help="default: each scenario's"
    )
    _quiet(p)
    p.set_defaults(func=_cmd_demo)
