"""Files: atomic writes (a crash or a full disk never leaves a half-written file, CONTRACT.md)
and the one guarded reader every loader of the project uses.

Reading: :func:`read_text_limited` refuses what is not a regular file, larger than a limit, or
not UTF-8; :func:`parse_json_limited` and :func:`parse_toml_limited` parse it and refuse, each
as one :class:`planner.errors.InputError` line naming the file, where and the rule, what would
otherwise escape as another exception or mislead later:

- nesting deeper than :data:`MAX_NESTING_DEPTH` (Python's parsers raise RecursionError on deep
  nesting, and code walking a parsed tree recursively would);
- an integer outside the signed 64-bit range (TOML 1.0 requires refusing it; in JSON, an int
  of thousands of digits raises ValueError in the parser, and one of a few hundred digits
  OverflowError in ``float()``);
- a NUL character in any key or string (no field of ours may hold one, and a name with a NUL
  breaks every file-system call it reaches).

Non-finite numbers (JSON's ``NaN``/``Infinity`` and ``1e400``, TOML's ``nan``/``inf``) are
parsed and left to the loaders, which refuse them field by field, naming the field.

The limits: :data:`MAX_INPUT_BYTES` (64 MiB) holds the largest file the project writes that a
loader reads back: a .plan of the most items MISSION_COUNT can announce (65535) is 37 MB, a
trajectory of the most slots (5000) 1.0 MB (both measured on files written by the project's
writers). :data:`MAX_NESTING_DEPTH` (32) is 5x the deepest file the project writes (a .plan
item's params: depth 5).
"""

from __future__ import annotations

import json
import os
import re
import tempfile
import tomllib
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from .errors import InputError

__all__ = [
    "atomic_path", "atomic_write_bytes", "atomic_write_text",
    "MAX_INPUT_BYTES", "MAX_NESTING_DEPTH", "INT64_MAX",
    "read_text_limited", "parse_json_limited", "parse_toml_limited", "check_parsed",
]

MAX_INPUT_BYTES = 64 * 2**20
"""Largest file a loader reads [bytes] (module docstring)."""

MAX_NESTING_DEPTH = 32
"""Deepest nesting of tables/arrays a loader accepts (module docstring)."""

INT64_MAX = 2**63 - 1
"""Largest integer a loaded file may hold (TOML 1.0's range; JSON follows it)."""


#: An atomic write's temporary file: ``.NAME.PID.XXXXXXXX.tmp``, PID the writing process.
_TEMPORARY = re.compile(r"^\..+\.(\d+)\.[A-Za-z0-9_]{8}\.tmp$")


def _remove_stale_temporaries(directory: Path) -> None:
    """Remove the atomic-write temporaries in ``directory`` whose writing process is gone (one
    killed mid-write, SIGKILL or power loss, cannot remove its own); a live writer's are kept."""
    try:
        names = os.listdir(directory)
    except OSError:
        return
    for name in names:
        m = _TEMPORARY.match(name)
        if m is None or int(m.group(1)) == os.getpid():
            continue
        try:
            os.kill(int(m.group(1)), 0)
            continue  # that process runs (or another with its pid): keep its file
        except ProcessLookupError:
            pass
        except (PermissionError, OverflowError):
            continue
        try:
            (directory / name).unlink()
        except OSError:
            pass


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary file beside ``path`` for a writer that needs a file name (e.g. a library's
    ``save(filename)``). When the block ends normally the file is fsynced and renamed onto
    ``path``; when it raises, the temporary file is removed and ``path`` is left as it was.
    The temporary file is named ``.NAME.PID.XXXXXXXX.tmp``; the next write into the same
    directory removes those of writers that were killed (:func:`_remove_stale_temporaries`)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_temporaries(target.parent)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, fsync it, then rename it into place."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)


