"""The command line: one subcommand per command module, options added lazily where they
need heavy imports (``mavplan plan --help`` imports no planner)."""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable

from mavplan import __version__
from mavplan.cli.batch import cmd_batch
from mavplan.cli.check import add_check_parser
from mavplan.cli.common import add_param_options
from mavplan.cli.download import cmd_download
from mavplan.cli.plan import cmd_plan
from mavplan.cli.show import cmd_show
from mavplan.cli.sim import _sim_arguments, cmd_sim
from mavplan.cli.upload import cmd_upload


def _positive_seconds(text: str) -> float:
    """argparse type: a finite number of seconds > 0."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: give a finite number of seconds > 0")
    return value


def _lazy_choice(module: str, table: str) -> Callable[[str], str]:
    """An argparse ``type`` accepting the names of ``module.table``, imported when a value is
    given (so that ``--help`` does not import the planner to list them): ``--algorithm``
    (:data:`mavplan.pipeline.ALGORITHMS`), ``--quality``
    (:data:`mavplan.planning.anytime.QUALITIES`)."""

    def check(value: str) -> str:
        names = getattr(importlib.import_module(module), table)
        if value not in names:
            listed = ", ".join(repr(name) for name in names)
            raise argparse.ArgumentTypeError(f"invalid choice: {value!r} (choose from {listed})")
        return value

    return check


class _LazyArgumentsParser(argparse.ArgumentParser):
    """A subcommand's parser whose options are added on first use (parsing or help), so that
    ``mavplan plan --help`` does not import what ``mavplan sim`` needs."""

    def __init__(self, *args, populate=None, **kwargs):
        super().__init__(*args, **kwargs)
        self._populate = populate

    def _ensure_arguments(self) -> None:
        if self._populate is not None:
            populate, self._populate = self._populate, None
            populate(self)

    def parse_known_args(self, args=None, namespace=None):
        self._ensure_arguments()
        return super().parse_known_args(args, namespace)

    def format_help(self) -> str:
        self._ensure_arguments()
        return super().format_help()

    def format_usage(self) -> str:
        self._ensure_arguments()
        return super().format_usage()


def _add_plan(sub) -> None:
    """``mavplan plan``."""
    from mavplan.outputs import FORMATS

    p = sub.add_parser("plan", help="plan a scenario and write OUTDIR/<name>.plan and .waypoints")
    p.add_argument("scenario", help="scenario file (.yaml, .yml or .json)")
    p.add_argument(
        "-o", "--output", required=True, metavar="OUTDIR", help="directory for the files"
    )
    p.add_argument("--seed", type=int, help="RRT seed (overrides planner.seed)")
    p.add_argument(
        "--algorithm",
        type=_lazy_choice("mavplan.pipeline", "ALGORITHMS"),
        metavar="NAME",
        help="search algorithm, e.g. multi-rrt (the paper's), rrt, rrt-dijkstra "
        "(default: planner.algorithm)",
    )
    p.add_argument(
        "--quality",
        type=_lazy_choice("mavplan.planning.anytime", "QUALITIES"),
        metavar="LEVEL",
        help="fast (one search), balanced or best (more searches, the shortest path kept; "
        "slower) (default: planner.quality)",
    )
    p.add_argument(
        "--formats",
        default="plan,waypoints",
        metavar="LIST",
        help="comma-separated files to write: " + ", ".join(FORMATS) + " (default: plan,waypoints)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_plan)


def _add_show(sub) -> None:
    """``mavplan show``."""
    p = sub.add_parser("show", help="draw a .plan or .waypoints file (PNG, HTML, GeoJSON or KML)")
    p.add_argument("file", help="a .plan or .waypoints file, from mavplan or any ground station")
    p.add_argument(
        "-o",
        "--output",
        metavar="FILE",
        help="FILE.png, .html, .geojson or .kml (default: the mission file's name + .png)",
    )
    p.add_argument(
        "--items",
        action="store_true",
        help="list the items instead of drawing them: seq, command, frame, latitude, "
        "longitude, relative and AMSL altitude, hold, speed",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_show)


def _link_arguments(p: argparse.ArgumentParser, connect_required: bool) -> None:
    """The options of the commands that talk to a vehicle (upload, download)."""
    p.add_argument(
        "--connect",
        required=connect_required,
        metavar="URL",
        help="pymavlink connection string: udpin:127.0.0.1:14550, udpout:HOST:PORT, "
        "tcp:127.0.0.1:5760, or a serial device such as /dev/ttyUSB0",
    )
    p.add_argument("--baud", type=int, default=57600, help="serial baud rate (default 57600)")
    p.add_argument("--source-system", type=int, default=255, help="our MAVLink system id (255)")
    p.add_argument(
        "--source-component",
        type=int,
        default=190,
        help="our component id (190, MISSIONPLANNER)",
    )
    p.add_argument(
        "--signing-key",
        metavar="FILE_OR_PASSPHRASE",
        help="MAVLink 2 signing: a file holding the 32-byte key (raw, hex or a passphrase line), "
        "or a passphrase hashed as MAVProxy does (visible in the process list: prefer a file)",
    )
    p.add_argument(
        "--heartbeat-timeout",
        type=_positive_seconds,
        default=10.0,
        metavar="S",
        help="seconds to wait for the vehicle (default %(default)s)",
    )
    p.add_argument(
        "--slow-link",
        action="store_true",
        help="longer time-outs and more retries, for slow or lossy telemetry radios",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def _add_upload(sub) -> None:
    """``mavplan upload``."""
    from mavplan.vehicles import AUTOPILOTS, FRAMES

    p = sub.add_parser(
        "upload",
        help="upload a .plan, .waypoints or scenario file (mission, fence, rally), then verify",
    )
    p.add_argument("file", help=".plan, .waypoints, or a scenario (planned first)")
    _link_arguments(p, connect_required=False)
    p.add_argument(
        "--sim", action="store_true", help="upload to a simulated vehicle started in-process"
    )
    p.add_argument("--no-verify", action="store_true", help="skip reading the parts back")
    p.add_argument(
        "--only",
        choices=("mission", "fence", "rally"),
        help="send only this part (default: the mission, then its fence and rally points)",
    )
    p.add_argument(
        "--enable-fence",
        action="store_true",
        help="after the fence upload, set the parameters that make the vehicle act on it "
        "(ArduPilot FENCE_ENABLE=1 and FENCE_TYPE bit 4; PX4 GF_ACTION=2 Hold when it is 0)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="upload despite a frame/autopilot mismatch, a flying vehicle, a vehicle home more "
        "than 1 km from the planned home, or an empty mission (which clears the vehicle's)",
    )
    p.add_argument("--seed", type=int, help="RRT seed when FILE is a scenario")
    p.add_argument(
        "-o", "--output", metavar="OUTDIR", help="also write the planned files (scenario FILE)"
    )
    p.add_argument(
        "--frame", choices=sorted(FRAMES), help="frame of a .waypoints file (it has none)"
    )
    p.add_argument("--autopilot", choices=sorted(AUTOPILOTS), help="autopilot of a .waypoints file")
    add_param_options(p)
    p.set_defaults(func=cmd_upload)



def _add_check(sub) -> None:
    """``mavplan check``."""
    from mavplan.vehicles import AUTOPILOTS, FRAMES

    add_check_parser(sub, _link_arguments, frames=sorted(FRAMES), autopilots=sorted(AUTOPILOTS))


def _add_download(sub) -> None:
    """``mavplan download``."""
    p = sub.add_parser(
        "download",
        help="read the vehicle's mission, fence and rally points into a .plan "
        "(a .waypoints holds the mission only)",
    )
    _link_arguments(p, connect_required=True)
    p.add_argument("-o", "--output", required=True, metavar="FILE", help=".plan or .waypoints")
    p.set_defaults(func=cmd_download)


def _add_batch(sub) -> None:
    """``mavplan batch``."""
    from mavplan.outputs import FORMATS

    p = sub.add_parser("batch", help="plan many missions on Dask, with resume")
    p.add_argument("manifest", help="a folder of scenario files, or a JSON Lines manifest")
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="OUTDIR",
        help="OUTDIR/NAME/ and OUTDIR/batch.jsonl",
    )
    p.add_argument(
        "--workers", type=int, metavar="N", help="local worker processes (default: the cores)"
    )
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://HOST:PORT"
    )
    p.add_argument(
        "--formats",
        default="plan,waypoints",
        metavar="LIST",
        help="comma-separated files to write: " + ", ".join(FORMATS) + " (default: plan,waypoints)",
    )
    p.add_argument(
        "--retry-failed", action="store_true", help="plan again the missions whose exit was not 0"
    )
    p.add_argument("--json", action="store_true", help="print one JSON summary object on stdout")
    p.set_defaults(func=cmd_batch)


def _add_sim(sub) -> None:
    """``mavplan sim`` (its options are added when it is the command)."""
    p = sub.add_parser(
        "sim",
        populate=_sim_arguments,
        help="run the simulated vehicle (for dry runs and tests)",
        description="A simulated PX4 or ArduPilot multirotor speaking the MAVLink mission "
        "protocol, with seeded link faults and scripted failures. Ctrl-C stops it.",
    )
    p.set_defaults(func=cmd_sim, json=False)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mavplan",
        description="Obstacle-avoiding 3D MAVLink missions for PX4 and ArduPilot multirotors.",
    )
    parser.add_argument("--version", action="version", version=f"mavplan {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log details on stderr")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_LazyArgumentsParser)
    for add in (_add_plan, _add_show, _add_upload, _add_check, _add_download, _add_batch, _add_sim):
        add(sub)
    for p in sub.choices.values():
        # -v after the subcommand too; SUPPRESS keeps a -v given before it.
        p.add_argument(
            "-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
            help="log details on stderr (and, for plan, print the planning stages)",
        )  # fmt: skip
    return parser
