"""``mavplan sim``: run the simulated vehicle (its options need :mod:`mavplan.sim`, so they are
added only when ``sim`` is the command)."""

from __future__ import annotations

import argparse
import sys

from mavplan.cli.common import _flag_names, _library_type, _read_signing_key, log
from mavplan.errors import InputError


def cmd_sim(args: argparse.Namespace) -> dict:
    from mavplan.dialects import BY_NAME
    from mavplan.link.connection import check_url
    from mavplan.sim import DEFAULT_HOME, SimVehicle
    from mavplan.sim.params import parameter_problem

    with _flag_names():
        check_url(args.connect)
    key = _read_signing_key(args)
    parameters: dict[str, float] = {}
    for name, value in args.param:
        problem = parameter_problem(BY_NAME[args.autopilot], name, value)
        if problem is None and name in parameters:
            problem = "given twice"
        if problem is not None:
            raise InputError("--param", "", f"{name}={value:g}: {problem}")
        parameters[name] = value
    mission_only = args.no_fence_support or args.ignore_fence_requests

    def on_upload(mission_type: int, held: int) -> None:
        kind = {0: "a mission", 1: "a geofence", 2: "rally points"}.get(mission_type, "items")
        log.info("received %s: the vehicle now holds %d items", kind, held)

    try:
        sim = SimVehicle(
            args.connect,
            frame=args.frame,
            autopilot=args.autopilot,
            capacity=args.capacity,
            faults=args.faults,
            seed=args.seed,
            signing_key=key,
            require_signing=key is not None,
            baud=args.baud,
            home=args.home,
            on_upload=on_upload,
            parameters=parameters,
            mission_types=(0,) if mission_only else (0, 1, 2),
            ignore_unsupported_types=args.ignore_fence_requests,
            speedup=args.speedup,
        )
    except ValueError as exc:
        raise InputError("mavplan sim", "", str(exc)) from None
    try:  # bind the port first: "simulated ... on URL" is said only of a vehicle that runs
        sim.open()
    except OSError as exc:
        raise InputError("--connect", "", f"{args.connect!r}: cannot open: {exc}") from None
    home = sim.home if args.home is None else args.home
    where = "ArduPilot SITL's default field" if home == DEFAULT_HOME else "--home"
    print(
        f"simulated {args.autopilot} {args.frame} on {args.connect}, home "
        f"{home.lat_deg:.7f}, {home.lon_deg:.7f}, {home.alt_amsl_m:g} m AMSL ({where}); "
        "Ctrl-C stops it",
        file=sys.stderr,
    )
    if mission_only:
        answer = "no answer" if args.ignore_fence_requests else "MAV_MISSION_UNSUPPORTED"
        print(f"it keeps the mission only: fence and rally get {answer}", file=sys.stderr)
    if parameters:
        values = ", ".join(f"{k} {sim.parameter(k):g}" for k in parameters)
        print(f"its parameters: {values} (the others at the SITL defaults)", file=sys.stderr)
    if args.speedup != 1:
        print(f"it flies {args.speedup:g} times faster than real time", file=sys.stderr)
    try:
        sim.run_forever()
    except OSError as exc:
        raise InputError("--connect", "", f"{args.connect!r}: cannot open: {exc}") from None
    except KeyboardInterrupt:
        pass
    return {"status": "ok"}


def _item_count(text: str) -> int:
    """argparse type: a number of mission items >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of items") from None
    if not 0 <= value <= 0xFFFF:
        raise argparse.ArgumentTypeError(f"{value}: give a number of items from 0 to 65535")
    return value


def _sim_arguments(p: argparse.ArgumentParser) -> None:
    """``mavplan sim``'s options. They need :mod:`mavplan.sim` (pymavlink's mavutil, numpy),
    so they are added only when ``sim`` is the command (see :class:`_LazyArgumentsParser`)."""
    from mavplan.sim import DEFAULT_HOME, FaultConfig, ScriptedFailure, parse_home
    from mavplan.vehicles import AUTOPILOTS, FRAMES

    p.add_argument(
        "--connect",
        required=True,
        metavar="URL",
        help="where the vehicle talks, e.g. udpout:127.0.0.1:14550",
    )
    p.add_argument(
        "--frame", choices=sorted(FRAMES), default="quad", help="frame (default %(default)s)"
    )
    p.add_argument(
        "--autopilot",
        choices=sorted(AUTOPILOTS),
        default="px4",
        help="autopilot whose mission protocol it speaks (default %(default)s)",
    )
    p.add_argument(
        "--home",
        type=_library_type(parse_home),
        metavar="LAT,LON,ALT",
        help="its home, degrees and metres AMSL: use the planned home of the mission you will "
        f"upload (default {DEFAULT_HOME.lat_deg},{DEFAULT_HOME.lon_deg},"
        f"{DEFAULT_HOME.alt_amsl_m}, ArduPilot SITL's field)",
    )
    p.add_argument("--baud", type=int, default=57600, help="serial baud rate (default 57600)")
    p.add_argument(
        "--capacity",
        type=_item_count,
        metavar="N",
        help="mission capacity in items, NO_SPACE beyond (default: the autopilot's, px4 2000, "
        "ardupilot 700)",
    )
    p.add_argument(
        "--faults",
        type=_library_type(FaultConfig.from_spec),
        metavar="SPEC",
        help="comma-separated faults: loss=P, loss_up=P, loss_down=P, dup=P, reorder=P "
        "(probabilities 0-1), delay=S, script=NAME, ack=MAV_MISSION_RESULT; "
        "script names: " + ", ".join(f.value for f in ScriptedFailure),
    )
    p.add_argument(
        "--seed", type=int, default=0, help="seed of the injected faults (default %(default)s)"
    )
    p.add_argument(
        "--signing-key",
        metavar="FILE_OR_PASSPHRASE",
        help="require MAVLink 2 signing with this key (a key file or a passphrase)",
    )
    p.add_argument(
        "--param",
        type=_parameter_setting,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="start with this parameter value instead of the autopilot's SITL default "
        "(repeatable), e.g. MIS_OPTIONS=4, GRIP_ENABLE=1, FENCE_ENABLE=1 (ardupilot) or "
        "PD_GRIPPER_EN=1, GF_ACTION=3 (px4); the simulated flight obeys them",
    )
    p.add_argument(
        "--speedup",
        type=_positive_factor,
        default=1.0,
        metavar="N",
        help="fly N times faster than real time, as SITL's --speedup (default 1)",
    )
    support = p.add_mutually_exclusive_group()
    support.add_argument(
        "--no-fence-support",
        action="store_true",
        help="keep the flight mission only: fence and rally transfers are refused with "
        "MAV_MISSION_UNSUPPORTED",
    )
    support.add_argument(
        "--ignore-fence-requests",
        action="store_true",
        help="keep the flight mission only and never answer fence or rally messages, as an "
        "old mission-only vehicle",
    )


def _positive_factor(text: str) -> float:
    """argparse type: a speed-up factor, a finite number > 0 (at most 1000)."""
    import math

    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0 < value <= 1000):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number in (0, 1000]")
    return value


def _parameter_setting(text: str) -> tuple[str, float]:
    """argparse type: ``NAME=VALUE`` (a parameter id and a number)."""
    import math

    name, sep, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not sep or not name.strip() or not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE, e.g. FENCE_ENABLE=1")
    return name.strip(), number
