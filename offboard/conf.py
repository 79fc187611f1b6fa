"""Strict YAML → typed dataclass loading, layered sources and ``--set`` overrides.

Every configuration object of the project (vehicles, controllers, scenarios) is a frozen dataclass
built by :func:`build`. The loader is strict on purpose: an unknown key, a missing key, a value of
the wrong type or out of range is a :class:`ConfigError` that names the dotted key *and* the file
(or ``--set``) it came from, so a typo never silently falls back to a default.

Sources are layered with :class:`Layers`: later layers override earlier ones key by key (mappings are
merged recursively, everything else — lists included — is replaced), and each leaf remembers which
source set it. Range checks are declared on fields with ``field(metadata=bounds(gt=0))``.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import importlib.resources
import math
import re
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypeVar, Union, get_args, get_origin

import yaml

T = TypeVar("T")


def _config_dir() -> Path:
    """The folder of the YAML defaults: the package ``offboard._config``, which is ``config/`` at the
    repository root mapped into the installed package (pyproject.toml, setup.py), found through the
    import system, so an editable install and a wheel both find it."""
    try:
        root = importlib.resources.files("offboard._config")
    except ModuleNotFoundError:
        # An editable install made before config/ was mapped, or a checkout put on sys.path by hand:
        # the checkout's own folder (a wheel always has the package). tests/test_wheel.py checks the
        # package is what an install finds.
        checkout = Path(__file__).resolve().parent.parent / "config"
        if (checkout / "__init__.py").is_file():
            return checkout
        raise ImportError("offboard's YAML defaults (the package offboard._config) are missing: reinstall "
                          "offboard (pip install . or pip install -e .)") from None
    if not isinstance(root, Path):  # e.g. imported from a zip: the loaders read files
        raise ImportError(f"offboard._config is not a folder on disk ({root!r}): install offboard unpacked")
    return root


#: Root of the project's YAML defaults (``config/`` in the repository, ``offboard/_config/`` installed).
CONFIG_DIR = _config_dir()


class ConfigError(ValueError):
    """A configuration problem, with the dotted key and the source that caused it."""


def bounds(*, gt: float | None = None, ge: float | None = None, lt: float | None = None,
           le: float | None = None) -> dict[str, float]:
    """Field metadata declaring a numeric range, checked by :func:`build`."""
    return {k: v for k, v in (("gt", gt), ("ge", ge), ("lt", lt), ("le", le)) if v is not None}


def config_file(folder: str, name_or_path: str, what: str) -> Path:
    """Resolve a name under ``config/<folder>/`` (``quad-x`` → ``config/vehicles/quad-x.yaml``) or a path."""
    if name_or_path.endswith((".yaml", ".yml")) or "/" in name_or_path:
        return Path(name_or_path)
    path = CONFIG_DIR / folder / f"{name_or_path}.yaml"
    if not path.exists():
        known = sorted(p.stem for p in (CONFIG_DIR / folder).glob("*.yaml"))
        raise ConfigError(f"{what} {name_or_path!r}: no file {path} (known: {', '.join(known)})")
    return path


def read_text(path: str | Path, error: type[ValueError] = ConfigError, what: str = "file") -> str:
    """The UTF-8 text of *path*; a missing or unreadable file or one that is not UTF-8 is an *error* naming it."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{p}: {what} not found") from None
    except OSError as exc:
        raise error(f"{p}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not UTF-8 text: {exc.reason} at byte {exc.start}") from None


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from *path*; a missing file, bad syntax or a non-mapping is a ConfigError."""
    p = Path(path)
    text = read_text(p)
    key = (str(p), text)
    data = _PARSED.get(key, _MISSING)
    if data is _MISSING:
        data = _safe_load(text, str(p))
        if len(_PARSED) >= _PARSED_MAX:
            _PARSED.clear()
        _PARSED[key] = data
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping at the top level, got {type(data).__name__}")
    return copy.deepcopy(data)  # the caller's own tree: layers merge into what they read


#: Parsed YAML by (path, text): a process that loads the same files for every flight (a HIL run, a
#: campaign) parses each once; the text is the key, so an edited file is parsed again.
_PARSED: dict[tuple[str, str], Any] = {}
_PARSED_MAX = 256
_MISSING = object()


def parse_set(expr: str) -> tuple[list[str], Any]:
    """Parse one ``dotted.key=VALUE`` override; VALUE is YAML (``2.5``, ``[1, 2]``, ``{kind: x}``)."""
    key, sep, raw = expr.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise ConfigError(f"--set {expr!r}: expected dotted.key=VALUE")
    value = _safe_load(raw, f"--set {expr!r}: VALUE") if raw.strip() else None
    return key.split("."), value


#: Deepest nesting of lists / mappings accepted in a configuration (a self-referencing YAML alias
#: is infinitely deep).
MAX_DEPTH = 64


def _safe_load(text: str, where: str) -> Any:
    """``yaml.safe_load`` whose every failure is a ConfigError (PyYAML raises ValueError for a bad
    date such as ``2001-13-01``, RecursionError for very deep nesting), and whose result is a tree."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{where}: invalid YAML: {exc}") from None
    except (ValueError, RecursionError) as exc:
        raise ConfigError(f"{where}: invalid YAML: {type(exc).__name__}: {exc}") from None
    _check_depth(data, where)
    return data


