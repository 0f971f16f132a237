"""Reading input files as bytes, text, TOML and JSON; writing strict JSON.

Design note
-----------
Idea
    Every reader of the toolkit (models, property files, policies, missions,
    consumption models, scenarios, proof certificates, check certificates)
    gets its file through these helpers, so that a malformed or hostile file
    ends as one readable line naming the file, and the line or byte where
    possible, raised as the caller's :class:`~verifier.errors.VerifierError`
    subclass (exit code 2 in the CLI), never as a Python traceback.  The
    cases, each refused with its own message:

    * the file cannot be read: missing, no permission, a directory, a symbolic
      link loop, a name holding a NUL byte, or not a regular file (a FIFO or a
      device such as ``/dev/zero`` would block or never end: only regular
      files are read).  Paths named inside files are made absolute with
      :func:`verifier.paths.resolved`, which never raises (``Path.resolve``
      raises on a symbolic link loop), so that the read says what is wrong;
    * larger than ``max_bytes`` (default :data:`MAX_FILE_BYTES`);
    * not UTF-8: the message gives the byte offset and the line of the first
      bad byte.  A leading byte-order mark (``utf-8-sig``, as some editors on
      Windows write) is accepted and dropped;
    * TOML (:func:`parse_toml`): syntax errors with their line; an integer
      literal over Python's int-string conversion limit (4300 digits), whose
      ``ValueError`` ``tomllib`` lets through; nesting deeper than the parser's
      recursion allows (``a = [[[[...]]]]``); a float that is not finite --
      ``inf``, ``nan``, or an overflowing literal such as ``1e999`` -- since no
      input of the toolkit needs one;
    * JSON (:func:`load_json`): the same, ``NaN``/``Infinity`` included.

    A reader passes its error class as ``error``: any callable taking
    ``(reason, *, file, line)``, by default :class:`~verifier.errors.InputError`
    (a :class:`~verifier.errors.ModelError`).

Writing
    :func:`json_dumps` is :func:`json.dumps` with ``allow_nan=False``: the tool
    never writes ``Infinity`` or ``NaN``, which are not JSON and which strict
    readers reject.  A non-finite number in a document is a
    :class:`~verifier.errors.VerifierError` naming where it is.

Limitations
    The line of a TOML number found to be non-finite or too long is the first
    line holding that literal (``tomllib`` keeps no positions).
"""

from __future__ import annotations

import codecs
import errno
import json
import math
import os
import re
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import InputError, VerifierError
from ..paths import exists, is_file, resolved  # re-exported: the readers' path tests

__all__ = [
    "MAX_FILE_BYTES",
    "resolved",
    "is_file",
    "exists",
    "read_bytes",
    "decode_text",
    "read_text",
    "parse_toml",
    "load_toml",
    "parse_json",
    "load_json",
    "json_dumps",
    "message_error",
    "table_line",
    "key_line",
    "type_name",
]

#: Largest input file read (bytes).  The largest Waters benchmark is under
#: 400 KB and the largest proof certificate of the repository under 10 KB;
#: the bound only keeps a wrong file (a disk image, a log) from exhausting memory.
MAX_FILE_BYTES = 256 << 20

ErrorFactory = Callable[..., Exception]

_OS_REASONS = {
    errno.ENOENT: "no such file",
    errno.EISDIR: "is a directory, not a file",
    errno.ELOOP: "too many levels of symbolic links (a symbolic link loop?)",
    errno.EACCES: "permission denied",
    errno.ENOTDIR: "a component of the path is not a directory",
    errno.ENAMETOOLONG: "file name too long",
}


def _os_reason(exc: OSError) -> str:
    return _OS_REASONS.get(exc.errno, exc.strerror or str(exc))


