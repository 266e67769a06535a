"""YAML files read safely: plain YAML only, each key once per mapping, one-line errors."""

from __future__ import annotations

from pathlib import Path

import yaml

from srl_jax.core.checks import ConfigError

__all__ = ["read_yaml"]


class _DuplicateKey(yaml.YAMLError):
    def __init__(self, key, first: int, second: int):
        super().__init__(f"duplicate key {key!r} at lines {first} and {second}")
        self.key, self.first, self.second = key, first, second


class _UniqueKeyLoader(yaml.SafeLoader):
    """The safe loader, refusing a key given twice in one mapping (YAML keeps the last)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                line = key_node.start_mark.line + 1
                try:
                    if key in seen:
                        raise _DuplicateKey(key, seen[key], line)
                    seen[key] = line
                except TypeError:  # an unhashable key: the base loader says so
                    break
        return super().construct_mapping(node, deep=deep)


def read_yaml(path: Path):
    """Read a YAML file with the safe loader; a bad file raises :class:`ConfigError`.

    A key given twice in one mapping is refused (plain YAML would keep the last).
    """
    try:
        text = path.read_text()
    except OSError as error:
        raise ConfigError(f"{path}: cannot be read: {error.strerror}") from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader
    except _DuplicateKey as error:
        raise ConfigError(
            f"{path}: key {error.key!r} is given twice, at line {error.first} and line "
            f"{error.second}; allowed: each key once per mapping"
        ) from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(error, "problem", None) or type(error).__name__
        raise ConfigError(
            f"{path}: not valid (safe) YAML{where}: {problem} (only plain YAML is allowed: "
            "no python/* tags)"
        ) from None
    return data
