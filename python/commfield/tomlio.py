"""Reading and writing TOML: one reader of "a path or TOML text", one value formatter.

:func:`read_toml` decides whether a source names a file or holds TOML text, reads and
parses it, and reports the file's directory (against which relative paths inside the
file are resolved). :func:`toml_value` writes one value (a scalar or a list) as TOML.
Scenarios (:meth:`commfield.scenario.Scenario.from_toml`) and sweep files
(:func:`commfield.sweep.load_sweep`) both read through here. This module imports
nothing else of commfield.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any, NamedTuple

__all__ = ["TomlSource", "is_toml_path", "read_toml", "toml_value"]


class TomlSource(NamedTuple):
    """What :func:`read_toml` read: the parsed tables, the text and the file it came from."""

    data: dict[str, Any]
    text: str
    path: Path | None  # the file read; None for TOML text

    @property
    def base_dir(self) -> Path | None:
        """The directory of the file read (None for TOML text)."""
        return None if self.path is None else self.path.resolve().parent


def is_toml_path(source: object, *, one_line_is_path: bool = False) -> bool:
    """Whether ``source`` names a file rather than holding TOML text.

    A ``PathLike`` is a path. A string is TOML text if it spans lines or holds ``=``;
    a one-line string without ``=`` is a path when ``one_line_is_path``, else only when
    it ends in ``.toml`` or names an existing file (so ``""`` is empty TOML text).
    """
    if isinstance(source, os.PathLike):
        return True
    if not isinstance(source, str) or "\n" in source or "=" in source:
        return False
    return one_line_is_path or source.endswith(".toml") or Path(source).is_file()


def read_toml(
    source: str | os.PathLike[str],
    *,
    what: str = "scenario",
    caller: str = "from_toml",
    accepts: str = "a path or TOML text",
    parse_error: str = "{what} TOML does not parse: {err}",
    one_line_is_path: bool = False,
) -> TomlSource:
    """Read a TOML file path or TOML text (see :func:`is_toml_path`).

    Parameters
    ----------
    source : path or str
        A file path or TOML text.
    what : str
        What the file holds, for messages: "cannot read {what} file ...".
    caller : str
        Who asked, for the message on a source of the wrong type.
    accepts : str
        What the caller accepts, for that message.
    parse_error : str
        The message when the text does not parse (``{what}`` and ``{err}`` are filled).
    one_line_is_path : bool
        Take every one-line string without ``=`` as a path.

    Raises
    ------
    ValueError
        The file cannot be read, the source is neither a path nor a string, or the text
        is not TOML.
    """
    path: Path | None = None
    if is_toml_path(source, one_line_is_path=one_line_is_path):
        path = Path(source)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as err:
            raise ValueError(f"cannot read {what} file {str(path)!r}: {err.strerror}") from None
    elif isinstance(source, str):
        text = source
    else:
        raise ValueError(f"{caller} needs {accepts}, got {type(source).__name__}")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(parse_error.format(what=what, err=err)) from None
    return TomlSource(data, text, path)


def _toml_string(s: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped."""
    out = ['"']
    for ch in s:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch in "\b\t\n\f\r":
            out.append({"\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _toml_key(k: str) -> str:
    """A TOML key: bare when it is only letters, digits, ``_`` and ``-``, else quoted."""
    bare = k and all(c.isascii() and (c.isalnum() or c in "_-") for c in k)
    return k if bare else _toml_string(k)


def toml_value(v: Any) -> str:
    """One value as TOML: a bool, int, float (always with a point or exponent), str, list or
    table (an inline table, ``{key = value, ...}``; keys quoted unless bare).

    Raises
    ------
    ValueError
        For any other type.
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        r = repr(v)
        return r if any(c in r for c in ".en") else r + ".0"
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        items = (f"{_toml_key(str(k))} = {toml_value(x)}" for k, x in v.items())
        return "{" + ", ".join(items) + "}"
    raise ValueError(f"cannot write {v!r} as TOML")