def atomic_write_text(path: str | Path, text: str) -> None:
    """UTF-8 text version of :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"))


# -- guarded reading ---------------------------------------------------------------------------
def read_text_limited(path: str | Path, source: str, error: type[InputError] = InputError, *,
                      max_bytes: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of the regular file ``path``, at most ``max_bytes`` bytes.

    ``source`` starts every message (e.g. ``"trajectory file 'x.json'"``); ``error`` is the
    loader's :class:`InputError` subclass. Raises it for a missing path, a directory or other
    non-regular file (a FIFO would block, ``/dev/zero`` never ends), an unreadable file, one
    larger than ``max_bytes`` (read no further than that), or bytes that are not UTF-8.
    """
    p = Path(path)
    try:
        if not p.exists():
            raise error(f"{source}: not found")
        if not p.is_file():
            raise error(f"{source}: not a regular file")
        with open(p, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except (OSError, ValueError) as exc:   # permissions, a NUL in the path, a name too long
        raise error(f"{source}: cannot be read ({exc})") from None
    if len(data) > max_bytes:
        raise error(f"{source}: larger than the limit of {max_bytes} bytes ({max_bytes / 2**20:g} MiB) a loader reads")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{source}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None


def check_parsed(value: Any, source: str, error: type[InputError] = InputError, *,
                 max_depth: int = MAX_NESTING_DEPTH) -> Any:
    """``value`` (a parsed JSON or TOML tree) unchanged, or ``error`` naming the first place that
    breaks a rule: nesting deeper than ``max_depth``, an integer outside int64, a NUL in a key
    or string. Non-finite floats are left to the loaders, field by field (TOML has ``inf`` and
    ``nan`` literals). Iterative, so any depth is safe to check."""
    stack: list[tuple[Any, str, int]] = [(value, "", 1)]
    while stack:
        node, where, depth = stack.pop()
        at = f" at '{where}'" if where else ""
        if isinstance(node, (dict, list)):
            if depth > max_depth:
                raise error(f"{source}: nested deeper than {max_depth} levels{at} (no file of uavrelay nests so deep)")
            items = node.items() if isinstance(node, dict) else enumerate(node)
            for key, child in items:
                if isinstance(key, str) and "\0" in key:
                    raise error(f"{source}: key {key!r}{at} holds a NUL character")
                name = f"{where}[{key}]" if isinstance(node, list) else (f"{where}.{key}" if where else str(key))
                stack.append((child, name, depth + 1))
        elif isinstance(node, bool):
            continue
        elif isinstance(node, int):
            if abs(node) > INT64_MAX:
                digits = len(str(abs(node))) if abs(node) < 10**4000 else "thousands of"
                raise error(f"{source}: integer{at} with {digits} digits is outside the 64-bit range (|n| <= {INT64_MAX})")
        elif isinstance(node, str):
            if "\0" in node:
                raise error(f"{source}: value{at} = {node!r} holds a NUL character")
    return value


def _json_int(text: str) -> int:
    # Python refuses ints of more than 4300 digits with a ValueError; refuse anything beyond
    # int64 here first, with the rule (a 20-digit literal cannot exceed int64 by much).
    if len(text.lstrip("-")) > 19:
        raise _JsonNumberError(f"integer {text[:24]}{'...' if len(text) > 24 else ''} ({len(text.lstrip('-'))} digits) "
                               f"is outside the 64-bit range (|n| <= {INT64_MAX})")
    return int(text)


class _JsonNumberError(Exception):
    """Raised inside json.loads by the number hooks; turned into the loader's InputError."""


def parse_json_limited(text: str, source: str, error: type[InputError] = InputError, *,
                       max_depth: int = MAX_NESTING_DEPTH) -> Any:
    """``json.loads(text)`` with the rules of the module docstring; ``error`` (prefixed
    ``source``, with the line and column where JSON says where) for any breach."""
    try:
        value = json.loads(text, parse_int=_json_int)
    except json.JSONDecodeError as exc:
        raise error(f"{source}: line {exc.lineno} column {exc.colno}: not valid JSON: {exc.msg}") from None
    except _JsonNumberError as exc:
        raise error(f"{source}: {exc}") from None
    except RecursionError:
        raise error(f"{source}: nested deeper than {max_depth} levels (too deep for the JSON parser)") from None
    except ValueError as exc:   # anything else json refuses outside JSONDecodeError
        raise error(f"{source}: not valid JSON: {exc}") from None
    return check_parsed(value, source, error, max_depth=max_depth)


def parse_toml_limited(text: str, source: str, error: type[InputError] = InputError, *,
                       max_depth: int = MAX_NESTING_DEPTH) -> dict[str, Any]:
    """``tomllib.loads(text)`` with the rules of the module docstring; ``error`` (prefixed
    ``source``) for invalid TOML or any breach."""
    try:
        value = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{source}: nested deeper than {max_depth} levels (too deep for the TOML parser)") from None
    except ValueError as exc:   # e.g. an integer of more than 4300 digits
        raise error(f"{source}: not valid TOML: {str(exc).split(';')[0]}") from None
    return check_parsed(value, source, error, max_depth=max_depth)
