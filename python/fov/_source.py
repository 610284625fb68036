"""Arguments that are either TOML text or the path of a .toml file."""

from __future__ import annotations

import os
from typing import Union

from ._fov import FovError

Source = Union[str, bytes, bytearray, "os.PathLike[str]"]


def _not_utf8(where: str, e: UnicodeDecodeError) -> str:
    return f"{where}: not UTF-8 text (byte {e.object[e.start]:#04x} at offset {e.start})"


def as_text(text_or_path: Source, what: str, error: type[FovError] = FovError) -> str:
    """The argument as a string: path-likes through ``os.fspath``, bytes decoded as UTF-8."""
    if not isinstance(text_or_path, (bytes, bytearray, memoryview)):
        text_or_path = os.fspath(text_or_path)
        if isinstance(text_or_path, str):
            return text_or_path
    try:
        return bytes(text_or_path).decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(_not_utf8(f"<bytes>: cannot read the {what}", e)) from None


def read_source(
    text_or_path: Source, what: str, error: type[FovError] = FovError
) -> tuple[str, str | None]:
    """Returns (TOML text, the file's path or None when the argument was text itself).

    A single line that ends in ``.toml`` or names an existing file is a path; ``what`` names the
    kind of file in the error when it cannot be read. Bytes are decoded as UTF-8 first. A file
    or bytes that are not UTF-8 text raise ``error`` naming the file, like every other read error.
    """
    text = as_text(text_or_path, what, error)
    if "\n" not in text and (text.endswith(".toml") or os.path.exists(text)):
        try:
            with open(text, "rb") as f:
                data = f.read()
        except (OSError, ValueError) as e:
            raise error(f"{text}: cannot read the {what} file: {e}") from None
        try:
            return data.decode("utf-8"), text
        except UnicodeDecodeError as e:
            raise error(_not_utf8(f"{text}: cannot read the {what} file", e)) from None
    return text, None
