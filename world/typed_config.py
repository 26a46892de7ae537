"""Typed, frozen configuration records, decoded with msgspec (the wire's library: one mechanism for both).

A record subclasses :class:`Config`: a frozen, keyword-only ``msgspec.Struct`` that rejects unknown keys.
Ranges are annotations, ``Range(float, 0.0, 1.0)``; choices ``Literal[...]``; checks across fields a
``validate()`` method, which runs on every construction (decoded or built in code).  :func:`load` decodes a
mapping into a record and turns msgspec's error into a :class:`ConfigError` that names the file, the dotted key
and the offending value (and, for an unknown key, the known ones).
"""

from __future__ import annotations

import re
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Mapping, TypeVar

import msgspec
import yaml

from world.provenance import note as note_read

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration file or mapping is invalid; the message names file, key and value."""


class Config(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The base of every configuration record."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Checks across fields: raise :class:`ConfigError` (none by default)."""


def Range(tp: type, lo: float, hi: float) -> Any:  # noqa: N802 - reads as a type in annotations
    """``tp`` within ``[lo, hi]``."""
    return Annotated[tp, msgspec.Meta(ge=lo, le=hi)]


def _where(source: str | Path | None, key: str) -> str:
    src = str(source) if source is not None else "<config>"
    return f"{src}: key '{key}'" if key else src


def read_yaml(path: str | Path) -> dict:
    """Read a YAML mapping, with errors that name the file."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such file")
    note_read(p)
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML: {exc}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: top level must be a mapping, got {type(data).__name__}")
    return data


def load(cls: type[T], data: Mapping, source: str | Path | None = None, prefix: str = "") -> T:
    """Decode ``data`` into the record ``cls``, validating every key (``prefix``: where ``data`` sits)."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{_where(source, prefix)}: expected a mapping, got {data!r}")
    try:
        return msgspec.convert(data, cls)
    except msgspec.ValidationError as exc:
        raise ConfigError(explain(str(exc), cls, data, source, prefix)) from None


# ------------------------------------------------------------------ msgspec's error, in the file's terms
_AT = re.compile(r"(?s)(.*?) - at `(key` in `)?\$(.*)`")
_TOKEN = re.compile(r"\.([^.\[]+)|\[(\d+)\]")
_MISSING = object()


def explain(msg: str, cls: type, data: Any, source: str | Path | None = None, prefix: str = "") -> str:
    """``Expected `int` <= 10 - at `$.n_cavs``` -> ``FILE: key 'n_cavs': value 11 out of range (<= 10)``."""
    m = _AT.fullmatch(msg)
    text, in_key, path = (m.group(1), bool(m.group(2)), m.group(3)) if m else (msg, False, "")
    tokens = [name if name else int(index) for name, index in _TOKEN.findall(path)]
    key = _dotted([prefix] if prefix else [], tokens)
    value, tp = _walk(data, tokens), _type_at(cls, tokens)
    if (u := re.match(r"Object contains unknown field `(.+)`", text)) or \
            (in_key and (u := re.match(r"Invalid enum value '(.+)'", text))):
        name = u.group(1)
        sub = value.get(name, _MISSING) if isinstance(value, Mapping) else _MISSING
        known = _known_keys(tp)
        got = f" (value {sub!r})" if sub is not _MISSING else ""
        return f"{_where(source, _dotted([key] if key else [], [name]))}: unknown key{got}; known keys: {known}"
    if r := re.match(r"Object missing required field `(.+)`", text):
        return f"{_where(source, _dotted([key] if key else [], [r.group(1)]))}: required key is missing"
    if text.startswith("Invalid enum value"):
        return f"{_where(source, key)}: value {value!r} is not one of {list(typing.get_args(_bare(tp)))}"
    if c := re.fullmatch(r"Expected `(\w+)` ([<>]=? .+)", text):
        return f"{_where(source, key)}: value {value!r} out of range ({c.group(1)} {c.group(2)})"
    if e := re.fullmatch(r"Expected `(.+?)`, got `(.+?)`", text):
        return f"{_where(source, key)}: value {value!r}: expected {_plain(e.group(1))}, got {e.group(2)}"
    if text.startswith("Expected"):
        return f"{_where(source, key)}: value {value!r}: {text[0].lower()}{text[1:]}"
    return f"{_where(source, key)}: {text}"  # a validate() message: it names its own keys


def _plain(name: str) -> str:
    return {"object": "a mapping", "array": "a list", "bool": "true/false"}.get(name, name)


def _dotted(head: list, tokens: list) -> str:
    out = ".".join(str(h) for h in head if h != "")
    for t in tokens:
        out = f"{out}[{t}]" if isinstance(t, int) else (f"{out}.{t}" if out else str(t))
    return out


def _walk(data: Any, tokens: list) -> Any:
    for t in tokens:
        if isinstance(t, int) and isinstance(data, (list, tuple)) and t < len(data):
            data = data[t]
        elif isinstance(data, Mapping) and t in data:
            data = data[t]
        else:
            return None
    return data


def _bare(tp: Any) -> Any:
    """``Annotated[X, ...]`` -> X; ``X | None`` -> X (the first record type of a union, else its first member)."""
    while True:
        origin = typing.get_origin(tp)
        if origin is Annotated:
            tp = typing.get_args(tp)[0]
        elif origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            tp = next((a for a in args if isinstance(a, type) and issubclass(a, msgspec.Struct)), args[0])
        else:
            return tp


def _type_at(cls: Any, tokens: list) -> Any:
    tp = cls
    for t in tokens:
        tp = _bare(tp)
        if isinstance(tp, type) and issubclass(tp, msgspec.Struct):
            tp = next((f.type for f in msgspec.structs.fields(tp) if f.name == t), Any)
        else:
            args = typing.get_args(tp)
            if typing.get_origin(tp) is dict:
                tp = args[1] if args else Any
            elif typing.get_origin(tp) is tuple and args and args[-1] is not Ellipsis and isinstance(t, int):
                tp = args[t] if t < len(args) else Any
            else:
                tp = args[0] if args else Any
    return _bare(tp)


def _known_keys(tp: Any) -> list[str]:
    if isinstance(tp, type) and issubclass(tp, msgspec.Struct):
        return sorted(f.name for f in msgspec.structs.fields(tp))
    if typing.get_origin(tp) is dict and typing.get_args(tp):
        return sorted(map(str, typing.get_args(_bare(typing.get_args(tp)[0]))))
    return []


def deep_merge(base: Mapping, override: Mapping) -> dict:
    """Recursively merge ``override`` into a copy of ``base`` (mappings merge, others replace)."""
    out = dict(base)
    for k, v in override.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = v
    return out
