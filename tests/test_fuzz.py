"""Fuzzing the command line with mutated built-in scenarios (issue 11).

Each example takes one built-in scenario (``data/scenarios/*.yaml``), applies one mutation
of a class below, writes it as YAML and runs ``vcnav simulate`` in-process
(:func:`vcnav_perception.cli.main`) for at most a few steps. The contract (DESIGN.md):

* exit 0, or exit 2 with exactly one stderr line ``vcnav: error: FILE: FIELD: what``;
* never an exception (which would be a traceback and exit 1 from the installed script);
* never longer than :data:`TIME_LIMIT_S` per run (a hang fails the test);
* never more than :data:`MEMORY_LIMIT_MB` of memory traced by :mod:`tracemalloc` (Python
  objects and numpy arrays; Open3D's own buffers are not traced) per run.

``VCNAV_FUZZ_EXAMPLES`` sets the number of examples per mutation class (default 7: 112 in
all, about 30 s);
``VCNAV_FUZZ_RANDOM=1`` draws new examples every run (CI draws the same ones);
``VCNAV_FUZZ_TALLY=path.json`` writes how each mutation class was handled.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import re
import signal
import tempfile
import tracemalloc
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vcnav_perception.cli import main
from vcnav_perception.resources import builtin_dir

SCENARIOS = sorted((builtin_dir("data") / "scenarios").glob("*.yaml"))
TEXTS = {p.stem: p.read_text(encoding="utf-8") for p in SCENARIOS}
TREES = {name: yaml.safe_load(text) for name, text in TEXTS.items()}
EXAMPLES = int(os.environ.get("VCNAV_FUZZ_EXAMPLES", "7"))  # per mutation class
TIME_LIMIT_S = 60
MEMORY_LIMIT_MB = 512
MAX_STEPS = 3

MUTATIONS = (
    "delete",
    "type swap",
    "huge number",
    "tiny number",
    "negative",
    "nan/inf",
    "YAML 1.1 text",
    "random text",
    "nesting",
    "resize list",
    "alias",
    "alias bomb",
    "duplicate key",
    "unknown key",
    "optional field",
    "mesh",
)
#: Plain scalars written into the YAML text as they are (unquoted): YAML 1.1 numbers and
#: booleans, tags, broken syntax, out-of-range literals.
RAW_SCALARS = (
    "017", "0_1", "0x1", "0o17", "0b101", "1_000", "1:30", "yes", "no", "on", "off", "y",
    "~", "2001-12-14", ".nan", "-.inf", "1e400", "1" * 400, "!!float 1", "!!int 0x1",
    "!!binary aGk=", "!!python/object:os.system", "!!set {a}", "*undefined", "[[[", "{a: 1",
    "'unterminated", "@", "`", "%", "&anchor 2",
)  # fmt: skip
MESHES = (
    "sphere", "box", "cylinder", "capsule", "rock.obj", "ring.ply", "l_block.glb",
    "pillar.stl", "make_meshes.py", "README.md", "missing.obj", "../../../etc/passwd", "",
    "/dev/null", ".",
)  # fmt: skip
#: Optional fields the built-in scenarios leave at their defaults, and values to try there
#: (the planners' own sections are checked by their declared parameters when the file is
#: read, whichever planner flies).
OPTIONAL_FIELDS = (
    ("perception", "mode"), ("perception", "clearance"), ("perception", "unknown"),
    ("perception", "ray_method"), ("perception", "ring_rays"), ("perception", "rings"),
    ("termination", "stop_on_collision"), ("termination", "trap_window"),
    ("termination", "trap_progress"), ("camera", "mount"), ("camera", "min_range"),
    ("camera", "max_range"), ("camera", "noise_std"), ("camera", "sampling"),
    ("planner", "name"), ("planner", "integrator"), ("planner", "all_free"),
    ("obstacles", 0, "rotation_deg"), ("obstacles", 0, "sphere_radius"),
    ("planner", "wsg", "margin"), ("planner", "wsg", "enlargement_deg"),
    ("planner", "wsg", "sensing_range"), ("planner", "yab", "bearing_deg"),
    ("planner", "yab", "elevation_deg"), ("planner", "yab", "margn"),
    ("perception", "depth", "x"),
)  # fmt: skip
OPTIONAL_VALUES = (
    0, -1, 1e-9, 0.5, 3, 64, 65, 1e6, 1e12, "x", "rays", "fcl", "free", "level", "euler",
    "run-middle", "yab", True, None, [1, 2, 3], [0, 0, 1e6], math.nan,
)  # fmt: skip
#: Command-line overrides to try (none of them may start a long run).
CLI_OVERRIDES = (
    (), ("--boundaries", "100000000"), ("--boundaries", "2"), ("--boundaries", "3600"),
    ("--cone-height", "inf"), ("--cone-height", "nan"), ("--cone-height", "1e300"),
    ("--cone-height", "-1"), ("--half-angles", "5,5"), ("--half-angles", "x"),
    ("--half-angles", ","), ("--half-angles", "89.999,90"), ("--half-angles", "1," * 40),
    ("--clearance", "-1"), ("--clearance", "inf"), ("--clearance", "1e300"),
    ("--clearance", "0"), ("--duration", "inf"), ("--duration", "nan"), ("--duration", "-1"),
    ("--duration", "1e-300"),
)  # fmt: skip
TALLY: Counter[tuple[str, str]] = Counter()


# ------------------------------------------------------------------------------ trees
def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path to a value in a parsed YAML tree (containers included)."""
    out = []
    if not isinstance(node, (dict, list)):
        return []
    for key, child in node.items() if isinstance(node, dict) else enumerate(node):
        out.append((*prefix, key))
        out.extend(_paths(child, (*prefix, key)))
    return out


