"""Reading TOML into frozen dataclasses: the one place where values are checked against their types.

A scenario class is a frozen dataclass whose fields are sections (frozen
dataclasses themselves) or plain values; a section's fields carry their
types, and the types say what is allowed:

* ``Literal["hpr", "render"]``: one of these strings;
* ``Annotated[float, Range(gt=0, le=20)]``: a number within physical bounds;
* ``tuple[int, ...]`` / ``tuple[float, float]``: lists (of that length);
* ``bool``, ``int``, ``float`` (a TOML integer is taken as a float), ``str``.

Every float must be finite.  Checks that tie two values together live in the
section's ``__post_init__`` (raising ``ValueError``) and come back as a
:class:`ConfigError` naming the file and section.  Unknown sections and keys
are errors, never ignored.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import types
import typing
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Any, Literal, Union

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from leafnbv.errors import LeafnbvError


class ConfigError(LeafnbvError, ValueError):
    """A scenario file or override that cannot be used: names the file, the section and the key."""


@dataclass(frozen=True)
class Range:
    """Bounds of a number, for ``Annotated[float, Range(...)]``; ``why`` says where the bounds come from."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    why: str = ""

    def violation(self, v: float) -> str | None:
        """None if ``v`` is within the bounds, else what it must be."""
        ok = ((self.gt is None or v > self.gt) and (self.ge is None or v >= self.ge)
              and (self.lt is None or v < self.lt) and (self.le is None or v <= self.le))
        if ok:
            return None
        parts = [f"> {self.gt:g}" if self.gt is not None else "", f">= {self.ge:g}" if self.ge is not None else "",
                 f"< {self.lt:g}" if self.lt is not None else "", f"<= {self.le:g}" if self.le is not None else ""]
        text = " and ".join(p for p in parts if p)
        return f"must be {text}" + (f" ({self.why})" if self.why else "")


def positive(why: str = "", le: float | None = None) -> Range:
    """``Range(gt=0, le=le)``: a length, speed, time or count that must be above zero."""
    return Range(gt=0.0, le=le, why=why)


# --------------------------------------------------------------------- files
def read_toml(path) -> dict:
    """The TOML of a scenario file as a dict; every way a file can be unreadable is a :class:`ConfigError`."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such scenario file") from None
    except IsADirectoryError:
        raise ConfigError(f"{p}: is a folder, not a scenario file") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark (some Windows editors write one) is not an error
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not UTF-8 text (byte {exc.start}); save the scenario as UTF-8") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None


SCENARIO_KINDS = ("mission", "closed_loop_grid", "offline", "sweep")
"""What a scenario file's top-level ``kind`` may say."""


def scenario_kind(data: dict, src) -> str:
    """The file's ``kind``; a file without one (an empty file too) is a :class:`ConfigError` naming the choices,
    so an empty file never starts the paper's grid and a kind-less one is not blamed for its first section."""
    if "kind" not in data:
        what = "is empty" if not data else "has no 'kind'"
        choices = ", ".join(f'kind = "{k}"' for k in SCENARIO_KINDS)
        raise ConfigError(f"{src}: the scenario file {what}: its first line says what it is, one of {choices} "
                          f"(see scenarios/demo.toml)")
    return data["kind"]


