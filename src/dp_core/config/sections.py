"""Reading YAML files as checked sections: each value typed, each error naming the file, the key and the reason.

A :class:`Section` remembers which keys were read; :meth:`Section.done` makes
every other key an error, so that a misspelt key is never silently ignored.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import yaml

from ..errors import ConfigError

MISSING = object()


class Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1.0e4`` as a float, as YAML 1.2 does (PyYAML's 1.1 resolver needs ``1.0e+4``)."""


Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


class Section:
    """A mapping read key by key; :meth:`done` rejects whatever was not read."""

    def __init__(self, data: Any, file: Path, path: str = ""):
        if not isinstance(data, dict):
            raise ConfigError(f"expected a mapping, got {type(data).__name__}", file=str(file), key=path or None)
        self.data = data
        self.file = file
        self.path = path
        self.seen: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str | None, reason: str) -> ConfigError:
        return ConfigError(reason, file=str(self.file), key=self.key(name) if name else (self.path or None))

    def raw(self, name: str, default: Any = MISSING) -> Any:
        self.seen.add(name)
        if name not in self.data:
            if default is MISSING:
                raise self.error(name, "required key is missing")
            return default
        return self.data[name]

    def number(
        self, name: str, default: Any = MISSING, *, positive: bool = False, minimum: float | None = None
    ) -> float:
        value = self.raw(name, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(name, f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.error(name, f"must be finite, got {value}")
        if positive and not value > 0.0:
            raise self.error(name, f"must be > 0, got {value}")
        if minimum is not None and value < minimum:
            raise self.error(name, f"must be >= {minimum}, got {value}")
        return value

    def integer(self, name: str, default: Any = MISSING, *, minimum: int = 1) -> int:
        value = self.raw(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"must be an integer, got {value!r}")
        if value < minimum:
            raise self.error(name, f"must be >= {minimum}, got {value}")
        return value

    def boolean(self, name: str, default: Any = MISSING) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"must be true or false, got {value!r}")
        return value

    def string(self, name: str, default: Any = MISSING) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str) or not value:
            raise self.error(name, f"must be a non-empty string, got {value!r}")
        return value

    def section(self, name: str, default: Any = MISSING) -> Section:
        return Section(self.raw(name, default), self.file, self.key(name))

    def items(self, name: str, default: Any = MISSING) -> list[Section]:
        value = self.raw(name, default)
        if not isinstance(value, list):
            raise self.error(name, f"must be a list, got {type(value).__name__}")
        return [Section(item, self.file, f"{self.key(name)}[{i}]") for i, item in enumerate(value)]

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.seen)
        if unknown:
            raise self.error(unknown[0], f"unknown key (known keys here: {', '.join(sorted(self.seen))})")


def read_section(path: Path) -> Section:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read file: {exc.strerror}", file=str(path)) from None
    try:
        data = yaml.load(text, Loader=Loader)
    except yaml.YAMLError as exc:
        raise ConfigError(f"invalid YAML: {exc}", file=str(path)) from None
    return Section(data if data is not None else {}, path)


def rekey(exc: ConfigError, section: Section) -> ConfigError:
    """Attach the file and the section path to an error raised by a core constructor."""
    key = exc.key
    if section.path and key:
        key = f"{section.path}.{key}"
    return ConfigError(exc.reason, file=str(section.file), key=key or section.path or None)
