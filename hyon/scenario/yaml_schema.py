"""One way to read YAML: a strict loader, one schema walker, one error helper.

Scenario files and sweep specs are read the same way. The text is parsed by a
YAML 1.2 style loader (decimal numbers only, no duplicate keys), then walked
against the schema (dataclasses and Drake's bound config structs): unknown
keys, wrong types, ``null`` sections and every value outside its field's
declared range become one ``ScenarioError`` line naming the file, the key and
what is valid. Only then does Drake's ``yaml_load_typed`` build the objects.

Ranges are declared beside the fields (``dc.field(metadata=...)`` through
``ranged``, ``one_of``, ...) or, for Drake's structs, with
``declare_checks``.
"""

from __future__ import annotations

import dataclasses as dc
import math
import re
import types
import typing
from collections.abc import Iterable

import yaml
from pydrake.common.yaml import yaml_load_typed

from hyon.scenario.errors import ScenarioError, choices, located

# --------------------------------------------------------------------- checks


@dc.dataclass(frozen=True)
class Range:
    """A closed or half-open interval for a number, or for every number of a
    list or mapping field (``lengths``: the list lengths allowed)."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    unit: str = ""
    lengths: tuple[int, ...] = ()

    def contains(self, x: float) -> bool:
        if math.isnan(x):
            return False
        above = x > self.low if self.low_open else x >= self.low
        below = x < self.high if self.high_open else x <= self.high
        return above and below

    def describe(self) -> str:
        unit = f" [{self.unit}]" if self.unit else ""
        upper = ("" if math.isinf(self.high) else
                 f" and {'below' if self.high_open else 'at most'} {_g(self.high)}")
        if self.low == 0.0 and self.low_open:
            return f"positive{upper}{unit}"
        if self.low == 0.0:
            return f">= 0{upper}{unit}"
        if math.isinf(self.low) and math.isinf(self.high):
            return f"finite{unit}"
        lo = "(" if self.low_open else "["
        hi = ")" if self.high_open else "]"
        return f"in {lo}{_g(self.low)}, {_g(self.high)}{hi}{unit}"


@dc.dataclass(frozen=True)
class OneOf:
    """A string that must be one of ``options``."""

    options: tuple[str, ...]


Check = Range | OneOf


def _g(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:g}"


def ranged(default=dc.MISSING, low: float = -math.inf, high: float = math.inf, *,
           low_open: bool = False, high_open: bool = False, unit: str = "",
           lengths: tuple[int, ...] = (), factory=dc.MISSING):
    """A dataclass field whose numbers must lie in [low, high] (or open ends)."""
    check = Range(low, high, low_open, high_open, unit, lengths)
    if factory is not dc.MISSING:
        return dc.field(default_factory=factory, metadata={"check": check})
    return dc.field(default=default, metadata={"check": check})


def positive(default, high: float = math.inf, unit: str = ""):
    return ranged(default, 0.0, high, low_open=True, unit=unit)


def nonnegative(default, high: float = math.inf, unit: str = ""):
    return ranged(default, 0.0, high, unit=unit)


def finite(default=dc.MISSING, unit: str = "", factory=dc.MISSING):
    """Any finite number (no NaN, no infinity)."""
    return ranged(default, -math.inf, math.inf, low_open=True, high_open=True, unit=unit,
                  factory=factory)


def vector(factory, n: int | tuple[int, ...], bound: float, unit: str = ""):
    """A list of ``n`` numbers (or any of the lengths ``n``) within +-bound."""
    lengths = (n,) if isinstance(n, int) else n
    return ranged(low=-bound, high=bound, unit=unit, lengths=lengths, factory=factory)


def one_of(default: str, options: Iterable[str]):
    return dc.field(default=default, metadata={"check": OneOf(tuple(options))})


_DECLARED: dict[type, dict[str, Check]] = {}


def declare_checks(schema: type, checks: dict[str, Check]) -> None:
    """Checks for a schema whose fields cannot carry metadata (Drake's structs)."""
    _DECLARED.setdefault(schema, {}).update(checks)


def field_checks(schema) -> dict[str, Check]:
    """Field name -> its declared check, for dataclasses and declared structs."""
    checks = dict(_DECLARED.get(schema, {}))
    if dc.is_dataclass(schema):
        for f in dc.fields(schema):
            if "check" in f.metadata:
                checks[f.name] = f.metadata["check"]
    return checks


def schema_fields(schema) -> dict[str, typing.Any] | None:
    """Field name -> type for dataclasses and Drake's bound config structs."""
    if dc.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints[f.name] for f in dc.fields(schema)}
    drake_fields = getattr(schema, "__fields__", None)
    if drake_fields is not None:
        return {f.name: f.type for f in drake_fields}
    return None


