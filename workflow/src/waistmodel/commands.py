"""What each ``waistmodel`` subcommand does with its parsed arguments: one handler per command
(each loads only the stage it runs), and the settings a stage command runs with. The parser and
the entry point are :mod:`waistmodel.cli`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from waistmodel.errors import InputError


def settings_of(stage: str, args: argparse.Namespace) -> dict[str, Any]:
    """Settings for ``stage``: defaults, the ``--config`` file's section, then ``--settings``."""
    from waistmodel.settings import stage_settings

    overrides: dict[str, Any] = {}
    if getattr(args, "config", None):
        import yaml  # only here: the workflow passes --settings, and a stage need not load yaml

        try:
            loaded = yaml.safe_load(Path(args.config).read_text(encoding="utf-8")) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise InputError(f"{args.config}: cannot read config ({exc})") from None
        overrides.update(loaded.get(stage) or {})
    if getattr(args, "settings", None):
        try:
            extra = json.loads(args.settings)
        except json.JSONDecodeError as exc:
            raise InputError(f"--settings is not a JSON object ({exc.msg})") from None
        if not isinstance(extra, dict):
            raise InputError("--settings must be a JSON object, e.g. '{\"r2_min\": 0.99}'")
        overrides.update(extra)
    args.settings_used = stage_settings(stage, overrides)
    return args.settings_used


def run_config_of(args: argparse.Namespace) -> dict[str, Any]:
    """The run's effective config: ``--config`` FILE, replaced by ``--run-config`` JSON if given."""
    if getattr(args, "run_config", None):
        try:
            config = json.loads(args.run_config)
        except json.JSONDecodeError as exc:
            raise InputError(f"--run-config is not a JSON object ({exc.msg})") from None
    elif getattr(args, "config", None):
        import yaml

        try:
            config = yaml.safe_load(Path(args.config).read_text(encoding="utf-8")) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise InputError(f"{args.config}: cannot read config ({exc})") from None
    else:
        config = {}
    if not isinstance(config, dict):
        raise InputError("the run's config must be a mapping of sections")
    return config


def inspect(args: argparse.Namespace) -> dict:
    from waistmodel.ingest.inspect import inspect_file

    return inspect_file(args.file, mapping=args.markers, rate_hz=args.rate, up=args.up)


def ingest(args: argparse.Namespace) -> dict:
    from waistmodel.ingest.stage import run_ingest

    return run_ingest(
        args.file,
        args.out,
        subject=args.subject,
        mapping=args.markers,
        rate_hz=args.rate,
        leg_length_mm=args.leg_length,
        settings=settings_of("ingest", args),
        static=args.static,
        up=args.up,
    )


def judge(args: argparse.Namespace) -> dict:
    from waistmodel.model.stage import run_judge

    return run_judge(args.table, settings=settings_of("model", args))


def model(args: argparse.Namespace) -> dict:
    from waistmodel.model.stage import run_model

    return run_model(
        args.dir,
        leg_length_mm=args.leg_length,
        settings=settings_of("model", args),
        out_dir=args.out,
        trials=args.trials,
        exclude=args.exclude,
        session=args.session,
    )


def plan(args: argparse.Namespace) -> dict:
    from waistmodel.plan.stage import run_plan

    settings = settings_of("plan", args)
    if args.duration is not None:
        settings["duration_s"] = args.duration
    if args.kt is not None:
        settings["kt"] = args.kt
    if args.h_range is not None:
        settings["h_lo_mm"], settings["h_hi_mm"] = args.h_range
    if args.alpha_max is not None:
        settings["alpha_max_rad"] = args.alpha_max
    return run_plan(
        ax_mm=args.ax,
        ay_mm=args.ay,
        leg_length_mm=args.leg_length,
        model_path=args.model,
        out_dir=args.out,
        settings=settings,
    )


def cables(args: argparse.Namespace) -> dict:
    from waistmodel.cables.stage import run_cables

    return run_cables(
        args.plan_dir,
        robot_path=args.robot,
        out_path=args.out,
        settings=settings_of("cables", args),
    )


def report(args: argparse.Namespace) -> dict:
    from waistmodel.report.subject import run_report

    return run_report(args.dir, out=args.out, note=args.note)


def summary(args: argparse.Namespace) -> dict:
    from waistmodel.report.cohort import run_summary

    result = run_summary(
        args.results, sheet=args.sheet, config=run_config_of(args), out_dir=args.out
    )
    result["text"] = "\n".join(result["recap"])  # a line per failed or stale unit, then the page
    return result