def _check_depth(value: Any, where: str, depth: int = 0) -> None:
    if isinstance(value, dict | list):
        if depth >= MAX_DEPTH:
            raise ConfigError(f"{where}: nested more than {MAX_DEPTH} levels deep (or a self-referencing alias)")
        for v in value.values() if isinstance(value, dict) else value:
            _check_depth(v, where, depth + 1)


@dataclass
class Layers:
    """Configuration mappings merged in order, remembering the source of every key."""

    data: dict[str, Any] = field(default_factory=dict)
    origin: dict[str, str] = field(default_factory=dict)

    def add(self, mapping: Mapping[str, Any], source: str, prefix: tuple[str, ...] = ()) -> Layers:
        """Merge *mapping* (from *source*) at the dotted position *prefix*."""
        target = self.data
        for part in prefix:
            nxt = target.get(part)
            if not isinstance(nxt, dict):
                nxt = {}
                target[part] = nxt
            target = nxt
        self._merge(target, mapping, source, prefix)
        return self

    def add_file(self, path: str | Path, prefix: tuple[str, ...] = ()) -> Layers:
        return self.add(read_yaml(path), str(path), prefix)

    def add_sets(self, exprs: list[str] | tuple[str, ...]) -> Layers:
        for expr in exprs:
            keys, value = parse_set(expr)
            if isinstance(value, dict):
                self.add(value, f"--set {expr}", tuple(keys))
            else:
                self.add({keys[-1]: value}, f"--set {expr}", tuple(keys[:-1]))
        return self

    def get(self, dotted: str, default: Any = None) -> Any:
        node: Any = self.data
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                return default
            node = node[part]
        return node

    def source_of(self, dotted: str) -> str:
        """The source that set *dotted* (or the nearest parent), for error messages."""
        parts = re.sub(r"\[\d+\]", "", dotted).split(".")
        while parts:
            key = ".".join(parts)
            if key in self.origin:
                return self.origin[key]
            parts.pop()
        return "configuration"

    def _merge(self, target: dict[str, Any], mapping: Mapping[str, Any], source: str,
               prefix: tuple[str, ...]) -> None:
        if not isinstance(mapping, Mapping):
            raise ConfigError(f"{source}: {'.'.join(prefix) or 'top level'}: expected a mapping")
        for key, value in mapping.items():
            if not isinstance(key, str):
                raise ConfigError(f"{source}: {'.'.join((*prefix, str(key)))}: keys must be strings")
            path = (*prefix, key)
            dotted = ".".join(path)
            if isinstance(value, Mapping) and isinstance(target.get(key), dict):
                self._merge(target[key], value, source, path)
            else:
                target[key] = _plain(value)
                # Forget provenance of anything this replaces, then record the new leaf.
                for old in [k for k in self.origin if k == dotted or k.startswith(dotted + ".")]:
                    del self.origin[old]
                self.origin[dotted] = source


def _plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def build(cls: type[T], data: Any, layers: Layers | None = None, path: str = "") -> T:
    """Build dataclass *cls* from *data*, strictly (see module docstring)."""
    return typing.cast(T, _convert(cls, data, path, layers or Layers()))


def _where(path: str, layers: Layers) -> str:
    return f"{layers.source_of(path)}: {path or 'top level'}"


