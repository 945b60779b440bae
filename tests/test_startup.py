"""Start-up cost: what each stage's process imports.

A cohort pays every stage's imports once per subject, so a stage command must not load a library
it does not use (issue: cohort throughput). Each stage runs here as the workflow runs it, in its
own interpreter on a demo subject, and reports the modules it loaded; no timing is asserted.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from waistmodel import synth

ROOT = Path(__file__).resolve().parents[1]

# what each stage's process must never import (scipy's heavy subpackages, the drawing stack)
HEAVY = ("scipy.signal", "scipy.interpolate", "scipy.stats", "scipy.optimize", "scipy.sparse")
FORBIDDEN = {
    "ingest": (*HEAVY, "matplotlib", "cv2", "pandas"),  # a C3D recording (TRC, CSV use pandas)
    "model": (*HEAVY, "matplotlib", "cv2"),
    "plan": (*HEAVY, "matplotlib", "cv2", "pandas"),  # model.json in, JSON and Parquet out
    "cables": (*HEAVY, "matplotlib", "cv2", "pandas"),  # plan in, CSV and JSON out
    "report": ("scipy", "pandas"),  # result files in, one HTML page out
}

_DRIVER = """
import json, sys
from waistmodel import cli
status = cli.main(sys.argv[1:])
print(json.dumps({"status": status, "modules": sorted(sys.modules)}))
"""


def _run(work: Path, *argv: str) -> set[str]:
    result = subprocess.run(
        [sys.executable, "-c", _DRIVER, *argv], cwd=work, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["status"] == 0, result.stderr
    return set(report["modules"])


@pytest.fixture(scope="module")
def loaded(tmp_path_factory) -> dict[str, set[str]]:
    """{stage: modules its process loaded} for one demo subject run through the five stages."""
    work = tmp_path_factory.mktemp("startup")
    synth.write_demo_cohort(work / "raw", n_subjects=1, seed=2023)
    shutil.copy(ROOT / "config" / "robot.yaml", work / "robot.yaml")
    out = work / "S01"
    return {
        "ingest": _run(work, "ingest", "raw/S01.c3d", "--out", "S01", "--subject", "S01"),
        "model": _run(work, "model", "S01", "--out", "S01"),
        "plan": _run(work, "plan", "--model", "S01/model.json", "--out", "S01/plan"),
        "cables": _run(
            work, "cables", "S01/plan", "--robot", "robot.yaml", "--out", "S01/cables.csv"
        ),
        "report": _run(work, "report", str(out), "--out", "S01/report.html"),
    }


@pytest.mark.parametrize("stage", sorted(FORBIDDEN))
def test_a_stage_loads_only_what_it_uses(loaded, stage):
    heavy = sorted(
        m for m in loaded[stage] for f in FORBIDDEN[stage] if m == f or m.startswith(f + ".")
    )
    assert not heavy, f"waistmodel {stage} imported {heavy[:5]}"


def test_the_check_sees_imports(loaded):
    """The driver does report lazy imports: the report draws with matplotlib, ingest reads C3D."""
    assert "matplotlib.figure" in loaded["report"]
    assert "ezc3d" in loaded["ingest"]


def test_the_fast_csv_writes_the_same_bytes_from_columns_as_from_a_frame(tmp_path):
    """The cable stage hands the writer its columns (no pandas); a DataFrame of the same columns,
    non-contiguous and integer columns included, gives the same file byte for byte."""
    import numpy as np
    import pandas as pd

    from waistmodel.outputs import OutputSet

    rng = np.random.default_rng(7)
    grid = rng.normal(scale=1e3, size=(5000, 3))
    columns = {
        "t_s": np.linspace(0.0, 4.999, 5000),
        "strided": grid[:, 1],  # a view with a stride
        "tiny": rng.normal(scale=1e-9, size=5000),  # rounds to 0 and -0
        "enc": rng.integers(-(2**40), 2**40, size=5000),
    }
    with OutputSet(tmp_path / "a") as files:
        files.csv("x.csv", columns, decimals=6)
    with OutputSet(tmp_path / "b") as files:
        files.csv("x.csv", pd.DataFrame(columns), decimals=6)
    written = (tmp_path / "a" / "x.csv").read_bytes()
    assert written == (tmp_path / "b" / "x.csv").read_bytes()
    assert b"-0," not in written and written.startswith(b"t_s,strided,tiny,enc\n")
    import pyarrow as pa

    from waistmodel.outputs import arrow_array, arrow_strings, arrow_table

    for values in (*columns.values(), columns["enc"] > 0):  # and the bit-packed booleans
        assert arrow_array(values).equals(pa.array(values))
    labels = ["LASI", "RASI", "", "Sub01:LPSI", "Wirbelsäule (2)"]  # empty and non-ASCII too
    assert arrow_strings(labels).equals(pa.array(labels))
    assert arrow_table(columns).equals(pa.table(columns))
    back = pd.read_csv(tmp_path / "a" / "x.csv")
    assert np.array_equal(back["enc"].to_numpy(), columns["enc"])
    assert np.allclose(back["strided"], grid[:, 1], atol=5e-7, rtol=0)


def test_parquet_from_columns_holds_what_a_frame_gives(tmp_path):
    """The plan stage hands the Parquet writer its columns (no pandas): the same Arrow types,
    values bit for bit (NaN stored as null, as from pandas) and 'waistmodel' metadata as from a
    DataFrame; only pandas' own schema key is gone, and pandas reads the same DataFrame back
    (RangeIndex, same dtypes)."""
    import numpy as np
    import pandas as pd
    import pyarrow.parquet as pq

    from waistmodel.outputs import OutputSet, read_parquet

    rng = np.random.default_rng(11)
    block = rng.normal(size=(997, 3))
    columns = {
        "t_s": np.linspace(0.0, 9.96, 997),
        "strided": block[:, 2],  # a view with a stride
        "nan": np.where(rng.random(997) < 0.1, np.nan, block[:, 0]),
        "valid": rng.random(997) < 0.7,  # 997 bits: a partial last byte
        "flag": np.zeros(997, bool)[::-1],  # a negative stride
        "count": rng.integers(-(2**40), 2**40, size=997),
        "small": rng.integers(0, 9, size=997).astype(np.int32),
    }
    meta = {"subject": "S01", "ka": 0.33}
    with OutputSet(tmp_path / "a") as files:
        files.parquet("x.parquet", columns, metadata=meta)
    with OutputSet(tmp_path / "b") as files:
        files.parquet("x.parquet", pd.DataFrame(columns), metadata=meta)
    ours, theirs = (pq.read_table(tmp_path / d / "x.parquet") for d in "ab")
    assert ours.schema.equals(theirs.schema, check_metadata=False)
    assert [f.nullable for f in ours.schema] == [f.nullable for f in theirs.schema]
    assert set(ours.schema.metadata) == {b"waistmodel"}
    assert ours.schema.metadata[b"waistmodel"] == theirs.schema.metadata[b"waistmodel"]
    assert ours.equals(theirs) and ours["nan"].null_count == np.isnan(columns["nan"]).sum() > 0
    assert [c.null_count for c in ours.columns] == [c.null_count for c in theirs.columns]
    for name, values in columns.items():
        back = ours[name].to_numpy(zero_copy_only=False)  # nulls come back as NaN
        assert back.dtype == values.dtype and back.tobytes() == values.tobytes(), name
    frame, stored = read_parquet(tmp_path / "a" / "x.parquet")
    reference = pd.read_parquet(tmp_path / "b" / "x.parquet")
    assert frame.equals(reference) and (frame.dtypes == reference.dtypes).all()
    assert isinstance(frame.index, pd.RangeIndex) and stored == meta
