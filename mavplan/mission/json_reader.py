"""What the readers of a ``.plan`` file's parsed JSON share: every problem is a
:class:`~mavplan.errors.MissionFileError` naming the file and the key path."""

from __future__ import annotations

from typing import Any, TypeVar

from mavplan.errors import MissionFileError
from mavplan.validation import json_type_name

T = TypeVar("T")


class JsonReader:
    """Typed look-ups into parsed JSON raising MissionFileError(source, key path, problem)."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, key_path: str, problem: str) -> MissionFileError:
        return MissionFileError(self.source, key_path, problem)

    def typed(self, value: Any, kind: type[T], what: str, path: str) -> T:
        """``value`` when it is a ``kind`` (``what``: "an object", ...), else the error."""
        if not isinstance(value, kind):
            raise self.fail(path, f"must be {what}, not {json_type_name(value)}")
        return value

    def is_number(self, value: Any, path: str) -> None:
        """Refuse a value that is not a JSON number (a boolean is not one)."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(path, f"must be a number, not {json_type_name(value)}")
