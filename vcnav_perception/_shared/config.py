"""Reading YAML configuration with errors that name the file and the field.

:class:`Fields` wraps one mapping of a parsed file with its dotted path
(``obstacles[2].motion``); every accessor validates and converts one key, and
:meth:`Fields.finish` rejects keys nobody asked for, so a typo is an error, not a default.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from .errors import InputError, one_of, shown
from .limits import LIMITS, check_magnitude
from .textfiles import decode_text

__all__ = ["MISSING", "Fields", "Param", "config_items", "read_yaml", "yaml11_hint"]


class _Missing:
    def __repr__(self) -> str:
        return "MISSING"


MISSING: Any = _Missing()


# ------------------------------------------------------------------------- YAML reading
# The YAML 1.2 core schema's decimal forms (https://yaml.org/spec/1.2.2/#1032-tag-resolution),
# not PyYAML's YAML 1.1 resolution: ``017`` (octal 15 in YAML 1.1), ``0_1``, ``0x1``, ``1:30``,
# ``yes``/``no``/``on``/``off`` and dates are text. Integers with leading zeros and hexadecimal
# or octal forms are text too (no field needs them; a number field then refuses them with a
# message that says how YAML 1.1 would have read them).
_NULL = re.compile(r"^(?:~|null|Null|NULL|)$")
_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_INT = re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$")
_FLOAT = re.compile(
    r"""^(?:[-+]?(?:\.[0-9]+|[0-9]+\.[0-9]*)(?:[eE][-+]?[0-9]+)?
    |[-+]?[0-9]+[eE][-+]?[0-9]+
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)
_SURROGATE = re.compile("[\ud800-\udfff]")
_TAG = "tag:yaml.org,2002:"
_BaseLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when installed


class _Refused(yaml.MarkedYAMLError):
    """Valid YAML that this package refuses (a limit, a duplicate key, an unsupported tag)."""

    def __init__(self, problem: str, mark: Any):
        super().__init__(problem=problem, problem_mark=mark)


class _QuotedText(str):
    """A quoted YAML scalar (``'640'``, ``"yes"``): text in every YAML version, so no
    :func:`yaml11_hint` applies to it."""

    __slots__ = ()


class _Loader(_BaseLoader):
    """Safe loading with the YAML 1.2 core schema (decimal numbers), no duplicate keys, only
    the core tags, and no lone surrogates in text."""

    yaml_implicit_resolvers: dict[Any, Any] = {}  # noqa: RUF012 - PyYAML's class registry
    yaml_constructors: dict[Any, Any] = {}  # noqa: RUF012

    def construct_scalar(self, node: Any) -> Any:
        value = super().construct_scalar(node)
        if isinstance(value, str) and _SURROGATE.search(value):
            raise _Refused("text holds a lone surrogate (not a Unicode character)", node.start_mark)
        return value

    def construct_text(self, node: Any) -> str:
        text = self.construct_scalar(node)
        return _QuotedText(text) if node.style in ("'", '"') else text

    def flatten_mapping(self, node: Any) -> None:
        """No merge keys (``<<``): they are YAML 1.1 only."""

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.setdefault(key, key_node)
            except TypeError:  # unhashable: PyYAML's own error below
                continue
            if first is not key_node:
                raise _Refused(
                    f"duplicate key {shown(key)} (first at line {first.start_mark.line + 1})",
                    key_node.start_mark,
                )
        return super().construct_mapping(node, deep)

    def _checked(self, node: Any, pattern: re.Pattern[str], kind: str) -> str:
        text = self.construct_scalar(node)
        if not pattern.match(text):
            raise _Refused(f"{shown(text)} is not a YAML 1.2 {kind}", node.start_mark)
        return text

    def construct_int(self, node: Any) -> int:
        text = self._checked(node, _INT, "decimal integer")
        digits = len(text.lstrip("+-"))
        if digits > LIMITS.yaml_int_digits:
            raise _Refused(
                f"an integer of {digits} digits is out of range (at most "
                f"{LIMITS.yaml_int_digits}; write a float such as 1e30)",
                node.start_mark,
            )
        return int(text)

    def construct_float(self, node: Any) -> float:
        text = self.construct_scalar(node)
        if not (_FLOAT.match(text) or _INT.match(text)):
            raise _Refused(f"{shown(text)} is not a YAML 1.2 decimal number", node.start_mark)
        special = text.lstrip("+-").lower()  # .inf, .nan: Python spells them inf, nan
        return float(text.replace(".", "", 1) if special in (".inf", ".nan") else text)

    def construct_bool(self, node: Any) -> bool:
        return self._checked(node, _BOOL, "boolean (true or false)").lower() == "true"

    def construct_null(self, node: Any) -> None:
        self._checked(node, _NULL, "null")
        return None

    def construct_unsupported(self, node: Any) -> Any:
        raise _Refused(
            f"unsupported tag {shown(node.tag)} (only plain values, lists and mappings)",
            node.start_mark,
        )


