"""A flight judge: what the vehicle did, from its own telemetry, against what the mission meant.

Independent of the planner: it reads the messages the autopilot sent on the harness link
(GLOBAL_POSITION_INT, HEARTBEAT, MISSION_ITEM_REACHED, MISSION_CURRENT, SERVO_OUTPUT_RAW,
STATUSTEXT; ``sitl.Recorder`` records them) and the intent written by the user (the scenario's
stops, goal, end, obstacles and clearance, and the legs as downloaded from the vehicle). The
only product code it uses is the exact geometry (``mavplan.geometry.World`` distances) and the
frame conversion (``mavplan.geodesy.LocalFrame``): neither plans anything.

What it decides (``judge(track, spec)`` -> :class:`Verdict`):

* every stop reached in order (within ``reach_m`` horizontally and ``reach_z_m`` vertically),
  each hold held (time spent there, vehicle clock), the heading held at each stop with one;
* a release seen on the gripper output, at the stop it belongs to (where it happened);
* a ``land: true`` stop landed (on its surface, on the roof when it is one) and continued;
* the flown track's clearance to every obstacle: at least ``clearance - 0.5 m`` everywhere,
  except the landing column onto the surface being landed on (contract section 6);
* the end: landed at the goal, at home (``end: return``) or at the RTL destination;
* the largest cross-track error from the written legs (reported; not a pass criterion).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mavplan.geodesy import LocalFrame
from mavplan.geometry import World

#: How much closer than the clearance the flown track may come (issue 18).
CLEARANCE_SLACK_M = 0.5
#: A heading held at a stop: within this many degrees.
HEADING_TOLERANCE_DEG = 10.0
#: A landing's largest horizontal drift during the descent onto its surface, metres.
LANDING_DRIFT_M = 1.5
#: Landed: within this height of the surface, metres.
LANDED_Z_M = 0.6
#: A hold is held when the vehicle stays this long less than asked at most (seconds).
HOLD_SLACK_S = 1.0


@dataclass(frozen=True)
class StopSpec:
    """One stop as the user wrote it (local metres of the scenario's origin)."""

    position_m: tuple[float, float, float]
    hold_s: float = 0.0
    heading_deg: float | None = None
    release: bool = False
    land: bool = False


@dataclass(frozen=True)
class FlightSpec:
    """What the flight must do.

    Attributes:
        origin: the scenario's origin (the local frame).
        home_m: the home (launch point) in local metres; relative altitudes are above it.
        stops: the stops in order.
        end: ``land`` | ``return`` | ``rtl`` | ``none`` | ``loiter``.
        end_m: where the flight ends (the goal, home, or the RTL destination), on its surface
            for a landing; None for ``none``/``loiter``.
        world: obstacles and clearance (the scenario's, no-fly zones included if wanted).
        legs_m: (n, 3) the written path, local metres, in order (the downloaded nav items),
            plus any modelled return (an RTL climb, line, descent) the caller appends.
        gripper_channel: 1-based servo output of the gripper, or None (no release check).
        reach_m, reach_z_m: how near a stop counts as reached, horizontally and vertically.
        approach_m: height of a landing's approach point above its surface (the column top).
    """

    origin: LocalFrame
    home_m: tuple[float, float, float]
    stops: tuple[StopSpec, ...]
    end: str
    end_m: tuple[float, float, float] | None
    world: World
    legs_m: np.ndarray
    gripper_channel: int | None = None
    reach_m: float = 2.0
    reach_z_m: float = 2.0
    approach_m: float = 5.0


@dataclass
class Track:
    """The vehicle's telemetry, in vehicle time (seconds since its boot)."""

    t_s: np.ndarray  # (n,)
    xyz_m: np.ndarray  # (n, 3) local metres
    heading_deg: np.ndarray  # (n,) NaN when unknown
    armed: np.ndarray  # (n,) bool, from the latest HEARTBEAT
    custom_mode: np.ndarray  # (n,) int, from the latest HEARTBEAT
    items_reached: list[tuple[float, int]] = field(default_factory=list)
    mission_current: list[tuple[float, int]] = field(default_factory=list)
    servo: list[tuple[float, tuple[int, ...]]] = field(default_factory=list)
    statustext: list[tuple[float, str]] = field(default_factory=list)
    #: the armed flag of the last HEARTBEAT (after the last position sample, often)
    final_armed: bool = False


def track_from_records(
    records: Iterable[dict[str, Any]],
    origin: LocalFrame,
    home_m: Sequence[float],
    autopilot_component: int | None = 1,
) -> Track:
    """A :class:`Track` from recorded messages (``sitl.Recorder.records`` or synthetic dicts).

    Heights are the vehicle's relative altitude above its home plus the home's local z, so an
    AMSL offset of the SITL's home (ArduCopter reports 400.09 for 400) does not count.
    """
    t: list[float] = []
    lat: list[float] = []
    lon: list[float] = []
    rel: list[float] = []
    hdg: list[float] = []
    armed: list[bool] = []
    mode: list[int] = []
    now = 0.0
    cur_armed = False
    cur_mode = -1
    track = Track(*(np.zeros(0),) * 5)
    for r in records:
        kind = r.get("mavpackettype")
        src = r.get("_src")
        if kind == "HEARTBEAT":
            if src is not None and autopilot_component is not None and src[1] != autopilot_component:
                continue
            if r.get("type") in (6, 18, 26, 27):  # a GCS, onboard controller, gimbal, ADS-B
                continue
            cur_armed = bool(r["base_mode"] & 128)
            cur_mode = int(r["custom_mode"])
        elif kind == "GLOBAL_POSITION_INT":
            now = r["time_boot_ms"] / 1000.0
            t.append(now)
            lat.append(r["lat"] * 1e-7)
            lon.append(r["lon"] * 1e-7)
            rel.append(r["relative_alt"] / 1000.0)
            hdg.append(math.nan if r["hdg"] == 65535 else r["hdg"] / 100.0)
            armed.append(cur_armed)
            mode.append(cur_mode)
        elif kind == "MISSION_ITEM_REACHED":
            track.items_reached.append((now, int(r["seq"])))
        elif kind == "MISSION_CURRENT":
            if not track.mission_current or track.mission_current[-1][1] != int(r["seq"]):
                track.mission_current.append((now, int(r["seq"])))
        elif kind == "SERVO_OUTPUT_RAW":
            if r.get("port", 0) != 0:
                continue
            values = tuple(int(r.get(f"servo{i}_raw", 0) or 0) for i in range(1, 17))
            track.servo.append((now, values))
        elif kind == "STATUSTEXT":
            track.statustext.append((now, str(r["text"])))
    if t:
        home_alt = origin.to_geodetic(np.array([list(home_m)], dtype=float))[2][0]
        alt = np.asarray(rel) + float(home_alt)
        xyz = origin.to_enu(np.asarray(lat), np.asarray(lon), alt)
    else:
        xyz = np.zeros((0, 3))
    track.t_s = np.asarray(t, dtype=float)
    track.xyz_m = np.asarray(xyz, dtype=float).reshape(-1, 3)
    track.heading_deg = np.asarray(hdg, dtype=float)
    track.armed = np.asarray(armed, dtype=bool)
    track.custom_mode = np.asarray(mode, dtype=int)
    track.final_armed = cur_armed
    return track


# ---------------------------------------------------------------------------------- verdict


@dataclass
class StopVerdict:
    index: int
    reached: bool = False
    t_reached_s: float | None = None
    dwell_s: float = 0.0
    heading_deg: float | None = None
    heading_error_deg: float | None = None
    release_distance_m: float | None = None
    release_t_s: float | None = None
    landed: bool | None = None
    continued: bool | None = None
    ground_s: float | None = None
    touchdown_m: tuple[float, float, float] | None = None
    descent_drift_m: float | None = None
    on_roof: bool | None = None


@dataclass
class Verdict:
    stops: list[StopVerdict]
    min_clearance_m: float
    nearest_obstacle: int
    max_cross_track_m: float
    max_cross_track_at: tuple[float, ...] | None
    end_error_m: float | None
    end_landed: bool | None
    end_drift_m: float | None
    releases: list[tuple[float, tuple[float, ...]]]
    problems: list[str]
    items_reached: list[int]
    statustext: list[str]

    @property
    def passed(self) -> bool:
        return not self.problems

    def summary(self) -> str:
        lines = [
            f"passed: {self.passed}",
            f"smallest clearance {self.min_clearance_m:.2f} m (obstacles[{self.nearest_obstacle}]),"
            f" largest cross-track error {self.max_cross_track_m:.2f} m at {self.max_cross_track_at}",
        ]
        if self.end_error_m is not None:
            lines.append(
                f"end: {self.end_error_m:.2f} m from where it should end, landed {self.end_landed}"
                + (f", descent drift {self.end_drift_m:.2f} m" if self.end_drift_m is not None else "")
            )
        for s in self.stops:
            parts = [f"stop {s.index}: reached {s.reached}, dwell {s.dwell_s:.1f} s"]
            if s.heading_error_deg is not None:
                parts.append(f"heading {s.heading_deg:.1f} ({s.heading_error_deg:.1f} off)")
            if s.release_distance_m is not None:
                parts.append(f"release {s.release_distance_m:.2f} m from the stop")
            if s.landed is not None:
                parts.append(f"landed {s.landed}, on ground {s.ground_s or 0:.1f} s, continued {s.continued}")
            if s.descent_drift_m is not None:
                parts.append(f"descent drift {s.descent_drift_m:.2f} m")
            lines.append(", ".join(parts))
        lines += [f"PROBLEM: {p}" for p in self.problems]
        return "\n".join(lines)


def _horizontal_speed(track: Track, lo: int, hi: int) -> np.ndarray:
    """Horizontal speed (m/s) at samples lo..hi-1, from the positions (central differences)."""
    a, b = max(lo - 1, 0), min(hi + 1, len(track.t_s))
    xy, t = track.xyz_m[a:b, :2], track.t_s[a:b]
    if len(t) < 2:
        return np.zeros(hi - lo)
    dt = np.gradient(t)
    dt[dt <= 0] = np.inf
    speed = np.hypot(np.gradient(xy[:, 0]), np.gradient(xy[:, 1])) / dt
    return speed[lo - a : lo - a + (hi - lo)]


def _angle_diff_deg(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def _circular_mean_deg(values: np.ndarray) -> float:
    rad = np.radians(values[np.isfinite(values)])
    if len(rad) == 0:
        return math.nan
    return math.degrees(math.atan2(np.sin(rad).mean(), np.cos(rad).mean())) % 360.0


def point_segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, m) distances from n points to m segments a-b (3D)."""
    d = b - a  # (m, 3)
    dd = np.einsum("ij,ij->i", d, d)
    rel = points[:, None, :] - a[None, :, :]  # (n, m, 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(dd > 0, np.einsum("nmk,mk->nm", rel, d) / np.where(dd > 0, dd, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    nearest = a[None, :, :] + s[..., None] * d[None, :, :]
    return np.linalg.norm(points[:, None, :] - nearest, axis=2)


def cross_track_m(points: np.ndarray, legs: np.ndarray) -> np.ndarray:
    """Each point's distance to the nearest segment of the written polyline ``legs``."""
    legs = np.asarray(legs, dtype=float).reshape(-1, 3)
    if len(points) == 0:
        return np.zeros(0)
    if len(legs) == 1:
        return np.linalg.norm(points - legs[0], axis=1)
    out = np.empty(len(points))
    for lo in range(0, len(points), 512):
        chunk = points[lo : lo + 512]
        out[lo : lo + 512] = point_segment_distances(chunk, legs[:-1], legs[1:]).min(axis=1)
    return out


def surface_below(world: World, p: Sequence[float], step_m: float = 0.05) -> float:
    """The height of the first surface under a point: an obstacle's top, or the ground (0)."""
    x, y, z = (float(v) for v in p)
    tops = []
    for i, obstacle in enumerate(world.obstacles):
        lo = 0.0
        hi = z
        one = World(world.bounds, [obstacle], 0.0)
        if one.point_distances((x, y, lo + 1e-3))[0] > 1e-6:
            continue  # not under the point at ground level: no prism / box / cylinder top here
        while hi - lo > step_m:  # bisect for the top face
            mid = 0.5 * (lo + hi)
            if one.point_distances((x, y, mid))[0] <= 1e-6:
                lo = mid
            else:
                hi = mid
        del i
        tops.append(lo)
    return max(tops, default=0.0)


def _roof_of(world: World, p: Any) -> int | None:
    """The obstacle whose top face the point stands on (within 0.1 m), or None (the ground)."""
    if len(world.obstacles) == 0 or p[2] <= 0.05:
        return None
    d = world.point_distances((p[0], p[1], p[2] - 0.05))
    inside = np.nonzero(d <= 1e-6)[0]
    if len(inside):
        return int(inside[0])
    d = world.point_distances(p)
    i = int(np.argmin(d))
    return i if d[i] <= 0.1 else None


@dataclass
class _Landing:
    landed: bool
    touchdown: np.ndarray | None
    ground_s: float
    drift_m: float | None
    on_roof: bool | None
    t_touch: float | None
    t_leave: float | None


def _landing(track: Track, lo: int, hi: int, target: np.ndarray, spec: FlightSpec, roof: int | None) -> _Landing:
    """The landing at ``target`` among samples lo..hi-1 (a window near it)."""
    xyz = track.xyz_m[lo:hi]
    t = track.t_s[lo:hi]
    if len(xyz) == 0:
        return _Landing(False, None, 0.0, None, None, None, None)
    low = xyz[:, 2] <= target[2] + LANDED_Z_M
    if not low.any():
        return _Landing(False, None, 0.0, None, None, None, None)
    first = int(np.argmax(low))
    ground_idx = np.nonzero(low)[0]
    # contiguous ground time from the first touchdown
    run_end = first
    while run_end + 1 < len(low) and low[run_end + 1]:
        run_end += 1
    ground_s = float(t[run_end] - t[first])
    touchdown = xyz[ground_idx[-1] if run_end == first else run_end]
    # the descent: from the last time at the approach height above the target to touchdown
    above = np.nonzero(xyz[:first, 2] >= target[2] + spec.approach_m - 0.5)[0]
    start = int(above[-1]) if len(above) else 0
    descent = xyz[start : first + 1]
    drift = float(np.linalg.norm(descent[:, :2] - target[:2], axis=1).max()) if len(descent) else None
    on_roof = None
    if roof is not None:
        d = spec.world.point_distances((touchdown[0], touchdown[1], target[2] - 0.05))
        on_roof = bool(d[roof] <= 1e-6)
    t_leave = float(t[run_end + 1]) if run_end + 1 < len(t) else None
    return _Landing(True, touchdown, ground_s, drift, on_roof, float(t[first]), t_leave)


def judge(track: Track, spec: FlightSpec) -> Verdict:
    """Judge one flight (see the module's docstring)."""
    problems: list[str] = []
    flying = np.nonzero(track.armed)[0]
    if len(flying) == 0:
        problems.append("the vehicle never armed")
        return Verdict([], math.inf, -1, 0.0, None, None, None, None, [], problems, [], [])
    first_armed = int(flying[0])
    xyz = track.xyz_m
    horiz = lambda p: np.linalg.norm(xyz[:, :2] - np.asarray(p[:2]), axis=1)  # noqa: E731

    # ---- releases on the gripper output (a change from its value when the vehicle armed)
    releases: list[tuple[float, tuple[float, ...]]] = []
    if spec.gripper_channel is not None and track.servo:
        ch = spec.gripper_channel - 1
        t_arm = track.t_s[first_armed]
        before = [v for (ts, v) in track.servo if ts <= t_arm]
        baseline = (before[-1] if before else track.servo[0][1])[ch]
        previous = baseline
        for ts, values in track.servo:
            if ts < t_arm:
                continue
            if values[ch] != previous and values[ch] != 0:
                if previous == baseline:
                    k = int(np.searchsorted(track.t_s, ts).clip(0, len(track.t_s) - 1))
                    releases.append((ts, tuple(float(v) for v in xyz[k])))
                previous = values[ch]

    # ---- stops in order
    verdicts: list[StopVerdict] = []
    cursor = first_armed
    landing_columns: list[tuple[np.ndarray, int | None]] = []
    for number, stop in enumerate(spec.stops):
        sv = StopVerdict(number)
        verdicts.append(sv)
        target = np.asarray(stop.position_m, dtype=float)
        h = horiz(target)
        if stop.land:
            near = (h <= spec.reach_m) & (xyz[:, 2] <= target[2] + spec.approach_m + spec.reach_z_m)
        else:
            near = (h <= spec.reach_m) & (np.abs(xyz[:, 2] - target[2]) <= spec.reach_z_m)
        candidates = np.nonzero(near[cursor:])[0]
        if len(candidates) == 0:
            problems.append(f"stop {number} at {tuple(round(v, 1) for v in target)} never reached")
            continue
        i0 = cursor + int(candidates[0])
        sv.reached = True
        sv.t_reached_s = float(track.t_s[i0])
        # the stay: while within the reach (a landing: while within 10 m, the descent's drift
        # is judged on its own)
        stay_radius = 10.0 if stop.land else spec.reach_m + 0.5
        i1 = i0
        while i1 + 1 < len(xyz) and h[i1 + 1] <= stay_radius:
            i1 += 1
        sv.dwell_s = float(track.t_s[i1] - track.t_s[i0])
        cursor = i1 + 1
        if stop.land:
            roof = _roof_of(spec.world, target)
            landing_columns.append((target, roof))
            lo = i0
            # include the approach from above: back up while within 10 m horizontally
            while lo > first_armed and h[lo - 1] <= stay_radius:
                lo -= 1
            landing = _landing(track, lo, i1 + 1, target, spec, roof)
            sv.landed = landing.landed
            sv.ground_s = landing.ground_s
            sv.descent_drift_m = landing.drift_m
            sv.on_roof = landing.on_roof
            if landing.touchdown is not None:
                sv.touchdown_m = tuple(float(v) for v in landing.touchdown)  # type: ignore[assignment]
            later = xyz[i1 + 1 :, 2] if landing.t_touch is not None else np.zeros(0)
            after_touch = (track.t_s > (landing.t_touch or math.inf)) & track.armed
            sv.continued = bool(
                landing.landed and (xyz[after_touch, 2] > target[2] + 3.0).any() and len(later) > 0
            )
            if not landing.landed:
                problems.append(f"stop {number} (land: true) did not land")
            elif not sv.continued:
                problems.append(f"stop {number} (land: true) landed but the flight did not continue")
            if landing.landed and sv.ground_s + HOLD_SLACK_S < stop.hold_s:
                problems.append(
                    f"stop {number}: {sv.ground_s:.1f} s on the ground, the hold is {stop.hold_s:g} s"
                )
            if landing.drift_m is not None and landing.drift_m > LANDING_DRIFT_M:
                problems.append(
                    f"stop {number}: {landing.drift_m:.2f} m of drift during the descent onto its"
                    f" surface (at most {LANDING_DRIFT_M} m)"
                )
            if roof is not None and landing.on_roof is False:
                problems.append(f"stop {number}: touched down off the roof of obstacles[{roof}]")
        elif sv.dwell_s + HOLD_SLACK_S < stop.hold_s:
            problems.append(f"stop {number}: held {sv.dwell_s:.1f} s, the hold is {stop.hold_s:g} s")
        if stop.heading_deg is not None:
            # the heading while the vehicle stands at the stop (horizontal speed under
            # 0.5 m/s), the second half of that: what it faces when the hold ends, not the
            # turn onto the next leg as it leaves
            window = track.heading_deg[i0 : i1 + 1]
            still = window[_horizontal_speed(track, i0, i1 + 1) < 0.5]
            if len(still) >= 2:
                window = still
            held = window if stop.land else window[len(window) // 2 :]
            sv.heading_deg = _circular_mean_deg(held)
            if math.isnan(sv.heading_deg):
                problems.append(f"stop {number}: no heading reported")
            else:
                sv.heading_error_deg = _angle_diff_deg(sv.heading_deg, stop.heading_deg)
                if sv.heading_error_deg > HEADING_TOLERANCE_DEG:
                    problems.append(
                        f"stop {number}: held heading {sv.heading_deg:.1f} deg, asked"
                        f" {stop.heading_deg:g} ({sv.heading_error_deg:.1f} deg off)"
                    )
        if stop.release:
            t_lo, t_hi = float(track.t_s[i0]), float(track.t_s[i1])
            mine = [(ts, p) for ts, p in releases if t_lo - 0.5 <= ts <= t_hi + 0.5]
            if spec.gripper_channel is None:
                pass
            elif not releases:
                problems.append(f"stop {number}: no release seen on servo {spec.gripper_channel}")
            else:
                ts, p = mine[0] if mine else min(releases, key=lambda e: abs(e[0] - t_hi))
                sv.release_t_s = ts
                sv.release_distance_m = float(np.linalg.norm(np.asarray(p[:2]) - target[:2]))
                if not mine or sv.release_distance_m > spec.reach_m:
                    problems.append(
                        f"stop {number}: released {sv.release_distance_m:.1f} m from the stop"
                        f" ({'during' if mine else 'outside'} its stay)"
                    )

    # ---- the end
    end_error = end_landed = end_drift = None
    last_armed = int(flying[-1])
    if spec.end in ("land", "return", "rtl") and spec.end_m is not None:
        target = np.asarray(spec.end_m, dtype=float)
        roof = _roof_of(spec.world, target)
        landing_columns.append((target, roof))
        final = xyz[min(last_armed + 1, len(xyz) - 1)]
        end_landed = bool(not track.final_armed and final[2] <= target[2] + LANDED_Z_M)
        end_error = float(np.linalg.norm(final[:2] - target[:2]))
        h = horiz(target)
        lo = last_armed
        while lo > cursor and h[lo - 1] <= 10.0:
            lo -= 1
        landing = _landing(track, lo, len(xyz), target, spec, roof)
        end_drift = landing.drift_m
        what = {"land": "the goal", "return": "home", "rtl": "the RTL destination"}[spec.end]
        if not end_landed:
            problems.append(f"the flight did not end landed and disarmed at {what}")
        limit = 2.0 if spec.end == "rtl" else LANDING_DRIFT_M
        if end_error > limit:
            problems.append(f"landed {end_error:.2f} m from {what} (at most {limit} m)")
        if end_drift is not None and end_drift > LANDING_DRIFT_M and roof is not None:
            problems.append(
                f"{end_drift:.2f} m of drift during the descent onto the roof of"
                f" obstacles[{roof}] (at most {LANDING_DRIFT_M} m)"
            )
        if roof is not None and landing.on_roof is False:
            problems.append(f"touched down off the roof of obstacles[{roof}]")

    # ---- clearance of the flown track (armed samples), landing columns excepted for the
    # surface landed on
    air = np.nonzero(track.armed)[0]
    min_clear, nearest = math.inf, -1
    if len(air) >= 2 and len(spec.world.obstacles):
        a = xyz[air[:-1]]
        b = xyz[air[1:]]
        clear = np.full(len(a), math.inf)
        which = np.full(len(a), -1)
        in_column = np.zeros(len(a), dtype=int) - 1
        for k, (target, roof) in enumerate(landing_columns):
            if roof is None:
                continue
            col = (
                (np.linalg.norm(a[:, :2] - target[:2], axis=1) <= 3.0)
                & (np.linalg.norm(b[:, :2] - target[:2], axis=1) <= 3.0)
                & (np.minimum(a[:, 2], b[:, 2]) <= target[2] + spec.approach_m + 1.0)
            )
            in_column[col & (in_column < 0)] = k
        for k in sorted(set(in_column.tolist())):
            rows = np.nonzero(in_column == k)[0]
            roof = None if k < 0 else landing_columns[k][1]
            indices = [i for i in range(len(spec.world.obstacles)) if i != roof]
            if not indices:
                continue
            sub = World(spec.world.bounds, [spec.world.obstacles[i] for i in indices], spec.world.clearance_m)
            clear[rows] = sub.segments_clearance(a[rows], b[rows])
            which[rows] = k
        j = int(np.argmin(clear))
        min_clear = float(clear[j])
        # which obstacle (for the message): the nearest to that segment, one by one
        roof_j = None if which[j] < 0 else landing_columns[int(which[j])][1]
        nearest, best = -1, math.inf
        for i, obstacle in enumerate(spec.world.obstacles):
            if i == roof_j:
                continue
            d_i = World(spec.world.bounds, [obstacle], 0.0).segment_clearance(a[j], b[j])
            if d_i < best:
                nearest, best = i, d_i
        need = spec.world.clearance_m - CLEARANCE_SLACK_M
        if min_clear < need:
            problems.append(
                f"the track came {min_clear:.2f} m from obstacles[{nearest}] (clearance"
                f" {spec.world.clearance_m:g} m, at least {need:g} m flown) at"
                f" {tuple(round(float(v), 1) for v in a[j])}"
            )

    # ---- cross-track error from the written legs (reported)
    # (a simulator without the building lets the vehicle sink through a roof it lands on:
    # below a landing surface, the column counts as the surface)
    flown = xyz[air].copy()
    for target, _roof in landing_columns:
        col = np.linalg.norm(flown[:, :2] - target[:2], axis=1) <= 3.0
        flown[col, 2] = np.maximum(flown[col, 2], target[2])
    xt = cross_track_m(flown, np.asarray(spec.legs_m, dtype=float)) if len(air) else np.zeros(0)
    max_xt = float(xt.max()) if len(xt) else 0.0
    max_xt_at = tuple(round(float(v), 1) for v in flown[int(np.argmax(xt))]) if len(xt) else None

    return Verdict(
        stops=verdicts,
        min_clearance_m=min_clear,
        nearest_obstacle=nearest,
        max_cross_track_m=max_xt,
        max_cross_track_at=max_xt_at,
        end_error_m=end_error,
        end_landed=end_landed,
        end_drift_m=end_drift,
        releases=releases,
        problems=problems,
        items_reached=[seq for _, seq in track.items_reached],
        statustext=[text for _, text in track.statustext],
    )
