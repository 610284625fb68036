"""Arguments that are either TOML text or the path of a .toml file."""

from __future__ import annotations

import os

from ._fov import FovError


def read_source(text_or_path: str | os.PathLike[str], what: str) -> tuple[str, str | None]:
    """Returns (TOML text, the file's path or None when the argument was text itself).

    A single line that ends in ``.toml`` or names an existing file is a path; ``what`` names the
    kind of file in the error when it cannot be read.
    """
    text = os.fspath(text_or_path)
    if "\n" not in text and (text.endswith(".toml") or os.path.exists(text)):
        try:
            with open(text, encoding="utf-8") as f:
                return f.read(), text
        except OSError as e:
            raise FovError(f"{text}: cannot read the {what} file: {e}") from None
    return text, None
