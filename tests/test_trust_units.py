"""Trust, second pass, per function: one person per unit, the model's quality, implausible motion,
the progress page's change between sessions, what pages print, the demo's extreme trials and the
command line's help."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from waistmodel.cli import build_parser, main
from waistmodel.cohort import Trial, Unit
from waistmodel.demo import synth
from waistmodel.demo.writers import write_trial
from waistmodel.errors import InputError
from waistmodel.model.identity import one_person_problem
from waistmodel.model.quality import implausible_motion, model_quality
from waistmodel.outputs import read_arrow, read_json
from waistmodel.report.page import number
from waistmodel.report.progress import session_change
from waistmodel.settings import DEFAULTS

MODEL = DEFAULTS["model"]


@pytest.fixture(scope="module")
def two_people(tmp_path_factory):
    """S01 and S13's demo trials (the same marker layout, other people), and S02's two trials."""
    root = tmp_path_factory.mktemp("people")
    specs = {s.subject: s for s in synth.demo_specs(13)}
    for name in ("S01", "S13"):
        spec = dataclasses.replace(specs[name], hurried_cycle=None)
        trial = synth.simulate(spec)
        write_trial(root / f"{name}.c3d", trial["time_s"], trial["labels"],
                          trial["points_mm"], prefix=spec.prefix)  # fmt: skip
        assert main(["ingest", str(root / f"{name}.c3d"), "--out", str(root / name)]) == 0
    return root


def test_ingest_records_the_trial_s_own_measures_of_the_person(two_people):
    body = read_arrow(two_people / "S01" / "pelvis.parquet")[1]["body"]
    assert body["layout"] == "corners"
    # the demo's pelvis: ASIS 240 mm apart, PSIS 90 mm (synth._OFFSETS); its leg length H
    assert body["pelvis_width_mm"] == pytest.approx(240.0, abs=1.0)
    assert body["cluster_mm"]["back_left-back_right"] == pytest.approx(90.0, abs=1.0)
    assert len(body["cluster_mm"]) == 6
    truth = next(s for s in synth.demo_specs(1) if s.subject == "S01").leg_length_mm
    assert body["leg_length_mm"] == pytest.approx(truth, abs=2.0)


def test_two_people_in_one_unit_are_refused_naming_both_trials_and_figures(two_people, capsys):
    out = two_people / "unit"
    status = main(["model", str(two_people / "S01"), str(two_people / "S13"), "--out", str(out)])
    assert status == 2
    error = capsys.readouterr().err.strip()
    assert "\n" not in error
    assert "trials 1 (" in error and "S01.c3d) and 2 (" in error and "S13.c3d) cannot be" in error
    assert "capture names subject 'Sub01' in one and 'Sub13' in the other" in error
    first, second = (
        read_arrow(two_people / n / "pelvis.parquet")[1]["body"]["leg_length_mm"]
        for n in ("S01", "S13")
    )
    assert f"leg length (hip-ankle markers) {first:.1f} vs {second:.1f} mm" in error
    assert not out.exists()


def _meta(path, **body):
    base = {"layout": "cross", "leg_length_mm": 900.0, "pelvis_width_mm": 320.0,
            "cluster_mm": {"left-right": 320.0, "back-front": 260.0}}  # fmt: skip
    return {"source": {"path": path}, "body": base | body}


@pytest.mark.parametrize(
    ("body", "named"),
    [
        ({"leg_length_mm": 925.0}, "max_leg_length_change_mm = 20"),
        ({"pelvis_width_mm": 340.0}, "max_pelvis_width_change_mm = 15"),
        ({"cluster_mm": {"left-right": 320.0, "back-front": 290.0}}, "back to front 260.0 vs"),
        ({"layout": "corners"}, "different waist marker sets (cross vs corners layout)"),
    ],
)
def test_each_measure_beyond_its_limit_refuses_the_pair(body, named):
    problem = one_person_problem([("t1", _meta("a.trc")), ("t2", _meta("b.trc", **body))], MODEL)
    assert problem.startswith("trials t1 (a.trc) and t2 (b.trc) cannot be one person: ")
    assert named in problem


def test_one_person_within_the_limits_is_one_person():
    near = {"leg_length_mm": 915.0, "pelvis_width_mm": 330.0}  # placement moves a little
    trials = [("1", _meta("a.trc")), ("2", _meta("b.trc", **near)), ("3", _meta("c.trc"))]
    assert one_person_problem(trials, MODEL) is None
    assert one_person_problem([("1", {"source": {}}), ("2", {"source": {}})], MODEL) is None


def test_poor_data_makes_the_model_uncertain_past_the_config_thresholds():
    params = {"cycles_kept": 6, "cycles_complete": 14, "amplitude_x_mm": 67.75,
              "amplitude_y_mm": 90.0}  # fmt: skip
    precision = {"ci95": {"amplitude_x_mm": [46.6, 88.9], "amplitude_y_mm": [88.0, 92.0]}}
    quality = model_quality(params, precision, MODEL)
    assert quality["uncertain"] and len(quality["reasons"]) == 2
    assert quality["interval_fraction"]["x"] == pytest.approx((88.9 - 46.6) / 2 / 67.75)
    assert "6 of 14 complete cycles kept" in quality["reasons"][0]
    assert "a'x 95 % interval 46.6-88.9 mm (±31 %)" in quality["reasons"][1]
    good = params | {"cycles_kept": 13, "amplitude_x_mm": 80.0}
    precise = {"ci95": {"amplitude_x_mm": [77.0, 83.0], "amplitude_y_mm": [88.0, 92.0]}}
    assert model_quality(good, precise, MODEL)["uncertain"] is False
    loose = MODEL | {"max_interval_fraction": 0.5, "min_kept_fraction": 0.4}
    assert model_quality(params, precision, loose)["uncertain"] is False
    none = model_quality(good, {"ci95": None, "ci95_reason": "only 4 kept cycle(s)"}, MODEL)
    assert none["uncertain"] and "no 95 % interval" in none["reasons"][0]


def test_postural_sway_at_0_15_hz_gives_an_uncertain_model(tmp_path):
    spec = dataclasses.replace(synth.demo_specs(1)[0], sway_mm=40.0, sway_hz=0.15,
                               hurried_cycle=None, jump_cycle=None)  # fmt: skip
    trial = synth.simulate(spec)
    write_trial(tmp_path / "sway.c3d", trial["time_s"], trial["labels"], trial["points_mm"])
    assert main(["ingest", str(tmp_path / "sway.c3d"), "--out", str(tmp_path)]) == 0
    assert main(["model", str(tmp_path)]) == 0
    quality = read_json(tmp_path / "model.json")["quality"]
    assert quality["uncertain"], quality


def test_implausible_motion_is_refused_at_the_model_stage(tmp_path, capsys):
    assert main(["demo-cohort", "--out", str(tmp_path / "raw"), "--subjects", "1",
                 "--amplitude", "300", "400", "--twist-hz", "1.26"]) == 0  # fmt: skip
    truth = json.loads((tmp_path / "raw" / "S01.truth.json").read_text())
    assert truth["amplitude_x_mm"] == pytest.approx(300, rel=0.1)
    assert truth["omega_hz"] == pytest.approx(1.26, rel=0.05)
    assert main(["ingest", str(tmp_path / "raw" / "S01.c3d"), "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    assert main(["model", str(tmp_path)]) == 2
    error = capsys.readouterr().err.strip()
    assert "implausible for a waist twist" in error and "max_amplitude_mm = 200" in error
    assert "max_twist_hz = 1" in error and "\n" not in error
    assert not (tmp_path / "model.json").exists()
    ok = {"amplitude_x_mm": 80.0, "amplitude_y_mm": 100.0, "omega_hz": 0.25}
    assert implausible_motion(ok, MODEL) is None


def test_a_change_between_sessions_is_judged_against_the_cycles_own_variability():
    rng = np.random.default_rng(1)
    before = 80 * (1 + 0.1 * rng.standard_normal(14))
    same = 80 * (1 + 0.1 * rng.standard_normal(14))
    grown = 95 * (1 + 0.1 * rng.standard_normal(14))
    unchanged = session_change(before, same, seed=3)
    assert unchanged["lo"] < unchanged["change"] < unchanged["hi"] and not unchanged["beyond"]
    changed = session_change(before, grown, seed=3)
    assert changed["lo"] > 0 and changed["beyond"]
    assert changed["change"] == pytest.approx(grown.mean() - before.mean())
    assert session_change(before, grown, seed=3) == changed  # seeded: the same page twice


def test_pages_print_no_negative_zero():
    assert number(-0.00001) == "0.0000" and number(-0.00001, 2) == "0.00"
    assert number(-0.5, 2) == "-0.50"


def test_a_multi_trial_unit_says_its_note_once():
    note = "SYNTHETIC demo volunteer (trc, cross labels)"
    trials = [Trial("t1", "a", 2, notes=note), Trial("t2", "b", 3, notes=f"{note}; second trial")]
    assert Unit("S02", "S02", None, trials).notes == f"{note}; second trial"


def test_demo_cohort_options_refuse_what_is_not_a_trial(capsys):
    assert main(["demo-cohort", "--out", "x", "--twist-hz", "0"]) == 2
    assert "--twist-hz must be a positive number" in capsys.readouterr().err


def test_the_command_line_help_is_in_the_readme_order_and_explains_every_option():
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices  # the parser's own table
    assert list(commands)[:6] == ["inspect", "ingest", "model", "judge", "plan", "cables"]
    for name, sub in commands.items():
        for action in sub._actions:
            if action.option_strings and action.dest != "help":
                assert action.help, f"{name} {action.option_strings}"
                takes = action.nargs != 0 and not isinstance(action.const, bool)
                if takes and action.type is not None and action.choices is None:
                    assert action.metavar, f"{name} {action.option_strings} has no metavar"


def test_an_old_config_key_names_its_replacement():
    from waistmodel.settings import config_problems, stage_settings

    with pytest.raises(InputError, match="max_centre_spread_fraction"):
        stage_settings("model", {"max_centre_step_fraction": 0.25})
    config = {"cohort": "c", "raw_root": "r", "robot": "x"} | {k: {} for k in DEFAULTS}
    config["model"]["max_centre_step_fraction"] = 0.25
    (problem,) = config_problems(config)
    assert problem.startswith("model.max_centre_step_fraction: no longer a setting; ")