def provenance(args: argparse.Namespace) -> dict:
    from waistmodel.cohort import load_cohort
    from waistmodel.outputs import OutputSet
    from waistmodel.provenance import run_provenance

    config = run_config_of(args)
    cohort = load_cohort(args.sheet, config.get("raw_root", "raw"), check_files=False)
    record = run_provenance(
        args.config,
        config,
        args.sheet,
        [path for unit in cohort.values() for path in unit.raw_files],
        args.command_line,
    )
    out = Path(args.out)
    with OutputSet(out.parent) as files:
        files.json(out.name, record)
    return {"provenance": str(out), "inputs": len(record["inputs"]), "text": f"wrote {out}"}


def paper(args: argparse.Namespace) -> dict:
    from waistmodel.paper.rerun import run_paper

    return run_paper(args.out, tables_dir=args.tables)


def demo_cohort(args: argparse.Namespace) -> dict:
    from waistmodel.demo.synth import write_demo_cohort

    if args.out is None and args.bids is None:
        raise InputError("give --out DIR (native files) or --bids DIR (a Motion-BIDS dataset)")
    result = {}
    if args.out is not None:
        result = write_demo_cohort(
            args.out,
            n_subjects=args.subjects,
            seed=args.seed,
            amplitude_mm=args.amplitude,
            twist_hz=args.twist_hz,
        )
    if args.runs and args.out is not None:  # SIMULATED robot runs of a few demo units
        from waistmodel.demo.robot_run import write_demo_runs

        runs = write_demo_runs(args.out, args.robot)
        result |= runs | {"text": f"{result['text']}; {runs['runs']} SIMULATED robot runs"}
    if args.bids is not None:
        from waistmodel.demo.bids import write_bids_demo

        bids = write_bids_demo(args.bids, n_subjects=args.subjects, seed=args.seed)
        text = "; ".join(t for t in (result.pop("text", None), bids.pop("text")) if t)
        result = result | bids | {"text": text}
    return result


def demo_run(args: argparse.Namespace) -> dict:
    from waistmodel.demo.robot_run import RunSpec, write_run

    trial_format = None if args.trial_format == "none" else args.trial_format
    paths = write_run(args.out, args.schedule, args.robot, RunSpec(seed=args.seed), trial_format)
    return paths | {"text": f"wrote a SIMULATED robot run of {args.schedule} to {args.out}"}


def bids_sheet(args: argparse.Namespace) -> dict:
    from waistmodel.bids_sheet import bids_sheet

    return bids_sheet(
        args.dataset,
        args.out,
        task=args.task,
        static_task=args.static_task,
        tracksys=args.tracksys,
    )


def track(args: argparse.Namespace) -> dict:
    from waistmodel.track.stage import run_track

    return run_track(
        args.schedule,
        robot_path=args.robot,
        log_path=args.log,
        out_dir=args.out,
        settings=settings_of("track", args),
        platform_trial=args.platform_trial,
    )


def export_ros2(args: argparse.Namespace) -> dict:
    from waistmodel.track.stage import run_export_ros2

    return run_export_ros2(args.schedule, args.out, settings=settings_of("track", args))


def _live_settings(args: argparse.Namespace) -> tuple[dict, dict]:
    """The ingest and model settings of ``live``: ``--config``'s two sections, then each key of
    ``--settings`` in the section that has it (a key neither has is refused by the ingest's)."""
    from waistmodel.settings import DEFAULTS

    given = args.settings
    extra = {}
    if given:
        try:
            extra = json.loads(given)
        except json.JSONDecodeError as exc:
            raise InputError(f"--settings is not a JSON object ({exc.msg})") from None
        if not isinstance(extra, dict):
            raise InputError("--settings must be a JSON object, e.g. '{\"min_cycles\": 8}'")
    sections = {}
    for stage in ("model", "ingest"):
        part = {k: v for k, v in extra.items() if k in DEFAULTS[stage]}
        if stage == "ingest":
            part |= {k: v for k, v in extra.items() if k not in DEFAULTS["model"]}
        args.settings = json.dumps(part) if part else None
        sections[stage] = settings_of(stage, args)
    args.settings = given
    return sections["ingest"], sections["model"]


def live(args: argparse.Namespace) -> dict:
    from waistmodel.live import run_live

    ingest_settings, model_settings = _live_settings(args)
    return run_live(
        args.stream,
        args.subject,
        args.out,
        mapping=args.markers,
        precision=args.precision,
        max_duration_s=args.max_duration,
        page=args.page,
        ingest_settings=ingest_settings,
        model_settings=model_settings,
    )


def demo_stream(args: argparse.Namespace) -> dict:
    from waistmodel.live import run_demo_stream

    return run_demo_stream(
        args.file,
        name=args.name,
        speed=args.speed,
        irregular=args.irregular,
        unit=args.unit,
        wait_s=args.wait,
    )
