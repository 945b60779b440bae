"""The rationality judgments: order, reasons, the set-aside drift rule, the judge command."""

import json

import numpy as np
import pandas as pd
import pytest

from waistmodel import cli
from waistmodel.cli import main
from waistmodel.errors import InputError
from waistmodel.model.judge import cycle_means, judge_axis, read_cycle_table
from waistmodel.model.stage import run_judge
from waistmodel.settings import stage_settings

SETTINGS = stage_settings("model")


def table(a0, r2=None, n=None, rmse=None, amplitude=40.0):
    """A per-cycle table with the given columns (others constant)."""
    a0 = np.asarray(a0, dtype=float)
    frame = pd.DataFrame(
        {
            "cycle": np.arange(1, a0.size + 1),
            "a0": a0,
            "a1": amplitude,
            "b1": 0.0,
            "w": 0.05,
            "amplitude": amplitude,
            "r2": 0.999 if r2 is None else r2,
        }
    )
    if n is not None:
        frame["N"] = n
    if rmse is not None:
        frame["rmse"] = rmse
    return frame


def test_judgments_run_in_order_and_keep_the_first_reason():
    a0 = [5.0, 5.3, 4.8, 5.1, 5.2, 4.9, 5.0, 5.1, 0.0, 30.0]
    n = [120, 121, 119, 60, 120, 122, 118, 120, 120, 50]  # cycles 4 and 10 short
    r2 = [0.999] * 10
    r2[3] = 0.9  # cycle 4 also fits badly: it keeps the first reason
    r2[6] = 0.98  # cycle 7: R² below 0.985
    rmse = [1.0] * 10
    rmse[7] = 2.5  # cycle 8: RMSE above 5 % of the 40 mm amplitude
    judged = judge_axis(table(a0, r2=r2, n=n, rmse=rmse), SETTINGS)
    reasons = dict(zip(judged["cycle"], judged["reason"], strict=True))
    assert reasons[4] == "incomplete cycle" and reasons[10] == "incomplete cycle"
    assert reasons[7] == "excessive fitting residual"
    assert reasons[8] == "excessive fitting residual"
    assert reasons[9] == ">3σ"  # a0 = 0 against the 4.8 … 5.3 of the rest
    assert judged.loc[judged["kept"], "reason"].isna().all()
    assert judged["kept"].sum() == 5


def test_drift_sets_aside_min_and_max_of_the_kept_and_judges_them_too():
    a0 = np.array([8.0, 8.4, 7.7, 8.2, 8.1, 7.9, 8.3, 8.0, 2.0, 9.0, -20.0])
    r2 = np.full(a0.size, 0.999)
    r2[10] = 0.5  # the smallest a0 is rejected first, so it is not the one set aside
    judged = judge_axis(table(a0, r2=r2), SETTINGS)
    assert judged.loc[8, "set_aside"] == "min" and judged.loc[9, "set_aside"] == "max"
    assert judged["set_aside"].notna().sum() == 2
    rest = a0[:8]
    mean, sd = rest.mean(), rest.std(ddof=1)
    expected = np.abs(a0 - mean) > 3 * sd
    expected[10] = False  # already rejected by the residual judgment
    assert judged.loc[expected, "reason"].eq(">3σ").all()
    assert judged.loc[:9, "kept"].tolist() == (~expected[:10]).tolist()
    assert not judged.loc[8, "kept"] and not judged.loc[9, "kept"]  # 2.0 and 9.0 both drift


def test_drift_sigma_sets_the_band_and_the_label():
    a0 = [8.0, 8.4, 7.7, 8.2, 8.1, 7.9, 8.3, 8.0, 7.0, 9.0]
    strict = judge_axis(table(a0), SETTINGS | {"drift_sigma": 2.0})
    assert set(strict["reason"].dropna()) == {">2σ"}
    assert judge_axis(table(a0), SETTINGS | {"drift_sigma": 10.0})["kept"].all()


def test_equal_centres_are_not_drift_and_few_cycles_skip_the_drift_judgment():
    assert judge_axis(table([6.0] * 8), SETTINGS)["kept"].all()
    few = judge_axis(table([1.0, 50.0, 3.0]), SETTINGS)
    assert few["kept"].all() and few["set_aside"].isna().all()


def test_a_table_without_n_or_rmse_judges_r2_only():
    a0 = [5.0, 5.1, 4.9, 5.0, 5.2, 5.1]
    r2 = [0.999, 0.98, 0.999, 0.999, 0.999, 0.999]
    judged = judge_axis(table(a0, r2=r2), SETTINGS)
    assert judged["reason"].tolist() == [None, "excessive fitting residual", None, None, None, None]


