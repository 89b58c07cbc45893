"""
Resolve a ``scheme`` parameter or option: a built-in name, or a path to a scheme YAML file.

This is the one place that reads scheme files (the core parses text only).
"""

from pathlib import Path

from rins_core.schedule import (
    BUILTIN_SCHEMES,
    Scheme,
    SchemeError,
    builtin_scheme,
    scheme_from_yaml,
)


def load_scheme(spec: str, *, name: str = 'scheme') -> Scheme:
    """
    A built-in scheme by name, or the scheme in the YAML file at path ``spec``.

    Raises
    ------
    SchemeError
        Naming the parameter, its value and what is allowed, or the bad field of the file.
    """
    if spec in BUILTIN_SCHEMES:
        return builtin_scheme(spec)
    path = Path(spec)
    if not path.is_file():
        raise SchemeError(
            f'{name} = {spec!r}: neither a built-in scheme nor a readable file; allowed: '
            + ', '.join(sorted(BUILTIN_SCHEMES)) + ', or a path to a scheme YAML file'
        )
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as exc:
        raise SchemeError(f'{name} = {spec!r}: cannot read the file: {exc}') from exc
    except UnicodeDecodeError as exc:
        raise SchemeError(f'{name} = {spec!r}: not a UTF-8 text file ({exc.reason} at byte '
                          f'{exc.start}); allowed: a scheme YAML file') from exc
    try:
        return scheme_from_yaml(text, source=str(path))
    except SchemeError as exc:
        raise SchemeError(f'{name} = {spec!r}: invalid scheme: {exc}') from exc
