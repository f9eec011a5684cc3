"""One batch mission, run where a worker runs it: contents in, file contents and a result out.

:func:`plan_task` is what a Dask worker executes. It opens no file of the user's and imports
no Dask: the scenario's text (and its GeoJSON files) arrive in the :class:`MissionTask`, the
rendered files leave as bytes in the returned :class:`TaskOutcome`, and the client writes
them. So a remote cluster needs mavplan installed, not a shared file system.

The scenario is validated here exactly as ``mavplan plan`` validates a file; with overrides
(``docs/scenario-format.md``, "Many missions"), the merged mapping is validated, and a problem
inside an override is reported at the manifest line: ``manifest.jsonl line 7:
overrides.goal.position: ...``.
"""

from __future__ import annotations

import copy
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class MissionTask:
    """What a worker needs to plan one mission (picklable, no paths it must open).

    Attributes:
        name: the mission's name: its folder ``OUTDIR/NAME/`` and its files' stem.
        line: the manifest line (or position in a folder manifest), 1-based.
        where: ``manifest.jsonl line 7`` (or the scenario's path for a folder manifest).
        scenario: the scenario's path on the client, for messages and the result line.
        text: the scenario file's text.
        overrides: scenario keys merged over the file's (or None).
        attachments: the GeoJSON files the scenario names: its ``file`` string -> contents.
        formats: the output formats to render (names of :data:`mavplan.outputs.FORMATS`).
        error: ``(source, key path, problem)`` when the client already knows the mission is
            invalid (a bad manifest line, a missing scenario file): nothing is planned, the
            result carries it (exit 2).
    """

    name: str
    line: int
    where: str
    scenario: str
    text: str
    overrides: Mapping[str, Any] | None
    attachments: Mapping[str, bytes] = field(default_factory=dict)
    formats: tuple[str, ...] = ("plan", "waypoints")
    error: tuple[str, str, str] | None = None


@dataclass(frozen=True)
class TaskOutcome:
    """A worker's answer: the result line's fields and the files to write (name -> bytes)."""

    record: dict[str, Any]
    files: dict[str, bytes]


_INDEXED_KEY = re.compile(r"^([^.\[\]]+)\[(\d+)\]$")


class OverrideKeyError(ValueError):
    """An override key ``name[i]`` whose list has no item ``i``: ``key`` is the key."""

    def __init__(self, key: str, problem: str):
        super().__init__(problem)
        self.key, self.problem = key, problem


