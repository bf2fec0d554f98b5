"""Reading configuration files: YAML mappings, ``extends`` inheritance, validation messages.

The only module besides :mod:`hil.config` that opens a configuration file; every problem is
a :class:`bus.errors.ConfigError` naming the file, the field and what was expected.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from bus.errors import ConfigError


def read_yaml(path: Path) -> dict[str, Any]:
    """The mapping at the top of a YAML file ({} for an empty file)."""
    try:
        text = path.read_text()
    except OSError as e:
        raise ConfigError(f"{path}: cannot read ({e.strerror}); check the path") from e
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from e
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def format_validation_error(path: Path | str, err: ValidationError) -> str:
    """A pydantic error as lines ``<field.path>: <what> (got <value>)`` under the file name."""
    lines = [f"{path}: {err.error_count()} invalid field(s)"]
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "<root>"
        got = e.get("input")
        got_s = repr(got) if not isinstance(got, dict) else "a mapping"
        lines.append(f"  {loc}: {e['msg']} (got {got_s[:80]})")
    return "\n".join(lines)


DISCRIMINATORS = ("controller",)
"""Keys that pick a member of a discriminated union (``pc.controller``): a mapping that names
another member than the base's replaces the base's mapping instead of merging into it."""


def deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``over`` merged into ``base``: mappings merge key by key (unless they name another
    member of a union, :data:`DISCRIMINATORS`), lists and scalars replace."""
    out = dict(base)
    for k, v in over.items():
        b = out.get(k)
        if isinstance(v, dict) and isinstance(b, dict) and not _other_member(b, v):
            out[k] = deep_merge(b, v)
        else:
            out[k] = v
    return out


def _other_member(base: dict[str, Any], over: dict[str, Any]) -> bool:
    return any(d in base and d in over and base[d] != over[d] for d in DISCRIMINATORS)


def read_with_extends(path: Path, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The file's mapping, merged over the file it ``extends`` (recursively). The paths under
    ``files:`` are made absolute, relative to the file that names them."""
    p = path.resolve()
    if p in _seen:
        raise ConfigError(f"{path}: 'extends' loops back to itself via {[str(s) for s in _seen]}")
    data = read_yaml(path)
    files = data.get("files")
    if isinstance(files, dict):
        data["files"] = {
            k: str((path.parent / v).resolve()) if isinstance(v, str) else v
            for k, v in files.items()
        }
    parent = data.pop("extends", None)
    if parent is None:
        return data
    if not isinstance(parent, str):
        raise ConfigError(f"{path}: extends: expected a file name, got {parent!r}")
    base = read_with_extends(path.parent / parent, (*_seen, p))
    return deep_merge(base, data)