def read_bytes(path: str | Path, what: str = "file", *, error: ErrorFactory = InputError,
               max_bytes: int = MAX_FILE_BYTES) -> bytes:
    """The content of the regular file ``path``.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file is, for messages (``"mission file"``).
    error : callable
        ``error(reason, file=..., line=...)`` makes the exception raised.
    max_bytes : int
        Larger files are refused.

    Raises
    ------
    Exception made by ``error``
        Unreadable, not a regular file, or too large.
    """
    path = str(path)
    if "\x00" in path:
        raise error(f"cannot read {what}: the file name holds a NUL byte", file=path.replace("\x00", "\\0"), line=None)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise error(f"cannot read {what}: {_os_reason(exc)}", file=path, line=None) from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise error(f"cannot read {what}: is a directory, not a file", file=path, line=None)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"cannot read {what}: not a regular file (a FIFO, socket or device)", file=path, line=None)
        if st.st_size > max_bytes:
            raise error(f"{what} is {st.st_size:,} bytes: larger than the limit of {max_bytes:,} bytes", file=path, line=None)
        chunks = []
        total = 0
        while True:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            total += len(chunk)
            if total > max_bytes:
                raise error(f"{what} is larger than the limit of {max_bytes:,} bytes", file=path, line=None)
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as exc:
        raise error(f"cannot read {what}: {_os_reason(exc)}", file=path, line=None) from None
    finally:
        os.close(fd)


def decode_text(data: bytes, path: str | Path | None, what: str = "file", *, error: ErrorFactory = InputError) -> str:
    """``data`` decoded as UTF-8 (a leading byte-order mark dropped).

    Raises
    ------
    Exception made by ``error``
        Not valid UTF-8: the reason names the byte offset and the line.
    """
    skip = len(codecs.BOM_UTF8) if data.startswith(codecs.BOM_UTF8) else 0
    try:
        return data[skip:].decode("utf-8")
    except UnicodeDecodeError as exc:
        at = exc.start + skip
        line = data.count(b"\n", 0, at) + 1
        raise error(
            f"{what} is not valid UTF-8 text: byte 0x{data[at]:02x} at offset {at} ({exc.reason})",
            file=None if path is None else str(path), line=line,
        ) from None