def test_nan_fits_are_rejected_not_kept():
    a0 = [5.0, 5.1, 4.9, 5.0, 5.2, np.nan]
    r2 = [0.999] * 5 + [np.nan]
    judged = judge_axis(table(a0, r2=r2), SETTINGS)
    assert judged["kept"].tolist() == [True] * 5 + [False]


def test_means_are_over_the_kept_cycles():
    frame = table([1.0, 2.0, 3.0, 100.0], amplitude=np.array([10.0, 20.0, 30.0, 99.0]))
    frame["kept"] = [True, True, True, False]
    means = cycle_means(frame)
    assert means["a0"] == pytest.approx(2.0) and means["amplitude"] == pytest.approx(20.0)


@pytest.mark.parametrize(
    ("key", "value"), [("r2_min", 1.5), ("point_count_tolerance", 0), ("drift_sigma", -1)]
)
def test_out_of_range_settings_are_refused(key, value, tmp_path, capsys):
    """Refused once, where the stage takes its settings (the judgments get them checked)."""
    with pytest.raises(InputError, match=f"{key}: .* is not allowed"):
        stage_settings("model", {key: value})
    path = write(tmp_path / "t.csv", "cycle,a0,a1,b1,w,r2\n1,0,1,0,0.1,0.99\n")
    assert main(["judge", str(path), "--settings", json.dumps({key: value})]) == 2
    assert key in capsys.readouterr().err


def write(path, text):
    path.write_text(text, encoding="utf-8")
    return path


CSV = """cycle,a0,a1,b1,w,amplitude,r2,paper_label
1,5.0,30,1,0.05,30.0167,0.999,
2,5.2,31,0,0.05,31.0,0.97,Excessive fitting residual
3,4.9,29,2,0.05,29.069,0.999,
4,5.2,30,-1,0.05,30.0167,0.999,
5,4.8,30,0,0.05,30.0,0.999,(min)
6,5.1,30,0,0.05,30.0,0.999,
7,5.25,30,0,0.05,30.0,0.999,(max)
"""
AMPLITUDES_KEPT = [30.0167, 29.069, 30.0167, 30.0, 30.0, 30.0]


def test_run_judge_reports_each_cycle_and_the_means(tmp_path):
    result = run_judge(write(tmp_path / "t.csv", CSV), SETTINGS)
    assert [c["kept"] for c in result["cycles"]] == [True, False, True, True, True, True, True]
    assert result["cycles"][1]["reason"] == "excessive fitting residual"
    assert [c["set_aside"] for c in result["cycles"]][4:] == ["min", None, "max"]
    assert result["mean"]["amplitude"] == pytest.approx(np.mean(AMPLITUDES_KEPT))
    assert set(result["mean"]) >= {"a0", "a1", "b1", "w", "amplitude"}
    assert "Excessive fitting residual" in result["text"]  # the printed label beside ours


def test_the_judge_command_prints_json_and_refuses_bad_tables(tmp_path, capsys):
    good = write(tmp_path / "t.csv", CSV)
    assert cli.main(["judge", str(good), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert set(printed) >= {"cycles", "mean"}
    assert set(printed["cycles"][0]) == {"cycle", "kept", "reason", "set_aside"}
    bad = write(tmp_path / "bad.csv", CSV.replace("0.97", "n/a"))
    assert cli.main(["judge", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.csv" in err and "line 3" in err and "r2" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty"),
        ("cycle,a0,a1\n1,2,3\n", "missing column"),
        ("cycle,a0,a1,b1,w,r2\n", "no cycles"),
        ("cycle,a0,a1,b1,w,r2\n1,1,1,1,0.05,0.9\n1,1,1,1,0.05,0.9\n", "twice"),
    ],
)
def test_unreadable_tables_name_the_file_and_the_problem(tmp_path, text, match):
    path = write(tmp_path / "table.csv", text)
    with pytest.raises(InputError, match=match) as info:
        read_cycle_table(path)
    assert "table.csv" in str(info.value)


def test_every_cycle_rejected_is_an_error(tmp_path):
    path = write(tmp_path / "t.csv", CSV.replace("0.999", "0.9"))
    with pytest.raises(InputError, match="every cycle was rejected"):
        run_judge(path, SETTINGS)


def test_amplitude_is_computed_when_the_table_lacks_it(tmp_path):
    path = write(tmp_path / "t.csv", "cycle,a0,a1,b1,w,r2\n1,0,3,4,0.05,0.99\n")
    assert read_cycle_table(path)["amplitude"].tolist() == [5.0]
