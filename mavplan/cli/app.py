"""Running one command: logging to stderr, the exit statuses of the contract, ``--json`` errors,
quiet exit when the reader of stdout went away."""

from __future__ import annotations

import contextlib
import logging
import os
import sys

from mavplan.cli.common import _emit_json, _Interrupted, _status_name, log
from mavplan.cli.parser import build_parser
from mavplan.errors import MavplanError


def _setup_logging(verbose: bool) -> None:
    """Logs of every mavplan module go to the current stderr, never to stdout."""
    root = logging.getLogger("mavplan")
    for handler in [h for h in root.handlers if getattr(h, "_mavplan_cli", False)]:
        root.removeHandler(handler)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("mavplan: %(message)s"))
    handler._mavplan_cli = True  # type: ignore[attr-defined]  # marks the handler as ours
    root.addHandler(handler)
    root.setLevel(logging.DEBUG if verbose else logging.INFO)
    root.propagate = False


#: Exit status when the reader of stdout went away (``mavplan plan ... | head -1``): 128 +
#: SIGPIPE (13), what the shell reports for cat, grep or ls stopped by the signal.
EXIT_BROKEN_PIPE = 128 + 13


def _stdout_broken() -> bool:
    """Whether stdout is a pipe whose reader has gone (poll reports POLLERR on its write end).

    A BrokenPipeError from a socket (the link) is not this: it is an error like any other.
    """
    import select

    try:
        fd = sys.stdout.fileno()
        poller = select.poll()
        poller.register(fd, select.POLLOUT)
        events = poller.poll(0)
    except (AttributeError, ValueError, OSError):
        return False
    return any(event & select.POLLERR for _, event in events)


def main(argv: list[str] | None = None) -> int:
    """Run one command; the exit status of the contract (``EXIT_BROKEN_PIPE`` on EPIPE)."""
    try:
        status = _main(argv)
        sys.stdout.flush()  # a closed pipe shows here, not as a traceback at interpreter exit
        return status
    except BrokenPipeError:
        if not _stdout_broken():
            raise
        # Quiet, as Unix tools are: point stdout at /dev/null so that the interpreter's own
        # flush at exit finds nothing to complain about.
        with contextlib.suppress(OSError, ValueError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _setup_logging(args.verbose)
    try:
        summary = args.func(args)
    except MavplanError as error:
        log.error("%s", error)
        if getattr(args, "json", False):
            _emit_json(
                {
                    "status": _status_name(error),
                    "error": str(error),
                    "exit_status": error.exit_status,
                    **(error.details() if hasattr(error, "details") else {}),
                }
            )
        return error.exit_status
    except (KeyboardInterrupt, _Interrupted) as error:
        message = str(error) if isinstance(error, _Interrupted) else "interrupted"
        log.error("%s", message)
        if getattr(args, "json", False):
            _emit_json({"status": "interrupted", "error": message, "exit_status": 1})
        return 1
    except Exception as error:  # the contract's "anything else": exit 1, with the reason
        if isinstance(error, BrokenPipeError) and _stdout_broken():
            raise
        log.error("unexpected error: %s: %s", type(error).__name__, error)
        if args.verbose:
            raise
        if getattr(args, "json", False):
            _emit_json(
                {"status": "error", "error": f"{type(error).__name__}: {error}", "exit_status": 1}
            )
        return 1
    if getattr(args, "json", False):
        _emit_json(summary)
    return getattr(args, "exit_status", 0)  # batch: the largest exit among its missions
