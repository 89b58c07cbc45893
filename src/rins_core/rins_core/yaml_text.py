"""
YAML documents as rins reads them: safe, and a key given twice is an error.

PyYAML's own loader keeps the last of two equal keys silently, so a typo that repeats a
parameter (two ``rate_hz`` lines, one of them forgotten) would change a run unnoticed.
"""

from typing import Any

import yaml


class DuplicateKeyError(yaml.YAMLError):
    """A mapping with the same key twice; the message names the key and both lines."""


class _UniqueKeyLoader(yaml.SafeLoader):
    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            line = key_node.start_mark.line + 1
            if key in seen:
                raise DuplicateKeyError(f'key {key!r} appears twice (lines {seen[key]} and '
                                        f'{line}); allowed: each key once per mapping')
            seen[key] = line
        return super().construct_mapping(node, deep=deep)


def load_yaml(text: str) -> Any:
    """
    Parse one YAML document (safe types only).

    Raises
    ------
    yaml.YAMLError
        For invalid YAML, and :class:`DuplicateKeyError` for a repeated key.
    """
    return yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader: safe types only