for _tag, _first, _pattern in (
    ("null", ["~", "n", "N", ""], _NULL),
    ("bool", list("tTfF"), _BOOL),
    ("int", list("-+0123456789"), _INT),
    ("float", list("-+0123456789."), _FLOAT),
):
    _Loader.add_implicit_resolver(_TAG + _tag, _pattern, _first)
for _name, _construct in (
    ("null", _Loader.construct_null),
    ("bool", _Loader.construct_bool),
    ("int", _Loader.construct_int),
    ("float", _Loader.construct_float),
    ("str", _Loader.construct_text),
    ("seq", yaml.SafeLoader.construct_yaml_seq),
    ("map", yaml.SafeLoader.construct_yaml_map),
    (None, _Loader.construct_unsupported),
):
    _Loader.add_constructor(None if _name is None else _TAG + _name, _construct)


def _check_events(text: str) -> None:
    """Refuse nesting deeper than :attr:`Limits.yaml_depth` and documents that, with every
    alias expanded, hold more than :attr:`Limits.yaml_nodes` nodes or :attr:`Limits.yaml_bytes`
    characters of text (an "alias bomb"), in one pass over the parser's events (no recursion,
    nothing expanded)."""
    limit_nodes, limit_chars = LIMITS.yaml_nodes, LIMITS.yaml_bytes
    open_collections: list[list[Any]] = []  # [nodes, chars, anchor] of each open collection
    anchored: dict[str, tuple[int, int]] = {}  # anchor -> expanded (nodes, chars)

    def add(nodes: int, chars: int, mark: Any) -> None:
        if open_collections:
            top = open_collections[-1]
            top[0] += nodes
            top[1] += chars
            if top[0] > limit_nodes or top[1] > limit_chars:
                raise _Refused(
                    f"the document, aliases expanded, exceeds the limit of {limit_nodes} "
                    f"values or {limit_chars} characters (see README, Limits)",
                    mark,
                )

    for event in yaml.parse(text, Loader=_BaseLoader):
        mark = event.start_mark
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            if len(open_collections) >= LIMITS.yaml_depth:
                raise _Refused(f"nested deeper than {LIMITS.yaml_depth} levels", mark)
            open_collections.append([1, 0, event.anchor])
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            nodes, chars, anchor = open_collections.pop()
            if anchor is not None:
                anchored[anchor] = (nodes, chars)
            add(nodes, chars, mark)
        elif isinstance(event, yaml.ScalarEvent):
            if event.anchor is not None:
                anchored[event.anchor] = (1, len(event.value))
            add(1, len(event.value), mark)
        elif isinstance(event, yaml.AliasEvent):
            if event.anchor not in anchored:
                inside = any(c[2] == event.anchor for c in open_collections)
                raise _Refused(
                    f"alias *{str(event.anchor)[:40]} "
                    + ("refers to a list or mapping that holds it" if inside else "is undefined"),
                    mark,
                )
            add(*anchored[event.anchor], mark)


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Parse a YAML file whose top level must be a mapping.

    YAML 1.2 core schema, decimal numbers only (see the module comments); duplicate keys,
    lone surrogates, tags beyond the core ones (``!!str``, ``!!int``, ...), recursive aliases,
    and files beyond the :mod:`~vcnav_perception._shared.limits` (size, nesting depth, alias
    expansion, integer digits) are refused with the line they are on. Aliases (``&a`` /
    ``*a``) are allowed within those limits; merge keys (``<<: *a``) are not YAML 1.2 and
    read as an unknown key ``<<``.

    Raises
    ------
    InputError
        Naming the file (and ``line N`` where the problem is).
    """
    path = Path(path)
    try:
        if not path.exists():
            raise InputError("file not found", file=path)
        if not path.is_file():
            raise InputError("not a regular file", file=path)
        size = path.stat().st_size
        if size > LIMITS.yaml_bytes:
            raise InputError(
                f"{size} bytes exceed the limit of {LIMITS.yaml_bytes} for a YAML file "
                "(see README, Limits)",
                file=path,
            )
        text = decode_text(path.read_bytes(), path)
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror or exc})", file=path) from exc
    try:
        _check_events(text)
        data = yaml.load(text, Loader=_Loader)  # a safe loader
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "YAML"
        problem = getattr(exc, "problem", None) or exc
        message = (
            f"refused: {problem}" if isinstance(exc, _Refused) else f"not valid YAML ({problem})"
        )
        raise InputError(message, file=path, field=where) from exc
    if data is None:  # nothing but blank lines and comments, or a lone null
        raise InputError("is empty: a mapping of keys is needed", file=path, field="top level")
    if not isinstance(data, dict):
        raise InputError(
            f"must be a mapping of keys, got {type(data).__name__}", file=path, field="top level"
        )
    return data


def yaml11_hint(value: Any) -> str:
    """For text that YAML 1.1 (PyYAML's default, many other tools) reads as a number or a
    boolean: a note saying so, else ``""``. Used in the messages of number and boolean
    fields, where ``017``, ``0_1``, ``0x1`` or ``yes`` arrive as text (a quoted value is text
    in YAML 1.1 too: no note)."""
    if not isinstance(value, str) or isinstance(value, _QuotedText) or len(value) > 40:
        return ""
    tag = yaml.resolver.Resolver().resolve(yaml.ScalarNode, value, (True, False))
    if tag not in (_TAG + "int", _TAG + "float", _TAG + "bool"):
        return ""
    try:
        old = yaml.safe_load(value)
    except (yaml.YAMLError, ValueError):  # pragma: no cover - resolved as a plain scalar
        return ""
    return f" (YAML 1.1 reads it as {shown(old)}; YAML 1.2, which this package reads, as text)"


class Fields:
    """Typed access to one mapping of a configuration file."""

    def __init__(self, data: Any, file: str | Path | None, path: str = ""):
        if not isinstance(data, dict):
            raise InputError(
                f"must be a mapping, got {type(data).__name__}", file=file, field=path or None
            )
        self.data = data
        self.file = file
        self.path = path
        self._used: set[str] = set()

    # -- plumbing ------------------------------------------------------------------------
    def key_path(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str, message: str) -> InputError:
        return InputError(message, file=self.file, field=self.key_path(key))

    def has(self, key: str) -> bool:
        return key in self.data and self.data[key] is not None

    def raw(self, key: str, default: Any = MISSING) -> Any:
        self._used.add(key)
        if key not in self.data or self.data[key] is None:
            if default is MISSING:
                raise self.error(key, "missing")
            return default
        return self.data[key]

    def finish(self) -> None:
        """Raise on keys that were never read (typos, unsupported options)."""
        extra = sorted(set(map(str, self.data)) - self._used)
        if extra:
            also = ", ".join(shown(k, 30) for k in extra[1:6]) + (", ..." if extra[6:] else "")
            raise self.error(extra[0], "unknown key" + (f" (also: {also})" if also else ""))

    # -- accessors -----------------------------------------------------------------------
    def _scalar(self, key: str, value: Any, *, integer: bool = False) -> float | int:
        """``value`` if it is a finite int or float within :attr:`Limits.magnitude` (an
        ``integer`` field: any 64-bit integer), else an error on ``key``."""
        what = "an integer" if integer else "a number"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"must be {what}, got {shown(value)}{yaml11_hint(value)}")
        if integer and isinstance(value, int):
            if abs(value) >= 2**63:
                raise self.error(key, f"{shown(value)} is beyond a 64-bit integer")
            return value
        return check_magnitude(value, field=self.key_path(key), file=self.file)

    def number(
        self,
        key: str,
        default: Any = MISSING,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        exclusive_minimum: float | None = None,
        exclusive_maximum: float | None = None,
        integer: bool = False,
    ) -> Any:
        value = self.raw(key, default)
        if value is None:
            return None
        value = self._scalar(key, value, integer=integer)
        if integer:
            if int(value) != value:
                raise self.error(key, f"must be an integer, got {shown(value)}")
            value = int(value)
        else:
            value = float(value)
        if minimum is not None and value < minimum:
            raise self.error(key, f"must be >= {minimum}, got {value}")
        if maximum is not None and value > maximum:
            raise self.error(key, f"must be <= {maximum}, got {value}")
        if exclusive_minimum is not None and value <= exclusive_minimum:
            raise self.error(key, f"must be > {exclusive_minimum}, got {value}")
        if exclusive_maximum is not None and value >= exclusive_maximum:
            raise self.error(key, f"must be < {exclusive_maximum}, got {value}")
        return value

    def vector(
        self, key: str, default: Any = MISSING, *, size: int = 3, nonzero: bool = False
    ) -> NDArray[np.float64]:
        value = self.raw(key, default)
        arr = self._as_array(key, value, size)
        if nonzero and not np.linalg.norm(arr) > 0:
            raise self.error(key, "must be a non-zero vector")
        return arr

    def number_or_vector(
        self, key: str, default: Any = MISSING, *, size: int = 3, positive: bool = False
    ) -> NDArray[np.float64]:
        value = self.raw(key, default)
        arr = (
            np.full(size, float(self._scalar(key, value)))
            if isinstance(value, (int, float)) and not isinstance(value, bool)
            else self._as_array(key, value, size, "a number or a list of")
        )
        if positive and not np.all(arr > 0):
            raise self.error(key, f"must be > 0, got {shown(value)}")
        return arr

    def points(self, key: str, *, size: int = 3, min_count: int = 1) -> NDArray[np.float64]:
        value = self.raw(key)
        if not isinstance(value, list) or len(value) < min_count:
            raise self.error(key, f"must be a list of at least {min_count} [x, y, z] points")
        return np.array([self._as_array(f"{key}[{i}]", p, size) for i, p in enumerate(value)])

    def string(
        self,
        key: str,
        default: Any = MISSING,
        *,
        choices: Sequence[str] | None = None,
        multiline: bool = False,
    ) -> Any:
        """Text; control characters are refused (``multiline``: except newlines and tabs)."""
        value = self.raw(key, default)
        if value is None:
            return None
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {shown(value)}")
        if choices is not None and value not in choices:
            raise self.error(key, one_of(choices, value))
        if not (value.replace("\n", "").replace("\t", "") if multiline else value).isprintable():
            raise self.error(key, f"must be printable text, got {shown(value)}")
        return str(value)

    def boolean(self, key: str, default: Any = MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, got {shown(value)}{yaml11_hint(value)}")
        return value

    def numbers(self, key: str, default: Any = MISSING, *, min_count: int = 1) -> tuple[float, ...]:
        value = self.raw(key, default)
        if not isinstance(value, (list, tuple)) or len(value) < min_count:
            raise self.error(
                key, f"must be a list of at least {min_count} numbers, got {shown(value)}"
            )
        return tuple(float(self._scalar(f"{key}[{i}]", v)) for i, v in enumerate(value))

    def section(self, key: str, *, required: bool = False) -> Fields:
        value = self.raw(key, MISSING if required else {})
        return Fields(value, self.file, self.key_path(key))

    def items(self, key: str, *, required: bool = True) -> list[Fields]:
        value = self.raw(key, MISSING if required else [])
        if not isinstance(value, list):
            raise self.error(key, f"must be a list, got {shown(value)}")
        return [Fields(v, self.file, f"{self.key_path(key)}[{i}]") for i, v in enumerate(value)]

    def convert(self, key: str, make: Callable[[], Any]) -> Any:
        """Run ``make()``; an :class:`InputError` without a file gets this key's path."""
        try:
            return make()
        except InputError as exc:
            if exc.file is not None:
                raise
            field = self.key_path(exc.field) if exc.field else self.key_path(key)
            raise InputError(exc.reason, file=self.file, field=field) from exc

    def _as_array(
        self, key: str, value: Any, size: int, what: str = "a list of"
    ) -> NDArray[np.float64]:
        if not isinstance(value, (list, tuple)) or len(value) != size:
            raise self.error(key, f"must be {what} {size} numbers, got {shown(value)}")
        return np.array([self._scalar(f"{key}[{i}]", v) for i, v in enumerate(value)], dtype=float)


_PARAM_KINDS = ("number", "integer", "string", "boolean")


@dataclass(frozen=True)
class Param:
    """One named parameter of a planner or perception backend: its type, bounds and help.

    The same declaration checks a value read from a file (:meth:`read`, errors naming the
    field) and a value passed in Python (:meth:`check`, e.g. from a planner's
    ``__post_init__``), so the bounds live in one place.

    Parameters
    ----------
    name : str
        Key in the plug-in's section of a scenario or pipeline file.
    kind : {'number', 'integer', 'string', 'boolean'}
    minimum, maximum : float, optional
        Inclusive bounds of a number.
    exclusive_minimum, exclusive_maximum : float, optional
        Exclusive bounds of a number.
    choices : tuple of str, optional
        Allowed values of a string.
    help : str
        One line, with the unit: ``"safety margin [m]"``.
    """

    name: str
    kind: str = "number"
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: float | None = None
    exclusive_maximum: float | None = None
    choices: tuple[str, ...] | None = None
    help: str = ""

    def __post_init__(self) -> None:
        if self.kind not in _PARAM_KINDS:
            raise ValueError(f"Param.kind {one_of(_PARAM_KINDS, self.kind)}")

    def read(self, f: Fields) -> Any:
        """The value under :attr:`name` in ``f``, checked; ``None`` when absent."""
        if not f.has(self.name):
            f.raw(self.name, None)  # known key, left to the object's default
            return None
        if self.kind == "string":
            return f.string(self.name, choices=self.choices)
        if self.kind == "boolean":
            return f.boolean(self.name)
        return f.number(
            self.name,
            minimum=self.minimum,
            maximum=self.maximum,
            exclusive_minimum=self.exclusive_minimum,
            exclusive_maximum=self.exclusive_maximum,
            integer=self.kind == "integer",
        )

    def check(self, value: Any) -> Any:
        """``value`` if it satisfies this declaration, else :class:`InputError` naming it."""
        return self.read(Fields({self.name: value}, None))


def config_items(
    value: Any,
    *,
    file: str | Path | None,
    field: str,
    text: Callable[[str, str], Any],
    mapping: Callable[[Fields], Any],
    what: str,
) -> list[Any]:
    """The items of a configuration value that is ``None`` (no items), one short-form string,
    or a list of short-form strings and mappings (a sensor chain, a list of filters).

    ``text(string, field)`` parses a string, ``mapping(fields)`` a mapping; item ``i`` is
    named ``field[i]`` in errors. Anything else is an :class:`InputError` saying that
    ``field`` must be a list of ``what``.
    """
    if value is None:
        return []
    if isinstance(value, str):
        return [text(value, field)]
    if not isinstance(value, Sequence):
        raise InputError(f"must be a list of {what}", file=file, field=field)
    return [
        text(item, f"{field}[{i}]")
        if isinstance(item, str)
        else mapping(Fields(item, file, f"{field}[{i}]"))
        for i, item in enumerate(value)
    ]
