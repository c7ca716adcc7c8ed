"""Small file helpers shared by the loaders."""

from __future__ import annotations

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
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"{path}: not a text file (UTF-8 decoding failed at byte {exc.start})"
        ) from None
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None
