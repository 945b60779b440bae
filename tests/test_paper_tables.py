"""The paper's Tables 1–2 through our judgments, and a round trip from the tables to a trial."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from waistmodel import cli
from waistmodel.errors import InputError
from waistmodel.model.judge import judge_axis, read_cycle_table
from waistmodel.paper.rerun import COMPARISON_COLUMNS, published_tables_dir, run_paper
from waistmodel.settings import stage_settings

ROOT = Path(__file__).resolve().parents[1]
TABLES = ROOT / "config" / "paper"
SETTINGS = stage_settings("model")


def by_hand(table: pd.DataFrame) -> dict:
    """The rule computed directly from the printed numbers (no N, no RMSE: R² then drift)."""
    kept = table[table["r2"] >= SETTINGS["r2_min"]]
    low, high = kept["a0"].idxmin(), kept["a0"].idxmax()
    rest = kept.drop(index=[low, high])["a0"]
    band = SETTINGS["drift_sigma"] * rest.std(ddof=1)
    drift = kept.index[(kept["a0"] - rest.mean()).abs() > band]
    return {
        "residual": set(table.loc[table["r2"] < SETTINGS["r2_min"], "cycle"]),
        "min": int(table.loc[low, "cycle"]),
        "max": int(table.loc[high, "cycle"]),
        "drift": set(table.loc[drift, "cycle"]),
    }


def decisions(judged: pd.DataFrame, reason: str) -> set:
    return set(judged.loc[judged["reason"] == reason, "cycle"])


def test_table1_sets_aside_cycles_8_and_10_and_flags_10_as_drift():
    table = read_cycle_table(TABLES / "table1_x.csv")
    expected = by_hand(table)
    judged = judge_axis(table, SETTINGS)
    assert decisions(judged, "excessive fitting residual") == expected["residual"] == {1, 4}
    aside = judged.set_index("cycle")["set_aside"]
    assert aside[expected["min"]] == "min" and aside[expected["max"]] == "max"
    assert (expected["min"], expected["max"]) == (8, 10)
    assert decisions(judged, ">3σ") == expected["drift"] == {10}
    # cycle 8 is the smallest a0 but stays inside the band (2.98 SD)
    assert judged.set_index("cycle").loc[8, "kept"]


def test_table2_keeps_every_cycle_and_sets_aside_its_own_extremes():
    table = read_cycle_table(TABLES / "table2_y.csv")
    expected = by_hand(table)
    judged = judge_axis(table, SETTINGS)
    assert expected["residual"] == set() and expected["drift"] == set()
    assert judged["kept"].all()
    aside = judged.set_index("cycle")["set_aside"].dropna().to_dict()
    assert aside == {expected["min"]: "min", expected["max"]: "max"} == {3: "min", 12: "max"}


def test_run_paper_lists_every_row_beside_its_printed_label(tmp_path):
    result = run_paper(tmp_path, tables_dir=TABLES)
    comparison = pd.read_csv(tmp_path / "comparison.csv")
    tables = pd.read_csv(tmp_path / "tables.csv", keep_default_na=False)
    assert tuple(comparison.columns) == COMPARISON_COLUMNS
    assert len(tables) == 15 + 13
    t1 = tables[tables["table"] == "table1"].set_index("cycle")
    # where the print and our rule differ, the row says so and why
    assert not t1.loc[9, "agrees"] and ">3σ" in t1.loc[9, "note"]
    assert not t1.loc[10, "agrees"] and t1.loc[10, "ours_reason"] == ">3σ"
    assert not t1.loc[6, "agrees"] and "RMSE" in t1.loc[6, "note"]
    assert t1.loc[1, "agrees"] and t1.loc[8, "agrees"]
    t2 = tables[tables["table"] == "table2"].set_index("cycle")
    assert not t2.loc[8, "agrees"] and t2.loc[3, "ours_set_aside"] == "min"
    kept = read_cycle_table(TABLES / "table1_x.csv").query("cycle not in [1, 4, 10]")
    assert result["amplitude_x_mm"] == pytest.approx(kept["amplitude"].mean())
    assert f"a'x = {kept['amplitude'].mean():.4f}" in result["text"]


def test_the_published_tables_ship_with_the_package_and_a_folder_without_them_is_refused(
    tmp_path, monkeypatch
):
    assert published_tables_dir().resolve() == TABLES.resolve()  # config/paper links there
    monkeypatch.chdir(tmp_path)  # no repository around: the package's own copy is used
    assert run_paper(tmp_path / "out")["amplitude_x_mm"] == pytest.approx(34.7524, abs=1e-4)
    with pytest.raises(InputError, match=r"no table1_x\.csv"):
        run_paper(tmp_path / "again", tables_dir=tmp_path)
    assert not (tmp_path / "again" / "comparison.csv").exists()


WAIST_RADIUS_MM = 120.0
RATE_HZ = 100.0


def synthetic_trial(table: pd.DataFrame, axis: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A trial whose cycles follow ``table`` exactly on ``axis``, preceded by 1.5 s of standing.

    Cycle k has N_k = round(2π/w_k) samples of the printed a0 + a1 cos(w i) + b1 sin(w i). The
    other axis is a companion q_k(i) = 60 sin(w_k i + ε_k) mm that puts the cycle boundaries
    where the table's cycles meet, by construction: a1 > 0 in every printed row, so each cycle
    starts at the table axis' maximum while q is just past zero (ε_k > 0), and each cycle ends
    just before q turns positive again (w(N − 1) + ε < 2π because ε < w/2). The phase about
    the twist centre therefore passes the start direction exactly between the last sample of one
    cycle and the first of the next; the first cycle's ε is the smallest, so its start direction
    (the segmentation's reference) is the earliest. Table 1 lies on X with q on +Y (front, then
    left); Table 2 on Y with q on −X (left, then back): both twist counter-clockwise.
    Returns time (s), the horizontal pelvis path (n, 2) and the first sample of every cycle.
    """
    assert (table["a1"] > 0).all()
    cycles, companions, starts = [], [], []
    position = standing = int(1.5 * RATE_HZ)
    for k, row in enumerate(table.itertuples(index=False)):
        i = np.arange(round(2 * np.pi / row.w))
        epsilon = (0.05 if k == 0 else 0.35) * row.w
        cycles.append(row.a0 + row.a1 * np.cos(row.w * i) + row.b1 * np.sin(row.w * i))
        companions.append(60.0 * np.sin(row.w * i + epsilon))
        starts.append(position)
        position += i.size
    p = np.concatenate([np.zeros(standing), *cycles])
    q = np.concatenate([np.zeros(standing), *companions])
    path = np.column_stack([p, q]) if axis == "x" else np.column_stack([-q, p])
    return np.arange(p.size) / RATE_HZ, path, np.array(starts)