def merge_overrides(base: Any, overrides: Mapping[str, Any] | None) -> Any:
    """``base`` with ``overrides`` merged key by key: mappings recursively, the rest replaced.

    A list is replaced whole (``"stops": [...]``); one item of it is changed with an indexed
    key, ``"stops[1]": {"hold": 30}``, which merges into that item as a mapping merges (or
    replaces it, for a value that is not a mapping). ``stops[1]`` is 0-based, as in every
    message's key path.

    >>> merge_overrides({"goal": {"position": [1, 2, 3], "heading": 90}, "obstacles": [1]},
    ...                 {"goal": {"position": [4, 5, 6]}, "obstacles": []})
    {'goal': {'position': [4, 5, 6], 'heading': 90}, 'obstacles': []}
    >>> merge_overrides({"stops": [{"hold": 1}, {"hold": 2, "heading": 90}]},
    ...                 {"stops[1]": {"hold": 30}})
    {'stops': [{'hold': 1}, {'hold': 30, 'heading': 90}]}

    Raises:
        OverrideKeyError: an indexed key whose list has no such item (or is no list).
    """
    if not overrides:
        return base
    if not isinstance(base, Mapping):
        return copy.deepcopy(dict(overrides))
    out = dict(base)
    for key, value in overrides.items():
        indexed = _INDEXED_KEY.match(key) if isinstance(key, str) else None
        if indexed is not None:
            name, index = indexed.group(1), int(indexed.group(2))
            items = out.get(name)
            if not isinstance(items, list) or index >= len(items):
                count = f"{len(items)} items" if isinstance(items, list) else "no list"
                raise OverrideKeyError(
                    key, f"the scenario's {name} has {count}, so no item [{index}] to change"
                )
            items = list(items)
            if isinstance(value, Mapping) and isinstance(items[index], Mapping):
                items[index] = merge_overrides(items[index], value)
            else:
                items[index] = copy.deepcopy(value)
            out[name] = items
        elif isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge_overrides(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


_KEY_TOKEN = re.compile(r"\[(\d+)\]|([^.\[\]]+)")


def in_overrides(key_path: str, overrides: Mapping[str, Any] | None) -> bool:
    """Does the problem at ``key_path`` lie in a value the overrides gave?

    True when the path runs through the overrides' mappings to a value they replaced (or
    below one, e.g. ``obstacles[2].radius`` when the overrides replace ``obstacles``).

    >>> in_overrides("goal.position", {"goal": {"position": [0, 0, 0]}})
    True
    >>> in_overrides("obstacles[2].radius", {"obstacles": []})
    True
    >>> in_overrides("start.position", {"goal": {"position": [0, 0, 0]}})
    False
    """
    if not overrides or not key_path:
        return False
    node: Any = overrides
    tokens = _KEY_TOKEN.findall(key_path)
    if len(tokens) >= 2 and tokens[0][1] and tokens[1][0]:  # stops[1]...: an indexed key?
        indexed = f"{tokens[0][1]}[{tokens[1][0]}]"
        if indexed in overrides:
            node, tokens = overrides[indexed], tokens[2:]
            if not tokens:
                return True
    for index, key in tokens:
        if not isinstance(node, Mapping):
            return True
        token = key if key else index
        if token not in node:
            return False
        node = node[token]
    return not isinstance(node, Mapping)


def load_scenario_text(text: str, source: str) -> Any:
    """YAML or JSON text -> data, with the loader ``mavplan plan`` uses (duplicate keys refused,
    YAML 1.2 numbers, the size limits of ``docs/scenario-format.md``)."""
    from mavplan.scenario.text import load_text

    return load_text(text, source)


def _load_data(text: str, source: str) -> Any:
    """The scenario text as data, refused as :func:`mavplan.scenario.parse_scenario` refuses
    it (an empty file, a syntax error with its line and column, no scenario at all)."""
    from mavplan.errors import ScenarioError

    text = text.removeprefix("\ufeff")
    if not text.strip():
        raise ScenarioError(source, "", "the file is empty; expected a scenario mapping")
    data = load_scenario_text(text, source)
    if data is None:
        raise ScenarioError(source, "", "the file holds no scenario (only comments or null)")
    return data


def _attached_texts(attachments: Mapping[str, bytes]) -> dict[str, str | bytes]:
    """The map files by the name the scenario gives them: as text when UTF-8 (GeoJSON, .osm
    XML), else as bytes (a .osm.pbf). A GeoJSON file that is not UTF-8 is not read from the
    bytes: the validator then reads the file itself and says what is wrong with it."""
    texts: dict[str, str | bytes] = {}
    for ref, content in attachments.items():
        try:
            texts[ref] = content.decode("utf-8-sig")
        except UnicodeDecodeError:
            texts[ref] = content
    return texts


def scenario_of(task: MissionTask):
    """Validate the task's scenario (with its overrides) as ``mavplan plan`` validates a file.

    The GeoJSON files come from the task (``attachments``), not from this machine's disk.

    Raises:
        InputError: the scenario (or an override) is invalid; an override's problem names
            the manifest line and ``overrides.<key path>``.
    """
    from mavplan.errors import InputError, ScenarioError
    from mavplan.scenario import parse_scenario_data

    source = task.scenario
    try:
        data = _load_data(task.text, source)
        if task.overrides:
            if not isinstance(data, Mapping):
                raise ScenarioError(source, "", "the top level must be a mapping of scenario keys")
            try:
                data = merge_overrides(data, task.overrides)
            except OverrideKeyError as exc:
                raise InputError(task.where, f"overrides.{exc.key}", exc.problem) from None
        return parse_scenario_data(
            data, source, Path(source).parent, _attached_texts(task.attachments)
        )
    except ScenarioError as error:
        if not task.overrides or error.source != source:
            raise
        if in_overrides(error.key_path, task.overrides):
            raise InputError(task.where, f"overrides.{error.key_path}", error.problem) from None
        raise InputError(
            f"{source} (with the overrides of {task.where})", error.key_path, error.problem
        ) from None


def plan_tasks(tasks: Sequence[MissionTask]) -> list[TaskOutcome]:
    """:func:`plan_task` for each of a chunk of missions, in order (one Dask task for many)."""
    return [plan_task(task) for task in tasks]


def warm_up() -> None:
    """Import what :func:`plan_task` needs (run once on each worker before the first task)."""
    import mavplan.outputs
    import mavplan.pipeline
    import mavplan.summary  # noqa: F401


def plan_and_render(scenario, name: str, formats: Sequence[str]) -> tuple[dict[str, bytes], dict]:
    """What ``mavplan plan`` does between validating a scenario and writing its files.

    Plans and checks the mission, refuses one the battery cannot fly
    (:mod:`mavplan.estimate`, exit 3), renders every format, and builds the ``plan --json``
    summary (``files`` relative to OUTDIR: ``NAME/NAME.plan``).

    Raises:
        MavplanError: as ``mavplan plan`` would (exit 2 or 3).
    """
    from mavplan.outputs import render_outputs
    from mavplan.pipeline import plan_mission
    from mavplan.summary import summarize  # the one definition of the ``plan --json`` fields

    planned = plan_mission(scenario)  # refuses a mission past the usable battery
    estimate = planned.estimate

    files = render_outputs(planned, name, formats)
    summary = summarize(planned, [Path(name, f) for f in files], estimate).as_json()
    return files, summary


def plan_task(task: MissionTask) -> TaskOutcome:
    """Validate, plan, check and render one mission; every error becomes the result.

    Returns:
        A :class:`TaskOutcome` whose ``record`` holds ``name``, ``line``, ``scenario``,
        ``exit`` (the ``mavplan plan`` exit status) and either the ``plan --json`` fields
        (``files`` relative to OUTDIR) or ``status`` and ``error``; ``worker_time_s`` and
        ``worker_cpu_s`` are the task's own wall-clock and CPU time on its worker.
    """
    t0, cpu0 = time.perf_counter(), time.process_time()
    head = {"name": task.name, "line": task.line, "scenario": task.scenario}
    from mavplan.errors import InputError, MavplanError, status_name

    try:
        if task.error is not None:
            raise InputError(*task.error)
        files, summary = plan_and_render(scenario_of(task), task.name, task.formats)
        summary.pop("name", None)
        record = {**head, "exit": 0, **summary}
    except MavplanError as error:
        files = {}
        record = {
            **head,
            "exit": error.exit_status,
            "status": status_name(error),
            "error": str(error),
        }
    except Exception as error:  # a bug or a resource problem: exit 1, the others go on
        files = {}
        record = {
            **head,
            "exit": 1,
            "status": "error",
            "error": f"unexpected error: {type(error).__name__}: {error}",
        }
    record["worker_time_s"] = round(time.perf_counter() - t0, 6)
    record["worker_cpu_s"] = round(time.process_time() - cpu0, 6)
    return TaskOutcome(record, files)