def apply_overrides(data: dict, overrides) -> dict:
    """``["planner.window=2", "seed=3"]`` applied to a TOML dict; values are TOML (a bare word is a string)."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: use section.key=value (or key=value for a top-level key)")
        path, raw = (x.strip() for x in item.split("=", 1))
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw  # a bare string
        if "." in path:
            section, key = path.split(".", 1)
            if section in out and not isinstance(out[section], dict):
                raise ConfigError(f"--set {item!r}: '{section}' is a value, not a section")
            out.setdefault(section, {})[key] = value
        else:
            out[path] = value
    return out


# --------------------------------------------------------------- coercion
def _describe(tp) -> str:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is Annotated:
        return _describe(args[0])
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_describe(args[0])}"
        return f"a list of {len(args)} values ({', '.join(_describe(a) for a in args)})"
    if origin in (Union, types.UnionType):
        return " or ".join(_describe(a) for a in args)
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string",
            type(None): "none"}.get(tp, getattr(tp, "__name__", str(tp)))


def coerce(value: Any, tp, what: str):
    """``value`` (from TOML) checked and converted to type ``tp``; ``what`` names it in errors."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is Annotated:
        v = coerce(value, args[0], what)
        for meta in args[1:]:
            if isinstance(meta, Range):
                for x in (v if isinstance(v, tuple) else (v,)):
                    bad = meta.violation(x)
                    if bad:
                        raise ConfigError(f"{what} {bad}, got {value!r}")
        return v
    if origin is Literal:
        if value in args and type(value) is type(args[0]):
            return value
        raise ConfigError(f"{what} must be {_describe(tp)}, got {value!r}")
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{what} must be {_describe(tp)}, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(v, args[0], f"{what}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{what} must be {_describe(tp)}, got {len(value)} value(s): {value!r}")
        return tuple(coerce(v, a, f"{what}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if origin in (Union, types.UnionType):
        for a in args:
            try:
                return coerce(value, a, what)
            except ConfigError:
                continue
        raise ConfigError(f"{what} must be {_describe(tp)}, got {value!r}")
    if tp is type(None):
        if value is None:
            return None
        raise ConfigError(f"{what} must be none, got {value!r}")
    if tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise ConfigError(f"{what} must be a finite number, got {value!r}")
            return float(value)
    elif tp is str:
        if isinstance(value, str):
            return value
    else:  # pragma: no cover - a schema written with a type this module does not know
        raise TypeError(f"{what}: unsupported field type {tp!r}")
    raise ConfigError(f"{what} must be {_describe(tp)}, got {value!r}")


@lru_cache(maxsize=None)
def _hints(cls) -> dict:
    return typing.get_type_hints(cls, include_extras=True)


def is_section(tp) -> bool:
    return dataclasses.is_dataclass(tp) and isinstance(tp, type)


def parse_section(cls, data, where: str, base=None):
    """An instance of section ``cls`` from a TOML table; missing keys keep their defaults (``base``'s, given
    the scenario's default section, else the section class's)."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a table of keys, got {data!r}")
    hints = _hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(f"{where}: unknown key '{unknown[0]}' (known: {', '.join(sorted(names))})")
    kwargs = {k: coerce(v, hints[k], f"{where} {k}:") for k, v in data.items()}
    try:
        return dataclasses.replace(base, **kwargs) if base is not None else cls(**kwargs)
    except (ValueError, TypeError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"{where}: {exc}") from None


def parse_scenario(cls, data: dict, src: str):
    """A scenario of class ``cls`` from a TOML dict (no ``kind``): each section field parsed, each plain
    value coerced; cross-section checks in ``cls.__post_init__`` come back naming the file."""
    hints = _hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        known = ", ".join(f"[{n}]" if is_section(hints[n]) else n for n in fields)
        raise ConfigError(f"{src}: unknown section or key '{unknown[0]}' (known: {known})")
    kwargs = {}
    for name, value in data.items():
        tp = hints[name]
        kwargs[name] = (parse_section(tp, value, f"{src} [{name}]", _default(fields[name])) if is_section(tp)
                        else coerce(value, tp, f"{src} {name}:"))
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"{src}: {exc}") from None


def _default(f: dataclasses.Field):
    """The default value of a scenario's field (None if it has none)."""
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None if f.default is dataclasses.MISSING else f.default


def plain(obj) -> dict:
    """A scenario or section as JSON-shaped values (tuples become lists).

    The values of ``json.loads(json.dumps(dataclasses.asdict(obj)))``, without ``asdict``'s deep copy of every
    leaf (the JSON round trip copies anyway): a sweep of 2,268 missions spent most of its 4 s loading there.
    Unlike ``asdict`` it also takes a plain dict or list, and never calls a value's ``__deepcopy__``.
    """
    import json

    return json.loads(json.dumps(_as_plain(obj)))


@lru_cache(maxsize=None)
def _field_names(cls) -> tuple[str, ...] | None:
    """The field names of dataclass ``cls``, None for any other type."""
    return tuple(f.name for f in dataclasses.fields(cls)) if dataclasses.is_dataclass(cls) else None


_SCALARS = frozenset({str, int, float, bool, type(None)})


def _as_plain(v):
    """``v`` with every dataclass instance a dict of its fields, as ``dataclasses.asdict`` nests them (not copied)."""
    t = type(v)
    if t in _SCALARS:
        return v
    if t is list or t is tuple:
        return [_as_plain(x) for x in v]
    if t is dict:
        return {k: _as_plain(x) for k, x in v.items()}
    names = _field_names(t)
    if names is not None:
        return {k: _as_plain(getattr(v, k)) for k in names}
    if isinstance(v, (list, tuple)):  # a named tuple: a list in JSON either way
        return [_as_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _as_plain(x) for k, x in v.items()}
    return v