def write_marker_csv(path: Path, time_s: np.ndarray, path_mm: np.ndarray) -> None:
    """Four waist markers front/back/left/right at ±r about the centre; lab frame = subject."""
    offsets = {"front": (1, 0), "back": (-1, 0), "left": (0, 1), "right": (0, -1)}
    columns = {"time": np.round(time_s, 6)}
    for name, (ox, oy) in offsets.items():
        columns[f"{name}_x"] = path_mm[:, 0] + WAIST_RADIUS_MM * ox
        columns[f"{name}_y"] = path_mm[:, 1] + WAIST_RADIUS_MM * oy
        columns[f"{name}_z"] = np.full(time_s.size, 1000.0)
    pd.DataFrame(columns).to_csv(path, index=False, float_format="%.10f")


@pytest.mark.parametrize(("name", "axis"), [("table1_x.csv", "x"), ("table2_y.csv", "y")])
def test_round_trip_from_the_printed_rows_to_a_trial_and_back(tmp_path, name, axis):
    table = read_cycle_table(TABLES / name)
    time_s, path_mm, starts = synthetic_trial(table, axis)
    raw = tmp_path / "trial.csv"
    write_marker_csv(raw, time_s, path_mm)
    out = tmp_path / "subject"
    ingest = ["ingest", str(raw), "--out", str(out), "--settings", '{"lowpass_hz": null}']
    assert cli.main(ingest) == 0
    assert cli.main(["model", str(out), "--leg-length", "1000"]) == 0
    cycles = pd.read_csv(out / "cycles.csv")
    found = cycles[cycles["axis"] == axis].reset_index(drop=True)
    assert len(found) == len(table)
    frames = pd.read_parquet(out / "pelvis.parquet")["frame"].to_numpy()
    assert found["start_frame"].tolist() == frames[starts].tolist()
    assert found["N"].tolist() == np.round(2 * np.pi / table["w"]).astype(int).tolist()
    np.testing.assert_allclose(found["amplitude"], table["amplitude"], rtol=1e-3)
    np.testing.assert_allclose(found["w"], table["w"], atol=1e-4)
    np.testing.assert_allclose(found[["a0", "a1", "b1"]], table[["a0", "a1", "b1"]], atol=1e-6)
