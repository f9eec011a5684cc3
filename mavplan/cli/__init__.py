"""The ``mavplan`` command: a thin shell over the Python API, and the only place that prints.

Exit statuses (``README.md``, "Commands"): 0 done; 2 invalid input; 3 no collision-free path within
the limits; 4 link failure; 5 the vehicle refused the mission; 1 anything else.

One module per command (:mod:`~mavplan.cli.plan`, :mod:`~mavplan.cli.show`,
:mod:`~mavplan.cli.upload`, :mod:`~mavplan.cli.download`, :mod:`~mavplan.cli.sim`,
:mod:`~mavplan.cli.batch`), what they share in :mod:`~mavplan.cli.common`, the argument parser
in :mod:`~mavplan.cli.parser` and :func:`main` in :mod:`~mavplan.cli.app`.
"""

from __future__ import annotations

from mavplan.cli.app import EXIT_BROKEN_PIPE, main
from mavplan.cli.batch import cmd_batch
from mavplan.cli.common import (
    SCENARIO_SUFFIXES,
    _free_udp_port,
    _read_signing_key,
)
from mavplan.cli.download import cmd_download
from mavplan.cli.parser import build_parser
from mavplan.cli.plan import cmd_plan
from mavplan.cli.show import cmd_show
from mavplan.cli.sim import cmd_sim
from mavplan.cli.upload import _start_embedded_sim, cmd_upload

__all__ = [
    "EXIT_BROKEN_PIPE",
    "SCENARIO_SUFFIXES",
    "_free_udp_port",
    "_read_signing_key",
    "_start_embedded_sim",
    "build_parser",
    "cmd_batch",
    "cmd_download",
    "cmd_plan",
    "cmd_show",
    "cmd_sim",
    "cmd_upload",
    "main",
]
