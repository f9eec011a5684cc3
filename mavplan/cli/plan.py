"""``mavplan plan``: plan a scenario, write its files, print the pilot's summary."""

from __future__ import annotations

import argparse
from pathlib import Path

from mavplan.cli.common import _load_and_plan
from mavplan.errors import InputError


def _check_outdir(text: str) -> Path:
    """``-o``: a directory, or a path where one can be made (nothing on the way is a file)."""
    outdir = Path(text)
    for place in (outdir, *outdir.parents):
        if place.exists():
            if not place.is_dir():
                what = "names an existing file" if place == outdir else f"is under the file {place}"
                raise InputError("-o", "", f"{text!r} {what}; -o takes a directory")
            break
    return outdir


def _check_seed(seed: int | None) -> int | None:
    from mavplan.scenario.schema import MAX_SEED

    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise InputError("--seed", "", f"must be a whole number from 0 to 2**64 - 1, got {seed}")
    return seed


def cmd_plan(args: argparse.Namespace) -> dict:
    from mavplan.outputs import parse_formats, render_outputs, write_files_atomic
    from mavplan.summary import summarize

    try:
        formats = parse_formats(args.formats)
    except ValueError as exc:
        raise InputError("--formats", "", str(exc)) from None
    outdir = _check_outdir(args.output)
    seed = _check_seed(args.seed)
    scenario, planned, estimate = _load_and_plan(args.scenario, seed, args.algorithm, args.quality)
    try:
        files = write_files_atomic(outdir, render_outputs(planned, scenario.name, formats))
    except OSError as exc:
        raise InputError(
            "-o", "", f"cannot write into {args.output!r}: {exc.strerror or exc}"
        ) from None
    summary = summarize(planned, files, estimate)
    if not args.json:
        print(summary.text(verbose=args.verbose))
    return summary.as_json()