def _parent(tree: Any, path: tuple[Any, ...]) -> Any:
    for key in path[:-1]:
        tree = tree[key]
    return tree


def _get(tree: Any, path: tuple[Any, ...]) -> Any:
    return _parent(tree, path)[path[-1]]


def _set(tree: Any, path: tuple[Any, ...], value: Any) -> None:
    _parent(tree, path)[path[-1]] = value


def _bomb(levels: int = 8) -> list[Any]:
    """Nine of nine of ... nine strings: ~500 bytes of YAML anchors, 9**levels values."""
    node: list[Any] = ["xxxxxxxxxx"] * 9
    for _ in range(levels):
        node = [node] * 9
    return node


# ------------------------------------------------------------------------------ mutants
@st.composite
def mutants(draw: st.DrawFn, kind: str) -> tuple[str, str]:
    """(scenario name, YAML text) of a built-in scenario with one mutation of ``kind``."""
    name = draw(st.sampled_from(sorted(TREES)))
    tree = copy.deepcopy(TREES[name])
    paths = _paths(tree)
    path = draw(st.sampled_from(paths))
    raw: dict[str, str] = {}  # placeholder -> text written unquoted
    old = _get(tree, path)

    def put_raw(text: str) -> None:
        key = f"@@RAW{len(raw)}@@"
        raw[key] = text
        _set(tree, path, key)

    if kind == "delete":
        del _parent(tree, path)[path[-1]]
    elif kind == "type swap":
        _set(tree, path, draw(st.one_of(
            st.text(max_size=8), st.lists(st.integers(-3, 3), max_size=4), st.booleans(),
            st.none(), st.dictionaries(st.sampled_from(["a", "x"]), st.integers(), max_size=2),
        )))  # fmt: skip
    elif kind == "huge number":
        _set(tree, path, draw(st.sampled_from([1e308, -1e308, 1e30, 10**18, 2**63 - 1, 1e19])))
    elif kind == "tiny number":
        _set(tree, path, draw(st.sampled_from([5e-324, 1e-300, 1e-12, 0, -0.0])))
    elif kind == "negative":
        number = isinstance(old, (int, float)) and not isinstance(old, bool)
        _set(tree, path, -abs(old) - 1 if number else -1)
    elif kind == "nan/inf":
        _set(tree, path, draw(st.sampled_from([math.nan, math.inf, -math.inf])))
    elif kind == "YAML 1.1 text":
        put_raw(draw(st.sampled_from(RAW_SCALARS)))
    elif kind == "random text":
        _set(tree, path, draw(st.one_of(st.text(max_size=30), st.just("x" * 100_000))))
    elif kind == "nesting":
        depth = draw(st.sampled_from([2, 10, 63, 64, 65, 100, 500, 5000]))
        put_raw("[" * depth + "1" + "]" * depth)
    elif kind == "resize list":
        target = old if isinstance(old, list) else [old]
        _set(tree, path, target[:-1] if draw(st.booleans()) else [*target, 0])
    elif kind == "alias":  # two places share one list or mapping: the dump writes &id / *id
        containers = [p for p in paths if isinstance(_get(tree, p), (dict, list))]
        source = draw(st.sampled_from(containers))
        if source[: len(path)] != path and path[: len(source)] != source:
            _set(tree, path, _get(tree, source))
    elif kind == "alias bomb":
        _set(tree, path, _bomb())
    elif kind == "unknown key":
        mappings = [(), *(p for p in paths if isinstance(_get(tree, p), dict))]
        where = draw(st.sampled_from(mappings))
        target = _get(tree, where) if where else tree
        target[draw(st.sampled_from(["colour", "Name", "dt ", "1", "<<"]))] = 1
    elif kind == "optional field":
        where = draw(st.sampled_from(OPTIONAL_FIELDS))
        parent = tree
        for key in where[:-1]:
            parent = parent.setdefault(key, {}) if isinstance(key, str) else parent[key]
        parent[where[-1]] = draw(st.sampled_from(OPTIONAL_VALUES))
    elif kind == "mesh":
        meshes = [p for p in paths if p[-1] == "mesh"]
        _set(tree, draw(st.sampled_from(meshes)), draw(st.sampled_from(MESHES)))
    text = yaml.safe_dump(tree, sort_keys=False)
    for key, value in raw.items():
        text = re.sub(rf"'?{re.escape(key)}'?", lambda _m, v=value: v, text)
    if kind == "duplicate key":  # a top-level key again, at the end
        key = draw(st.sampled_from(sorted(map(str, tree))))
        text += f"{key}: {draw(st.sampled_from(['1', '0.5', '[1, 2, 3]', 'x']))}\n"
    return name, text


