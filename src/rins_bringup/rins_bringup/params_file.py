"""
Read ROS 2 ``--params-file`` YAML the way rcl does, for the batch runner and the launcher.

A params file maps node names to ``ros__parameters``; the wildcard sections ``/**`` (and
``/**/<node>``) apply to every node (or to that node in any namespace). Nested mappings
under ``ros__parameters`` are flattened with dots, as rcl does.
"""

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from rins_core.params import ConfigError
from rins_core.yaml_text import load_yaml

WILDCARD = '/**'


def _flatten(prefix: str, values: Mapping[str, Any], out: dict[str, Any]) -> None:
    for key, value in values.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            _flatten(name + '.', value, out)
        else:
            out[name] = value


def parse_params_document(doc: Any, *, source: str) -> dict[str, dict[str, Any]]:
    """
    Parameters per node name from a parsed params-file document.

    Wildcard sections are returned under the key ``'/**'``; use :func:`node_params` to get
    one node's effective parameters.

    Raises
    ------
    ConfigError
        If the document does not have the params-file structure, naming the offending key.
    """
    if doc is None:
        return {}
    if not isinstance(doc, Mapping):
        raise ConfigError(f'{source}: expected a mapping of node names to ros__parameters')
    result: dict[str, dict[str, Any]] = {}
    for node, section in doc.items():
        if not isinstance(section, Mapping) or 'ros__parameters' not in section:
            raise ConfigError(f'{source}: {node}: expected a mapping with ros__parameters')
        params = section['ros__parameters'] or {}
        if not isinstance(params, Mapping):
            raise ConfigError(f'{source}: {node}.ros__parameters: expected a mapping')
        flat: dict[str, Any] = {}
        _flatten('', params, flat)
        key = str(node).lstrip('/') if not str(node).startswith(WILDCARD) else str(node)
        if key.startswith(WILDCARD + '/'):
            key = key[len(WILDCARD) + 1:]
        result.setdefault(key, {}).update(flat)
    return result


def load_params_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Parse the params file at ``path``; see :func:`parse_params_document`."""
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as exc:
        raise ConfigError(f'--config = {str(path)!r}: cannot read: {exc}') from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f'--config = {str(path)!r}: not a UTF-8 text file ({exc.reason} at '
                          f'byte {exc.start}); allowed: a params YAML file') from exc
    try:
        doc = load_yaml(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f'--config = {str(path)!r}: not valid YAML: {exc}') from exc
    return parse_params_document(doc, source=str(path))


def node_params(sections: Mapping[str, Mapping[str, Any]], node: str) -> dict[str, Any]:
    """Effective parameters of ``node``: the wildcard section overlaid by the node's own."""
    return {**sections.get(WILDCARD, {}), **sections.get(node, {})}
