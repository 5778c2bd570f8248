"""`bench calibrate damage`: the damage constants come from a command that writes the file the
scoring reads (issue 23), refuses what it cannot calibrate, and updates only what it measured."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dfgrasp.cli import main
from dfgrasp.env import damage_calibration as cal
from dfgrasp.errors import ConfigError
from dfgrasp.scoring.damage import MODEL_RATIOS, RATIOS_FILE, ModelRatio, read_ratios


def _reading(produce: str, seed: int, k_d: float, k_e: float) -> cal.Reading:
    # three turns around the given medians
    ratios = np.array([[k_d * 0.9, k_e * 0.8], [k_d, k_e], [k_d * 1.3, k_e * 1.1]])
    return cal.Reading(produce, seed, f"{produce}-{seed:03d}", ratios)


def test_the_scoring_reads_the_calibrated_file():
    assert read_ratios(RATIOS_FILE) == MODEL_RATIOS
    doc = json.loads(RATIOS_FILE.read_text())
    assert doc["command"].startswith("bench calibrate damage")
    assert doc["seeds"] == [0, 1, 2] and doc["turns_deg"] == [0.0, 22.5, 45.0]


def test_a_partial_calibration_updates_its_types_and_keeps_the_others(tmp_path):
    out = tmp_path / "ratios.json"
    out.write_text(RATIOS_FILE.read_text())
    readings = [_reading("grape", s, 0.5 + 0.1 * s, 0.3) for s in range(3)]
    readings.append(cal.Reading("grape", 3, "grape-003", None, ("flex did not settle",)))
    # k_d of the nine pinches: 0.45 0.5 0.54 0.6 0.63 0.65 0.7 0.78 0.91; the failed one counts not
    assert cal.medians(readings) == {"grape": pytest.approx((0.63, 0.3))}
    cal.write_ratios(readings, seeds=4, path=out)
    written = read_ratios(out)
    assert written["grape"] == ModelRatio(0.63, 0.3)
    assert {k: v for k, v in written.items() if k != "grape"} == \
        {k: v for k, v in MODEL_RATIOS.items() if k != "grape"}
    assert list(written) == list(MODEL_RATIOS)  # the catalog's order kept
    summary = cal.summary(readings, MODEL_RATIOS)
    assert "grape-003: not read (flex did not settle)" in summary
    assert f"{MODEL_RATIOS['grape'].indentation:.2f}" in summary and "0.63" in summary


def test_types_without_a_flex_are_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "ratios.json"
    assert main(["calibrate", "damage", "--produce", "banana,grape", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "banana: no deformable variant to calibrate" in err and "grape" in err
    assert not out.exists()


@pytest.mark.parametrize(("text", "message"), [
    ('{"ratios": {"grape": {"indentation": 0.7}}}', "bench calibrate damage"),
    ('{"ratios": {"grape": {"indentation": "x", "strain": 1}}}', "bench calibrate damage"),
    ("[]", "must hold a JSON object"),
])
def test_a_damaged_ratio_file_is_named(tmp_path, text, message):
    bad = tmp_path / "ratios.json"
    bad.write_text(text)
    with pytest.raises(ConfigError, match=f"ratios.json.*{message}"):
        read_ratios(bad)


@pytest.mark.slow
def test_recalibrating_a_type_reproduces_its_shipped_ratios(tmp_path):
    """`bench calibrate damage --produce grape` gives the file's grape ratios (45 s of CPU)."""
    readings = cal.calibrate(["grape"], seeds=3, progress=False)
    out = cal.write_ratios(readings, seeds=3, path=tmp_path / "ratios.json")
    assert read_ratios(out)["grape"] == MODEL_RATIOS["grape"]