# ------------------------------------------------------------------------------ running
@contextlib.contextmanager
def _time_limit(seconds: int) -> Iterator[None]:
    def expire(signum: int, frame: Any) -> None:
        raise TimeoutError(f"a mutant ran longer than {seconds} s (a hang)")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _duration(text: str) -> float:
    """At most :data:`MAX_STEPS` steps of the mutant's own ``dt`` (0.1 s if unusable)."""
    try:
        dt = yaml.safe_load(text).get("dt", 0.1)
    except Exception:  # the mutant may not even parse; the CLI will say why
        return MAX_STEPS * 0.1
    ok = isinstance(dt, (int, float)) and not isinstance(dt, bool) and 0 < dt <= 10
    return MAX_STEPS * float(dt) if ok else MAX_STEPS * 0.1


def run_cli(argv: list[str]) -> tuple[int, str, float]:
    """(exit code, stderr, traced peak MB) of ``vcnav ARGV`` run in this process."""
    err = io.StringIO()
    tracemalloc.start()
    try:
        with (
            _time_limit(TIME_LIMIT_S),
            contextlib.redirect_stderr(err),
            contextlib.redirect_stdout(io.StringIO()),
        ):
            code = main(argv)
        peak = tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()
    return code, err.getvalue(), peak


def check_contract(code: int, stderr: str, path: Path, flags: tuple[str, ...] = ()) -> str:
    """Exit 0, or 2 with one line naming the file (or one of the command-line ``flags``)
    and a field; returns the outcome."""
    if code == 0:
        return "ran (exit 0)"
    assert code == 2, f"exit {code}: {stderr!r}"
    lines = stderr.splitlines()
    assert len(lines) == 1 and stderr.endswith("\n"), f"not one line: {stderr[:500]!r}"
    if any(lines[0].startswith(f"vcnav: error: {flag}: ") for flag in flags):
        return "flag refused (exit 2)"
    prefix = f"vcnav: error: {path}: "
    assert lines[0].startswith(prefix), lines[0]
    field, _, reason = lines[0][len(prefix) :].partition(": ")
    assert field.strip() and reason.strip(), f"no field named: {lines[0]!r}"
    return "refused (exit 2)"


@pytest.fixture(scope="module", autouse=True)
def _tally() -> Iterator[None]:
    yield
    lines = [f"{kind:>14}: {outcome} x {n}" for (kind, outcome), n in sorted(TALLY.items())]
    print("\nfuzz mutants by class:\n" + "\n".join(lines))
    if os.environ.get("VCNAV_FUZZ_TALLY"):
        rows = [{"class": k, "outcome": o, "count": n} for (k, o), n in sorted(TALLY.items())]
        Path(os.environ["VCNAV_FUZZ_TALLY"]).write_text(json.dumps(rows, indent=1) + "\n")


@pytest.mark.parametrize("kind", MUTATIONS)
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=not os.environ.get("VCNAV_FUZZ_RANDOM"),  # CI: the same examples every run
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(data=st.data())
def test_mutated_scenarios_exit_0_or_2(kind: str, data: st.DataObject) -> None:
    name, text = data.draw(mutants(kind), label="mutant")
    planner = data.draw(st.sampled_from([None, "wsg", "yab", "vcone"]), label="planner")
    perception = data.draw(st.sampled_from([None, "spheres", "rays"]), label="perception")
    plots = data.draw(st.booleans(), label="plots")
    overrides = data.draw(st.one_of(st.just(()), st.sampled_from(CLI_OVERRIDES)), label="overrides")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{name}.yaml"
        path.write_text(text, encoding="utf-8", errors="surrogateescape")
        argv = ["simulate", str(path), "--duration", repr(_duration(text)), "-q"]
        argv += ["--out", str(Path(tmp) / "out")]
        argv += [] if planner is None else ["--planner", planner]
        if perception is not None and planner in (None, "vcone"):
            argv += ["--perception", perception]
        argv += [] if plots and planner in ("wsg", "yab") else ["--no-plots"]
        argv += list(overrides)
        code, stderr, peak = run_cli(argv)
        outcome = check_contract(code, stderr, path, overrides[:1])
    TALLY[(kind, outcome)] += 1
    assert peak <= MEMORY_LIMIT_MB, f"{peak:.0f} MB traced for a {kind} mutant"
