"""Small file helpers shared by the loaders."""

from __future__ import annotations

import contextlib
import os
import tomllib
from pathlib import Path
from typing import Any


def read_toml(path: Path, error: type[Exception]) -> dict[str, Any]:
    """Parse a TOML file; a missing or malformed file raises ``error`` naming the path."""
    if not path.exists():
        raise error(f"file not found: {path}")
    if path.is_dir():
        raise error(f"{path} is a folder, not a TOML file")
    try:
        text = path.read_text(encoding="utf-8-sig")  # a UTF-8 byte-order mark is accepted
    except UnicodeDecodeError as exc:
        raise error(
            f"{path}: not a text file (UTF-8 decoding failed at byte {exc.start})"
        ) from None
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror or exc})") from None
    if _bracket_depth(text) > PARSE_DEPTH:  # refused before the parser recurses that deep
        raise error(f"{path}: not valid TOML here (arrays or tables nested too deeply)")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise error(f"{path}: not valid TOML here (arrays or tables nested too deeply)") from None
    if _depth(data) > MAX_DEPTH:
        raise error(f"{path}: tables or arrays nested more than {MAX_DEPTH} deep")
    return data


MAX_DEPTH = 32
"""The deepest nesting of tables and arrays a rotorlab file may have (a scenario needs 6)."""
PARSE_DEPTH = 150
"""Inline arrays/tables nested deeper than this are refused before parsing: the parser
recurses per level, and the RecursionError of a 5,000-deep file, caught, could still surface
from a finaliser as "Exception ignored in sys.unraisablehook" on stderr (seen once in CI)."""


def _bracket_depth(text: str) -> int:
    """The deepest nesting of ``[`` / ``{`` outside strings and comments (a cheap scan)."""
    depth = top = 0
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif ch in "\"'":
            quote = ch * 3 if text.startswith(ch * 3, i) else ch
            j = i + len(quote)
            while j < n and not text.startswith(quote, j):
                j += 2 if (ch == '"' and text[j] == "\\") else 1
            i = j + len(quote)
            continue
        elif ch in "[{":
            depth += 1
            top = max(top, depth)
        elif ch in "]}":
            depth -= 1
        i += 1
    return top


def _depth(obj: Any, level: int = 0) -> int:
    if level > MAX_DEPTH:
        return level
    if isinstance(obj, dict):
        return max((_depth(v, level + 1) for v in obj.values()), default=level + 1)
    if isinstance(obj, list):
        return max((_depth(v, level + 1) for v in obj), default=level + 1)
    return level


def os_reason(exc: OSError) -> str:
    """A file-system error's reason in words (``no space left on device``, ...)."""
    return os.strerror(exc.errno).lower() if exc.errno else (str(exc) or type(exc).__name__)


class WriteError(ValueError):
    """A file could not be written whole; the message names the path and the reason
    (e.g. ``no space left on device``). Nothing partial is left under the path."""

    def __init__(self, path: Path, reason: str) -> None:
        super().__init__(f"{path}: cannot write it: {reason} (nothing partial was left)")
        self.path, self.reason = path, reason


def write_whole(path: Path, data: bytes | memoryview | str) -> Path:
    """Write ``data`` to ``path`` whole or not at all: into a temporary file beside it,
    renamed into place. A full disk, a read-only folder or any other file-system error
    removes the temporary file and raises :class:`WriteError` naming ``path``; an earlier
    file at ``path`` is left as it was."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    try:
        with open(tmp, "wb") as f:
            f.write(raw)
        tmp.replace(path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise WriteError(path, os_reason(exc)) from None
    return path