def _convert(tp: Any, value: Any, path: str, layers: Layers, meta: Mapping[str, Any] | None = None) -> Any:
    origin = get_origin(tp)
    if origin is Union or origin is types.UnionType:
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        non_none = [a for a in args if a is not type(None)]
        tagged = [a for a in non_none if dataclasses.is_dataclass(a) and _kind_of(a) is not None]
        if tagged and len(tagged) == len(non_none):
            return _convert_tagged(tagged, value, path, layers)
        errors = []
        for arg in non_none:
            try:
                return _convert(arg, value, path, layers, meta)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if len(errors) == 1 else f"{_where(path, layers)}: {value!r} fits none of "
                          f"{[getattr(a, '__name__', str(a)) for a in non_none]}")
    if value is None:
        raise ConfigError(f"{_where(path, layers)}: a value is required (got null)")
    if origin is Literal:
        choices = get_args(tp)
        if value not in choices:
            raise ConfigError(f"{_where(path, layers)}: {value!r} is not one of {list(choices)}")
        return value
    if dataclasses.is_dataclass(tp):
        return _convert_dataclass(typing.cast(type, tp), value, path, layers)
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{_where(path, layers)}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{path}[{i}]", layers, meta) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{_where(path, layers)}: expected {len(args)} values, got {len(value)}")
        return tuple(_convert(a, v, f"{path}[{i}]", layers, meta) for i, (a, v) in enumerate(zip(args, value)))
    if origin is list:
        (arg,) = get_args(tp)
        if not isinstance(value, list):
            raise ConfigError(f"{_where(path, layers)}: expected a list, got {value!r}")
        return [_convert(arg, v, f"{path}[{i}]", layers, meta) for i, v in enumerate(value)]
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{_where(path, layers)}: expected true or false, got {value!r}")
        return value
    if tp is float or tp is int:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{_where(path, layers)}: expected a number, got {value!r}")
        if tp is int and not (isinstance(value, int) or float(value).is_integer()):
            raise ConfigError(f"{_where(path, layers)}: expected a whole number, got {value!r}")
        try:
            number = tp(value)
        except OverflowError:  # an integer beyond a float's range
            raise ConfigError(f"{_where(path, layers)}: must be finite, got {value!r}") from None
        if not math.isfinite(number):
            raise ConfigError(f"{_where(path, layers)}: must be finite, got {value!r}")
        _check_bounds(number, meta or {}, path, layers)
        return number
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{_where(path, layers)}: expected a string, got {value!r}")
        return value
    raise TypeError(f"unsupported config type {tp!r} at {path}")  # a programming error, not user input


def _check_bounds(number: float, meta: Mapping[str, Any], path: str, layers: Layers) -> None:
    checks = (("gt", lambda a, b: a > b, ">"), ("ge", lambda a, b: a >= b, ">="),
              ("lt", lambda a, b: a < b, "<"), ("le", lambda a, b: a <= b, "<="))
    for key, ok, sym in checks:
        if key in meta and not ok(number, meta[key]):
            raise ConfigError(f"{_where(path, layers)}: must be {sym} {meta[key]}, got {number}")


def _kind_of(cls: type) -> str | None:
    hints = typing.get_type_hints(cls)
    kind = hints.get("kind")
    if kind is not None and get_origin(kind) is Literal:
        return typing.cast(str, get_args(kind)[0])
    return None


def _convert_tagged(classes: list[type], value: Any, path: str, layers: Layers) -> Any:
    by_kind: dict[str, type] = {}
    for cls in classes:
        for k in get_args(typing.get_type_hints(cls)["kind"]):
            by_kind[k] = cls
    if not isinstance(value, Mapping) or "kind" not in value:
        raise ConfigError(f"{_where(path, layers)}: expected a mapping with 'kind' (one of {sorted(by_kind)})")
    kind = value["kind"]
    if kind not in by_kind:
        raise ConfigError(f"{_where(path + '.kind', layers)}: unknown kind {kind!r}; expected one of "
                          f"{sorted(by_kind)}")
    return _convert_dataclass(by_kind[kind], value, path, layers)


def _convert_dataclass(cls: type, value: Any, path: str, layers: Layers) -> Any:
    if not isinstance(value, Mapping):
        raise ConfigError(f"{_where(path, layers)}: expected a mapping, got {value!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for key in value:
        if key not in fields:
            sub = f"{path}.{key}" if path else str(key)
            close = difflib.get_close_matches(str(key), list(fields), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else f" (known keys: {', '.join(fields)})"
            raise ConfigError(f"{_where(sub, layers)}: unknown key {key!r}{hint}")
    kwargs = {}
    for name, f in fields.items():
        sub = f"{path}.{name}" if path else name
        if name not in value:
            if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING:
                continue
            raise ConfigError(f"{_where(path, layers)}: missing key {name!r}")
        kwargs[name] = _convert(hints[name], value[name], sub, layers, f.metadata)
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:  # __post_init__ cross-field checks
        raise ConfigError(f"{_where(path, layers)}: {exc}") from None


def to_plain(obj: Any) -> Any:
    """A dataclass tree as plain YAML/JSON-able data (the *resolved* configuration, for logs)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, list | tuple):
        return [to_plain(v) for v in obj]
    return obj