def require(ok: bool, where: str, key: str, message: str) -> None:
    """The one error helper: ``where: key 'key' message`` unless ``ok``
    (``where``: the layer that gave the key, hyon.scenario.errors.located)."""
    if not ok:
        raise ScenarioError(f"{located(where, key)}: key '{key}' {message}")


# --------------------------------------------------------------------- walker

_TYPE_NAMES = {float: "a decimal number", int: "a decimal integer", str: "a string",
               bool: "true or false"}


def _is_number(node) -> bool:
    return isinstance(node, int | float) and not isinstance(node, bool)


def _fits_scalar(node, schema) -> bool:
    if schema is float:
        return _is_number(node)
    if schema is int:
        return isinstance(node, int) and not isinstance(node, bool)
    if schema is bool:
        return isinstance(node, bool)
    if schema is str:
        return isinstance(node, str)
    return True


SHOWN = 120  # characters of a bad value a message quotes


def _shown(node) -> str:
    """The value as a message quotes it: a huge one cut short, so the
    message stays one readable line."""
    text = "null" if node is None else repr(node)
    return text if len(text) <= SHOWN else f"{text[:SHOWN]}... ({len(text)} characters)"


def check_node(node, schema, key: str, where: str, check: Check | None = None) -> None:
    """Raises ScenarioError for the first node that does not fit the schema or
    its declared check."""
    label = key or "(top level)"
    origin, args = typing.get_origin(schema), typing.get_args(schema)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        if node is None and len(options) < len(args):
            return
        if len(options) == 1:
            return check_node(node, options[0], key, where, check)
        if not any(_fits_scalar(node, a) for a in options):
            raise ScenarioError(f"{where}: key '{label}' must be "
                                f"{' or '.join(_TYPE_NAMES[a] for a in options)}, "
                                f"got {_shown(node)}")
        if _is_number(node) and isinstance(check, Range):
            _check_number(node, check, label, where)
        return
    if origin is list:
        if not isinstance(node, list):
            raise ScenarioError(f"{where}: key '{label}' must be a list, got {_shown(node)}")
        if isinstance(check, Range) and check.lengths and len(node) not in check.lengths:
            counts = " or ".join(str(n) for n in check.lengths)
            raise ScenarioError(f"{where}: key '{label}' must hold {counts} numbers, "
                                f"got {len(node)}")
        for i, item in enumerate(node):
            check_node(item, args[0], f"{key}[{i}]", where, check)
        return
    if origin is dict:
        if not isinstance(node, dict):
            raise ScenarioError(f"{where}: key '{label}' must be a mapping, got {_shown(node)}")
        for k, item in node.items():
            if not isinstance(k, str):
                raise ScenarioError(f"{where}: key '{label}' holds {k!r}, which is not a name")
            check_node(item, args[1], f"{key}.{k}" if key else k, where, check)
        return
    fields = schema_fields(schema)
    if fields is not None:
        if not isinstance(node, dict):
            raise ScenarioError(f"{where}: key '{label}' must be a mapping with keys: "
                                f"{choices(fields)}; got {_shown(node)}")
        checks = field_checks(schema)
        for k, item in node.items():
            path = f"{key}.{k}" if key else str(k)
            if k not in fields:
                raise ScenarioError(
                    f"{where}: unknown key {_shown(path)}; valid keys"
                    f"{' of ' + repr(key) if key else ''}: {choices(fields)}")
            check_node(item, fields[k], path, where, checks.get(k))
        return
    if not _fits_scalar(node, schema):
        raise ScenarioError(f"{where}: key '{label}' must be "
                            f"{_TYPE_NAMES.get(schema, schema)}, got {_shown(node)}")
    if isinstance(check, OneOf) and node not in check.options:
        raise ScenarioError(f"{where}: key '{label}' is {_shown(node)}; valid choices: "
                            f"{choices(check.options)}")
    if isinstance(check, Range) and _is_number(node):
        _check_number(node, check, label, where)


def _check_number(node, check: Range, label: str, where: str) -> None:
    try:
        ok = check.contains(float(node))
    except OverflowError:  # an integer too large for a float
        ok = False
    if not ok:
        raise ScenarioError(f"{where}: key '{label}' must be {check.describe()}, "
                            f"got {_shown(node)}")


