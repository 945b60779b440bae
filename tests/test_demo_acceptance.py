"""The demo cohort against its truth: every subject's model, every planted abnormal cycle."""

import numpy as np
import pytest

from helpers import model_of
from waistmodel.demo import synth

SPECS = synth.demo_specs(20)
REASONS = {">3σ": ">3σ", "incomplete": "incomplete cycle"}


@pytest.mark.parametrize("spec", SPECS, ids=[s.subject for s in SPECS])
def test_demo_subject_matches_its_truth(spec):
    truth, cycles, params = model_of(spec)
    assert params["amplitude_x_mm"] == pytest.approx(truth["amplitude_x_mm"], rel=0.02)
    assert params["amplitude_y_mm"] == pytest.approx(truth["amplitude_y_mm"], rel=0.02)
    x_rows = cycles[cycles["axis"].str.upper() == "X"].reset_index(drop=True)
    start_s = (x_rows["start_frame"].to_numpy() - 1) / spec.rate_hz
    end_s = (x_rows["end_frame"].to_numpy() - 1) / spec.rate_hz
    rejected = {int(c) for c in x_rows.loc[~x_rows["kept"], "cycle"]}
    planted_rows = set()
    for planted in truth["planted_abnormal"]:
        # the found cycle that overlaps the planted one the most
        overlap = np.minimum(end_s, planted["end_s"]) - np.maximum(start_s, planted["start_s"])
        row = x_rows.iloc[int(np.argmax(overlap))]
        assert overlap.max() > 0.8 * (planted["end_s"] - planted["start_s"])
        both = cycles[cycles["cycle"] == row["cycle"]]
        assert not row["kept"], planted
        assert any(REASONS[planted["reason"]] in str(r) for r in both["reason"]), (planted, both)
        planted_rows.add(int(row["cycle"]))
    tail = int(x_rows["cycle"].iloc[-1])  # the trial stops part-way through a revolution
    assert x_rows["reason"].iloc[-1] == "incomplete cycle"
    clean_rejected = rejected - planted_rows - {tail}
    assert len(clean_rejected) <= 1, clean_rejected
