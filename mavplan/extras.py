"""Optional features and the extra that installs each: a clear error, not an ImportError.

The core (planning, the mission files, the link) needs only the base dependencies; pictures
and maps need the ``plot`` extra, ``mavplan batch`` the ``batch`` extra (``pyproject.toml``;
``all`` installs every one). A feature whose library is missing refuses with exit status 2
and the command that installs it, before anything is written.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from mavplan.errors import InputError

__all__ = ["MissingExtraError", "require"]


class MissingExtraError(InputError):
    """An optional feature whose library is not installed (exit status 2).

    Attributes:
        module: the missing module (``matplotlib``).
        extra: the extra that installs it (``plot``): ``pip install "mavplan[plot]"``.
    """

    def __init__(self, feature: str, module: str, extra: str):
        self.module = module
        self.extra = extra
        super().__init__(
            feature,
            "",
            f"needs {module}, which is not installed: pip install \"mavplan[{extra}]\" "
            f'(or "mavplan[all]" for every optional feature)',
        )

    def fields(self):
        return {**super().fields(), "module": self.module, "extra": self.extra}


def require(module: str, *, extra: str, feature: str) -> ModuleType:
    """Import ``module`` for ``feature``, or refuse naming the extra that installs it.

    >>> require("json", extra="plot", feature="a test").__name__
    'json'

    Raises:
        MissingExtraError: the module cannot be imported.
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingExtraError(feature, module, extra) from None
