"""``vcnav generate``: random scenario files."""

from __future__ import annotations

import argparse
from typing import Any

from .._shared.errors import InputError
from .._shared.files import OutputFolder
from ..batch.generate import check_family, write_scenarios
from .options import _add, _add_generator_options, _generator_config, _generator_flag_error

__all__: list[str] = []

#: What ``--help`` ends with.
EXAMPLE = "vcnav generate --out scenarios --count 10 --seed 1 --crowd 4,8"


def _cmd_generate(args: argparse.Namespace) -> int:
    config = _generator_config(args)
    try:
        check_family(args.count, args.seed, args.first)  # before the folder is made
        out = OutputFolder(args.out, field="--out")
        out.claim("generate")  # never into another command's folder
        paths = write_scenarios(out, args.count, args.seed, config, first=args.first)
    except InputError as exc:
        raise _generator_flag_error(exc) from exc
    print(f"wrote {len(paths)} scenario(s) to {args.out}/ ({paths[0].name} ... {paths[-1].name})")
    return 0


def _add_generate_parser(sub: Any) -> None:
    p = _add(sub, "generate", "write random scenario files (seeded)", example=EXAMPLE)
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the YAML files")
    p.add_argument(
        "--count", type=int, default=1, metavar="N", help="scenarios (default %(default)s)"
    )
    p.add_argument(
        "--seed", type=int, default=0, metavar="S", help="family seed (default %(default)s)"
    )
    p.add_argument(
        "--first", type=int, default=0, metavar="I",
        help="first index: file I is episode I of vcnav montecarlo --seed S",
    )  # fmt: skip
    _add_generator_options(p)
    p.set_defaults(func=_cmd_generate)
