"""The output writer: the fast CSV path and the Parquet writer give from a mapping of columns
what they give from a DataFrame of the same columns."""

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from waistmodel.outputs import OutputSet, read_parquet


def test_the_fast_csv_writes_the_same_bytes_from_columns_as_from_a_frame(tmp_path):
    """The cable stage hands the writer its columns; a DataFrame of the same columns,
    non-contiguous and integer columns included, gives the same file byte for byte."""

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
    back = pd.read_csv(tmp_path / "a" / "x.csv")
    assert np.array_equal(back["enc"].to_numpy(), columns["enc"])
    assert np.allclose(back["strided"], grid[:, 1], atol=5e-7, rtol=0)


def test_parquet_from_columns_holds_what_a_frame_gives(tmp_path):
    """The plan stage hands the Parquet writer its columns: the same Arrow types, values bit for
    bit (NaN stored as null, as from pandas) and 'waistmodel' metadata as from a DataFrame; only
    pandas' own schema key is absent, and pandas reads the same DataFrame back (RangeIndex, same
    dtypes)."""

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