def read_text(path: str | Path, what: str = "file", *, error: ErrorFactory = InputError,
              max_bytes: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of the file ``path`` (:func:`read_bytes`, then :func:`decode_text`)."""
    return decode_text(read_bytes(path, what, error=error, max_bytes=max_bytes), path, what, error=error)


# -- TOML ------------------------------------------------------------------------------------------


class _NonFinite(VerifierError):
    def __init__(self, literal: str):
        super().__init__(literal)
        self.literal = literal


def _finite_float(literal: str) -> float:
    v = float(literal)
    if not math.isfinite(v):
        raise _NonFinite(literal)
    return v


def _line_of(text: str, pattern: str) -> int | None:
    m = re.search(pattern, text)
    return None if m is None else text.count("\n", 0, m.start()) + 1


def _long_digits_line(text: str) -> int | None:
    return _line_of(text, r"\d[\d_]{4299,}")


def parse_toml(text: str, path: str | Path | None, what: str = "file", *, error: ErrorFactory = InputError) -> dict:
    """The TOML document ``text`` as a dict; every failure is ``error`` naming the line.

    Raises
    ------
    Exception made by ``error``
        Syntax error, an integer of more than 4300 digits, nesting too deep,
        or a float that is not finite (``inf``, ``nan``, ``1e999``).
    """
    import tomllib  # here, not at import: a model check reads no TOML (start-up, issue 18)

    src = None if path is None else str(path)
    try:
        return tomllib.loads(text, parse_float=_finite_float)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise error(f"malformed TOML: {exc}", file=src, line=int(m.group(1)) if m else None) from None
    except _NonFinite as exc:
        lit = exc.literal
        line = _line_of(text, r"(?<![\w.+-])" + re.escape(lit) + r"(?![\w.])")
        raise error(f"the number {lit[:40]} is not finite (inf, nan and literals that overflow a float are refused)",
                    file=src, line=line) from None
    except RecursionError:
        raise error(f"{what} is nested too deeply (arrays or tables inside each other)", file=src, line=None) from None
    except ValueError as exc:  # int-string conversion limit (tomllib lets it through)
        if "digits" in str(exc):
            raise error("an integer literal is too long (more than 4300 digits)", file=src,
                        line=_long_digits_line(text)) from None
        raise error(f"malformed TOML: {exc}", file=src, line=None) from None


def load_toml(path: str | Path, what: str = "file", *, error: ErrorFactory = InputError) -> tuple[str, dict]:
    """``(text, data)`` of a TOML file (:func:`read_text`, then :func:`parse_toml`)."""
    text = read_text(path, what, error=error)
    return text, parse_toml(text, path, what, error=error)


# -- JSON ------------------------------------------------------------------------------------------


def _no_constant(literal: str):
    raise _NonFinite(literal)


def parse_json(text: str, path: str | Path | None, what: str = "file", *, error: ErrorFactory = InputError) -> Any:
    """The JSON document ``text``; every failure is ``error`` naming the line.

    Raises
    ------
    Exception made by ``error``
        Not JSON, ``NaN``/``Infinity`` or an overflowing number, an integer of
        more than 4300 digits, nesting too deep.
    """
    src = None if path is None else str(path)
    try:
        return json.loads(text, parse_float=_finite_float, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise error(f"not JSON: {exc.msg} (column {exc.colno})", file=src, line=exc.lineno) from None
    except _NonFinite as exc:
        lit = exc.literal
        raise error(f"the number {lit[:40]} is not finite (NaN, Infinity and numbers that overflow a float are refused)",
                    file=src, line=_line_of(text, re.escape(lit))) from None
    except RecursionError:
        raise error(f"{what} is nested too deeply (arrays or objects inside each other)", file=src, line=None) from None
    except ValueError as exc:  # int-string conversion limit
        if "digits" in str(exc):
            raise error("an integer is too long (more than 4300 digits)", file=src,
                        line=_long_digits_line(text)) from None
        raise error(f"not JSON: {exc}", file=src, line=None) from None


def load_json(path: str | Path, what: str = "file", *, error: ErrorFactory = InputError,
              max_bytes: int = MAX_FILE_BYTES) -> Any:
    """The JSON document in the file ``path`` (:func:`read_text`, then :func:`parse_json`)."""
    return parse_json(read_text(path, what, error=error, max_bytes=max_bytes), path, what, error=error)


def _non_finite_at(obj, where: str = "") -> str | None:
    """The path of the first non-finite float in ``obj`` (iteratively), or None."""
    stack = [(obj, where)]
    while stack:
        o, w = stack.pop()
        if isinstance(o, float) and not math.isfinite(o):
            return w or "the document"
        if isinstance(o, dict):
            stack.extend((v, f"{w}.{k}" if w else str(k)) for k, v in reversed(list(o.items())))
        elif isinstance(o, (list, tuple)):
            stack.extend((v, f"{w}[{i}]") for i, v in reversed(list(enumerate(o))))
    return None


def json_dumps(obj, **kw) -> str:
    """:func:`json.dumps` with ``allow_nan=False``.

    Raises
    ------
    VerifierError
        ``obj`` holds ``inf`` or ``nan`` (the message names where).
    """
    try:
        return json.dumps(obj, allow_nan=False, **kw)
    except ValueError as exc:
        at = _non_finite_at(obj)
        if at is None:
            raise
        raise VerifierError(f"cannot write JSON: the value at {at} is not a finite number ({exc})") from None


# -- locating and reporting -----------------------------------------------------------------------


def message_error(cls) -> ErrorFactory:
    """An error factory for an exception class that takes one message: ``FILE:LINE: reason``."""

    def make(reason, *, file=None, line=None):
        where = "" if file is None else f"{file}{'' if line is None else f':{line}'}: "
        return cls(where + reason)

    return make


def table_line(lines: list[str], header: str) -> int | None:
    """The line (from 1) of the first TOML table header ``[header]`` in ``lines``, or None."""
    pat = re.compile(r"\s*\[\s*" + re.escape(header) + r"\s*\]")
    return next((i + 1 for i, ln in enumerate(lines) if pat.match(ln)), None)


def key_line(lines: list[str], start: int | None, key: str) -> int | None:
    """The line of ``key = ...`` in the TOML table whose header is line ``start``.

    ``start`` None: the keys before the first header.  Returns ``start`` when
    the key is not found (``tomllib`` keeps no positions: a line given in a
    message is the best guess this text search makes).
    """
    pat = re.compile(r"\s*" + re.escape(key) + r"\s*=")
    for i in range(start or 0, len(lines)):  # lines[i] is line i + 1: the line after the header first
        if lines[i].lstrip().startswith("["):
            break
        if pat.match(lines[i]):
            return i + 1
    return start


# -- TOML/JSON value types ------------------------------------------------------------------------


def type_name(value) -> str:
    """The TOML/JSON name of the type of ``value`` ("an integer", "an array", ...), for messages."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a float"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (list, tuple)):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    if value is None:
        return "null"
    return "a date or time" if hasattr(value, "isoformat") else type(value).__name__
