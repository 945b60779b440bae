"""The ``waistmodel`` command line: thin argument parsing over the package's stage functions.

Every subcommand has ``--help``; bad input ends with one line on stderr and exit status 2;
``--json`` prints the machine-readable result (docs/cli.md: the generated reference).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from collections.abc import Callable, Sequence
from typing import Any

from waistmodel import __version__, commands
from waistmodel.errors import InputError
from waistmodel.labels import parse_marker_mapping
from waistmodel.outputs import to_jsonable
from waistmodel.provenance import write_record

__all__ = ["build_parser", "main"]


def _parse_mapping(text: str) -> dict[str, str]:
    """``--markers front=A,back=B,left=C,right=D`` -> {"front": "A", ...}."""

    try:
        return parse_marker_mapping(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


_OPTION_FLAGS = {
    "markers": "--markers",
    "rate": "--rate",
    "leg_length": "--leg-length",
    "static": "--static",
    "up": "--up",
    "note": "--note",
    "trials": "--trials",
    "session": "--session",
    "exclude": "--exclude",
}
_REPEATED = {"exclude"}  # action="append": the flag once per value
_JOINED = {"up"}  # --up=-y: a value starting with "-" is not taken for an option


def options_text(arguments: dict[str, Any]) -> str:
    """The command-line options (shell-quoted) that give a stage the ``arguments`` of
    :func:`waistmodel.cohort.sheet_arguments` (empty values give no option; ``file`` is the
    rule's input, not an option).

    >>> options_text({"file": "raw/a.c3d", "markers": None, "rate": 100.0, "note": "two words"})
    "--rate 100.0 --note 'two words'"
    >>> options_text({"trials": ["t1", "t2"], "exclude": ["t1:3;7"]})
    "--trials t1 t2 --exclude 't1:3;7'"
    """
    parts = []
    for name, value in arguments.items():
        if name == "file" or value in (None, "", {}, []):
            continue
        if isinstance(value, dict):
            value = ",".join(f"{role}={label}" for role, label in value.items())
        values = value if isinstance(value, list) else [value]
        texts = [repr(v) if isinstance(v, float) else str(v) for v in values]  # repr: exact
        if name in _JOINED:
            parts += [shlex.quote(f"{_OPTION_FLAGS[name]}={t}") for t in texts]
        elif name in _REPEATED:
            parts += [f"{_OPTION_FLAGS[name]} {shlex.quote(t)}" for t in texts]
        else:
            parts.append(" ".join([_OPTION_FLAGS[name], *map(shlex.quote, texts)]))
    return " ".join(parts)


def _add_settings_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE", help="config.yaml whose section applies")
    parser.add_argument("--settings", metavar="JSON", help="JSON object overriding settings")


def _add_record_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--record",
        metavar="FILE",
        help="write the record of this attempt there, success or failure (the workflow's "
        "results/logs/{unit}/{stage}.record.json)",
    )


_MARKERS_HELP = (
    "explicit waist markers, e.g. front=LASI,back=LPSI,left=LTHI,right=RTHI or "
    "front_left=LASI,front_right=RASI,back_left=LPSI,back_right=RPSI or "
    "front_left=LASI,front_right=RASI,sacrum=SACR"
)
_UP_HELP = "the lab's up axis (+z, +y, --up=-y, +x, ...) when the data do not decide it"


def _inspect_arguments(p: argparse.ArgumentParser) -> None:
    """Describe a marker file (C3D, TRC, CSV or Motion-BIDS *_motion.tsv) and the waist markers
    found in it."""
    p.add_argument(
        "file",
        help="marker file: .c3d, .trc, .csv, or a Motion-BIDS *_motion.tsv (with its "
        "*_channels.tsv and *_motion.json)",
    )
    p.add_argument("--markers", type=_parse_mapping, metavar="ROLE=LABEL,...", help=_MARKERS_HELP)
    p.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="frame rate for a CSV without a time column; a rate the file states must agree",
    )
    p.add_argument("--up", metavar="AXIS", help=_UP_HELP)


def _ingest_arguments(p: argparse.ArgumentParser) -> None:
    """Read a marker file; write markers.parquet, pelvis.parquet."""
    p.add_argument("file", help="marker file: .c3d, .trc, .csv, or a Motion-BIDS *_motion.tsv")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--subject", metavar="ID", help="subject ID recorded with the outputs")
    p.add_argument("--markers", type=_parse_mapping, metavar="ROLE=LABEL,...", help=_MARKERS_HELP)
    p.add_argument("--rate", type=float, metavar="HZ", help="frame rate for a CSV without time")
    p.add_argument("--leg-length", type=float, metavar="MM", help="leg length H from the sheet")
    p.add_argument(
        "--static",
        metavar="STATIC_FILE",
        help="static (standing) trial of the subject, read with the same --markers and --rate: "
        "the subject frame and H come from it, and FILE needs no standing phase",
    )
    p.add_argument("--up", metavar="AXIS", help=_UP_HELP)
    _add_settings_options(p)
    _add_record_option(p)


def _model_arguments(p: argparse.ArgumentParser) -> None:
    """Fit the cycles in each DIR/pelvis.parquet (the trials of one unit, pooled); write
    cycles.csv, model.json."""
    p.add_argument("dir", nargs="+", help="trial folder(s) holding pelvis.parquet")
    p.add_argument("--out", metavar="DIR", help="the unit's folder (default: the only DIR)")
    p.add_argument("--trials", nargs="+", metavar="LABEL", help="trial labels, one per DIR")
    p.add_argument("--session", metavar="LABEL", help="the unit's session (the bootstrap seed)")
    p.add_argument(
        "--exclude",
        action="append",
        metavar="TRIAL:CYCLES",
        help="cycles excluded by hand, e.g. t1:3;7 (repeatable; a bare 3;7 for one trial)",
    )
    p.add_argument("--leg-length", type=float, metavar="MM", help="leg length H (overrides)")
    _add_settings_options(p)
    _add_record_option(p)


def _judge_arguments(p: argparse.ArgumentParser) -> None:
    """Apply the rationality judgments to a per-cycle table."""
    p.add_argument("table", help="CSV in the format of config/paper/table1_x.csv")
    _add_settings_options(p)


def _plan_arguments(p: argparse.ArgumentParser) -> None:
    """Plan the training trajectory: the constrained B-spline optimum."""
    p.add_argument("--model", metavar="FILE", help="model.json giving a'x, a'y and H")
    p.add_argument("--ax", type=float, metavar="MM", help="amplitude a'x (mm)")
    p.add_argument("--ay", type=float, metavar="MM", help="amplitude a'y (mm)")
    p.add_argument("--leg-length", type=float, metavar="MM", help="leg length H (mm)")
    p.add_argument("--duration", type=float, metavar="S", help="total time T (s)")
    p.add_argument("--kt", type=float, metavar="K", help="time scale factor k_t = 4 t1 / t2")
    p.add_argument("--h-range", type=float, nargs=2, metavar=("LO", "HI"), help="h bounds (mm)")
    p.add_argument("--alpha-max", type=float, metavar="RAD", help="bound on alpha (rad)")
    p.add_argument("--out", metavar="DIR", help="write plan.json, trajectory.parquet, grid.parquet")
    _add_settings_options(p)
    _add_record_option(p)


def _cables_arguments(p: argparse.ArgumentParser) -> None:
    """Compute the cable schedule of a plan, checked against limits."""
    p.add_argument("plan_dir", help="plan folder holding plan.json and trajectory.parquet")
    p.add_argument("--robot", required=True, metavar="FILE", help="robot.yaml")
    p.add_argument("--out", required=True, metavar="FILE", help="cables.csv to write")
    _add_settings_options(p)
    _add_record_option(p)


def _track_arguments(p: argparse.ArgumentParser) -> None:
    """Check a recorded robot run against its cable schedule."""
    p.add_argument("schedule", help="the cable schedule the robot ran (cables.csv)")
    p.add_argument("--robot", required=True, metavar="FILE", help="robot.yaml")
    p.add_argument(
        "--log", required=True, metavar="LOG", help="controller log: CSV or ROS 2 bag folder"
    )
    p.add_argument("--platform-trial", metavar="TRIAL", help="marker trial of the platform")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for execution.json etc.")
    _add_settings_options(p)
    _add_record_option(p)


def _export_ros2_arguments(p: argparse.ArgumentParser) -> None:
    """Write a schedule as a ROS 2 JointTrajectory bag."""
    p.add_argument("schedule", help="the cable schedule (cables.csv)")
    p.add_argument("--out", required=True, metavar="BAG", help="the bag folder to create (MCAP)")
    _add_settings_options(p)


def _report_arguments(p: argparse.ArgumentParser) -> None:
    """Write a subject's self-contained HTML report."""
    p.add_argument("dir", help="subject results folder (all stages done)")
    p.add_argument("--out", metavar="FILE", help="report file (default DIR/report.html)")
    p.add_argument("--note", metavar="TEXT", help="a note shown at the top (the sheet's notes)")
    _add_record_option(p)


def _summary_arguments(p: argparse.ArgumentParser) -> None:
    """Write the cohort summary (csv and html), failures too."""
    p.add_argument("results", help="results folder holding one folder per subject")
    p.add_argument("--sheet", required=True, metavar="FILE", help="cohort sheet (subjects.tsv)")
    p.add_argument("--out", metavar="DIR", help="output folder (default RESULTS/cohort)")
    p.add_argument("--config", metavar="FILE", help="the run's config.yaml (settings, robot)")
    p.add_argument("--run-config", metavar="JSON", help="the run's effective config as JSON")


def _provenance_arguments(p: argparse.ArgumentParser) -> None:
    """Write the provenance record of a workflow run."""
    p.add_argument("--config", required=True, metavar="FILE", help="config.yaml of the run")
    p.add_argument("--run-config", metavar="JSON", help="the run's effective config as JSON")
    p.add_argument("--sheet", required=True, metavar="FILE", help="cohort sheet of the run")
    p.add_argument("--command-line", default="", metavar="TEXT", help="the run's command line")
    p.add_argument("--out", required=True, metavar="FILE", help="e.g. results/provenance.json")


def _paper_arguments(p: argparse.ArgumentParser) -> None:
    """Re-run every reproducible number of the paper beside ours."""
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--tables", metavar="DIR", help="folder with table1_x.csv, table2_y.csv")


def _demo_cohort_arguments(p: argparse.ArgumentParser) -> None:
    """Write the synthetic demo cohort (deterministic)."""
    p.add_argument("--out", metavar="DIR", help="output folder, e.g. raw/demo")
    p.add_argument("--bids", metavar="DIR", help="also/instead: as a Motion-BIDS dataset there")
    p.add_argument(
        "--subjects", type=int, default=20, metavar="N", help="number of volunteers (default 20)"
    )
    p.add_argument("--seed", type=int, default=2023, metavar="N", help="random seed (default 2023)")
    p.add_argument(
        "--amplitude",
        type=float,
        nargs=2,
        metavar=("AX", "AY"),
        help="every volunteer's mean amplitudes a'x, a'y in mm instead of the seed's "
        "(e.g. 300 400 for an implausible trial; --out only)",
    )
    p.add_argument(
        "--twist-hz",
        type=float,
        metavar="HZ",
        help="every volunteer's twisting speed in revolutions per second instead of the seed's "
        "0.22-0.33 (--out only)",
    )
    p.add_argument(
        "--runs",
        action="store_true",
        help="also SIMULATED robot runs of a few units (OUT/runs/, OUT/runs.tsv), simulated on "
        "the schedules the workflow computes with the default config and --robot",
    )
    p.add_argument(
        "--robot", default="config/robot.yaml", metavar="FILE", help="robot file for --runs"
    )


def _demo_run_arguments(p: argparse.ArgumentParser) -> None:
    """Write a SIMULATED robot run of a cable schedule."""
    p.add_argument("schedule", help="the cable schedule to run (cables.csv)")
    p.add_argument("--robot", required=True, metavar="FILE", help="robot.yaml")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--seed", type=int, default=24, metavar="N", help="random seed (default 24)")
    p.add_argument(
        "--trial-format",
        choices=("c3d", "trc", "csv", "none"),
        default="c3d",
        help="platform trial file format (default c3d; none: no trial)",
    )


def _bids_sheet_arguments(p: argparse.ArgumentParser) -> None:
    """Write a cohort sheet for a Motion-BIDS dataset."""
    p.add_argument("dataset", help="the dataset's root folder (inside raw/)")
    p.add_argument("--out", required=True, metavar="SHEET", help="cohort sheet to write")
    p.add_argument(
        "--task", default="twist", metavar="NAME", help="the twisting task's label (default twist)"
    )
    p.add_argument(
        "--static-task", metavar="NAME", help="the standing task's label (default stand, if any)"
    )
    p.add_argument("--tracksys", metavar="NAME", help="the tracking system to use (tracksys-)")


def _live_arguments(p: argparse.ArgumentParser) -> None:
    """Model an LSL MoCap stream while it plays; stop when the model is precise enough."""
    p.add_argument("--stream", required=True, metavar="NAME", help="the LSL MoCap stream's name")
    p.add_argument("--subject", required=True, metavar="ID", help="subject ID of the recording")
    p.add_argument(
        "--out", required=True, metavar="DIR", help="folder for the recording and live.json"
    )
    p.add_argument("--markers", type=_parse_mapping, metavar="ROLE=LABEL,...", help=_MARKERS_HELP)
    p.add_argument(
        "--precision",
        type=float,
        default=0.02,
        metavar="FRACTION",
        help="stop when both amplitudes' 95 %% intervals are within this fraction of them "
        "(default 0.02: ±2 %%)",
    )
    p.add_argument(
        "--max-duration", type=float, metavar="S", help="stop after this many seconds anyway"
    )
    p.add_argument(
        "--page",
        metavar="FILE",
        help="keep a live HTML page there (reloads itself every second; FILE.json beside it)",
    )
    _add_settings_options(p)


def _demo_stream_arguments(p: argparse.ArgumentParser) -> None:
    """Play a marker file as an LSL MoCap stream (demonstrations, tests)."""
    p.add_argument("file", help="marker file (anything ingest reads)")
    p.add_argument(
        "--name",
        default="waistmodel-demo",
        metavar="NAME",
        help="stream name (default waistmodel-demo)",
    )
    p.add_argument(
        "--speed", type=float, default=1.0, metavar="X", help="play X times real time (default 1)"
    )
    p.add_argument(
        "--irregular", action="store_true", help="nominal_srate 0: the timestamps give the rate"
    )
    p.add_argument(
        "--unit", choices=("mm", "m"), default="mm", help="stream millimeters (default) or meters"
    )
    p.add_argument(
        "--wait",
        type=float,
        default=60.0,
        metavar="S",
        help="wait this long for a consumer before playing (default 60)",
    )


_SUBCOMMANDS: tuple[tuple[str, Callable, Callable], ...] = (
    ("inspect", commands.inspect, _inspect_arguments),
    ("ingest", commands.ingest, _ingest_arguments),
    ("model", commands.model, _model_arguments),
    ("judge", commands.judge, _judge_arguments),
    ("plan", commands.plan, _plan_arguments),
    ("cables", commands.cables, _cables_arguments),
    ("track", commands.track, _track_arguments),
    ("export-ros2", commands.export_ros2, _export_ros2_arguments),
    ("report", commands.report, _report_arguments),
    ("summary", commands.summary, _summary_arguments),
    ("provenance", commands.provenance, _provenance_arguments),
    ("paper", commands.paper, _paper_arguments),
    ("demo-cohort", commands.demo_cohort, _demo_cohort_arguments),
    ("demo-run", commands.demo_run, _demo_run_arguments),
    ("bids-sheet", commands.bids_sheet, _bids_sheet_arguments),
    ("live", commands.live, _live_arguments),
    ("demo-stream", commands.demo_stream, _demo_stream_arguments),
)
"""Every subcommand: its name, handler and the function adding its arguments (whose docstring
is the subcommand's help text)."""


def build_parser() -> argparse.ArgumentParser:
    """The ``waistmodel`` argument parser, every subcommand included (also read by the docs site,
    whose CLI page is generated from it)."""
    parser = argparse.ArgumentParser(
        prog="waistmodel",
        description="Waist-twisting capture -> waist model, training trajectory, cable schedule.",
    )
    parser.add_argument("--version", action="version", version=f"waistmodel {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, handler, add_arguments in _SUBCOMMANDS:
        help_text = " ".join((add_arguments.__doc__ or name).split())
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument(
            "--json", action="store_true", help="print the result as machine-readable JSON"
        )
        p.set_defaults(handler=handler)
        add_arguments(p)
    return parser


def _print_result(result: dict, as_json: bool) -> None:

    text = result.pop("text", None)
    try:
        if as_json:
            print(json.dumps(to_jsonable(result), indent=2))
        elif text is not None:
            print(text)
        else:
            for key, value in to_jsonable(result).items():
                print(f"{key}: {json.dumps(value) if isinstance(value, dict | list) else value}")
        sys.stdout.flush()
    except BrokenPipeError:  # the reader left (`waistmodel inspect FILE | head`): end quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


_NOT_ARGUMENTS = {"handler", "json", "command", "record", "settings", "config", "settings_used"}


def _write_record(args: argparse.Namespace, result: dict | None, reason: str | None) -> None:
    """With ``--record FILE``: the record of this attempt (see :mod:`waistmodel.provenance`)."""
    if not getattr(args, "record", None):
        return

    result = result or {}
    write_record(
        args.record,
        args.command,
        ok=reason is None,
        reason=reason,
        subject=result.get("subject") or getattr(args, "subject", None),
        arguments={k: v for k, v in vars(args).items() if k not in _NOT_ARGUMENTS},
        settings=getattr(args, "settings_used", None),
        inputs=result.get("files_in"),
        outputs=result.get("files_out"),
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``waistmodel`` command; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        result = args.handler(args)
    except InputError as exc:
        _write_record(args, None, str(exc))
        print(f"waistmodel {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        _write_record(args, None, "interrupted")
        print(f"waistmodel {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal error: still one line, unless debugging
        message = f"internal error: {type(exc).__name__}: {' '.join(str(exc).split())}"
        _write_record(args, None, message)
        if os.environ.get("WAISTMODEL_DEBUG"):
            raise
        print(
            f"waistmodel {args.command}: {message} (set WAISTMODEL_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        return 1
    _write_record(args, result, None)
    for key in ("files_in", "files_out"):
        (result or {}).pop(key, None)
    status = int((result or {}).pop("exit_status", 0))
    reason = (result or {}).get("reason") if status else None
    _print_result(result or {}, args.json)
    if reason:  # a command that ran but did not reach its goal (live: not precise)
        print(f"waistmodel {args.command}: {reason}", file=sys.stderr)
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