def key_schema(schema, dotted: str, where: str, label: str):
    """The schema type at a dotted key path (``controller.balancer.kd``);
    mappings with free names (``joint_groups.legs``) take any name."""
    parts = dotted.split(".")
    for i, part in enumerate(parts):
        fields = schema_fields(schema)
        if fields is None:
            if typing.get_origin(schema) is dict:
                schema = typing.get_args(schema)[1]
                continue
            require(False, where, label, f"{'.'.join(parts[:i])!r} has no sub-keys")
        require(part in fields, where, label,
                f"unknown scenario key {'.'.join(parts[:i + 1])!r}; valid keys"
                f"{' of ' + repr('.'.join(parts[:i])) if i else ''}: {choices(fields)}")
        schema = fields[part]
    return schema


# --------------------------------------------------------------------- loader


class StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 core scalars: decimal numbers only
    (``1:30``, ``0x10``, ``1_000`` are strings, ``010`` is ten), ``1e-3`` a
    number as in Drake, no dates, ``true``/``false`` the only booleans; and a
    key given twice in one mapping is an error rather than the last winning."""

    def construct_mapping(self, node, deep=False):
        seen: set = set()
        for key_node, _ in node.value:
            if isinstance(key_node, yaml.ScalarNode):
                key = self.construct_object(key_node, deep=deep)
                try:
                    duplicate = key in seen
                    seen.add(key)
                except TypeError:  # an unhashable key: the base class reports it
                    continue
                if duplicate:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r}", key_node.start_mark)
        return super().construct_mapping(node, deep)

    def construct_decimal_int(self, node) -> int:
        return int(self.construct_scalar(node).replace("_", ""), 10)


_REPLACED = {"tag:yaml.org,2002:int", "tag:yaml.org,2002:float", "tag:yaml.org,2002:bool",
             "tag:yaml.org,2002:timestamp"}
StrictLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag not in _REPLACED]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
    list("tTfF"))
StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:int", re.compile(r"^[-+]?[0-9]+$"), list("-+0123456789"))
StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$"
               r"|^[-+]?\.(?:inf|Inf|INF)$|^\.(?:nan|NaN|NAN)$"),
    list("-+0123456789."))
StrictLoader.add_constructor("tag:yaml.org,2002:int", StrictLoader.construct_decimal_int)


def parse_yaml(text: str, where: str):
    """The YAML document in ``text`` (None if empty), or a ScenarioError."""
    try:
        return yaml.load(text, Loader=StrictLoader)  # noqa: S506 (a safe loader)
    except yaml.reader.ReaderError as e:  # a character YAML does not allow
        char = chr(e.character) if isinstance(e.character, int) else e.character
        raise ScenarioError(f"{where}: invalid YAML at character {e.position + 1}: "
                            f"{char!r} is not allowed in YAML text") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None) or getattr(e, "context_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(e, "problem", None) or "malformed YAML"
        raise ScenarioError(f"{where}: invalid YAML{at}: {problem}") from None
    except RecursionError:
        raise ScenarioError(f"{where}: invalid YAML: nested too deeply") from None
    except (ValueError, OverflowError) as e:  # e.g. an escape out of range
        raise ScenarioError(f"{where}: invalid YAML: {type(e).__name__}: {e}") from None


def parse_checked(text: str, schema, where: str) -> dict:
    """The document parsed and checked against ``schema`` (empty: ``{}``)."""
    data = parse_yaml(text, where)
    if data is None:
        data = {}
    check_node(data, schema, "", where)
    return data


def load_typed(schema, data: dict, where: str, defaults=None):
    """``yaml_load_typed`` on checked data, its rare errors in one line."""
    try:
        if defaults is None:
            return yaml_load_typed(schema=schema, data=yaml.safe_dump(data, sort_keys=False))
        return yaml_load_typed(schema=schema, data=yaml.safe_dump(data, sort_keys=False),
                               defaults=defaults)
    except Exception as e:  # the walker should leave nothing here
        raise ScenarioError(f"{where}: {' '.join(str(e).split())}") from None


def merge(base: dict, top: dict) -> None:
    """Layers ``top`` over ``base``: mappings merge key by key, anything else
    (lists too) is replaced."""
    for k, v in top.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            merge(base[k], v)
        else:
            base[k] = v
