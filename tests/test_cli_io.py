"""The interchange commands end to end: neme import (robot-logger .mat), neme robots,
neme export and neme import-labels (round trip through each label format)."""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np
import pytest

from neme.cli import main
from neme.io.labels import LabelStore
from neme.recording import Segment

sys.path.insert(0, str(Path(__file__).parent))
from test_robometry import T0, make_log


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_neme_import_writes_a_10_hz_recording_and_names_the_robot(tmp_path, capsys):
    from neme.io.mcap import read_recording

    log = tmp_path / "robot_logger_device_2024.mat"
    make_log(log, seconds=12.0, yarp_robot_name="ergoCubSN001")
    before = _sha(log)
    assert main(["import", str(log), "--out", str(tmp_path / "recs"), "--quiet"]) == 0
    out = capsys.readouterr().out
    rec = read_recording(next((tmp_path / "recs").glob("*.mcap")))
    assert rec.rate_hz == pytest.approx(10.0, rel=0.02) and rec.meta.robot == "ergoCubSN001"
    assert "ergoCubSN001" in out and _sha(log) == before  # the log is only read
    assert main(["import", str(log), "--channels"]) == 0
    assert "joints_state::positions" in capsys.readouterr().out


def test_neme_import_of_a_log_without_currents_lists_what_it_has(tmp_path, capsys):
    log = tmp_path / "no_currents.mat"
    make_log(log, seconds=5.0, drop=("motors_state::currents",))
    assert main(["import", str(log), "--out", str(tmp_path / "recs"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "motors_state::currents" in err and "joints_state::positions" in err


def test_neme_robots_lists_the_descriptions_of_the_model_path(shared_robots, monkeypatch, capsys):
    monkeypatch.setenv("GAZEBO_MODEL_PATH", str(shared_robots))
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    assert "ergoCubSN001" in out and "ergoCubSN002" in out and "GAZEBO_MODEL_PATH" in out


@pytest.fixture()
def labelled(tmp_path):
    from neme.io.mcap import write_recording
    from neme.recording import Recording

    t = T0 + np.arange(300) / 10.0
    rec = Recording.from_arrays(
        t,
        joints=np.zeros((300, 21)),
        walking=np.zeros((300, 3)),
        currents=np.zeros((300, 8)),
        id="lab1",
    )
    path = write_recording(tmp_path / "lab1.mcap", rec)
    segs = [
        Segment(T0 + 1.0, T0 + 4.5, "wave", author="ana"),
        Segment(T0 + 6.0, T0 + 12.0, "pick", author="ben"),
    ]
    LabelStore(path).save(segs, author="ana", expected_version=0)
    return Path(path), segs


@pytest.mark.parametrize(
    "fmt, name",
    [
        ("csv", "lab1.labels.csv"),
        ("json", "lab1.labels.json"),
        ("labelstudio", "lab1.labelstudio.json"),
        ("eaf", "lab1.eaf"),
    ],
)
def test_export_then_import_labels_round_trips(labelled, tmp_path, capsys, fmt, name):
    path, segs = labelled
    before = _sha(path)
    assert main(["export", str(path), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "lab1.labelled.mcap").is_file() and _sha(path) == before
    LabelStore(path).save([], author="carl", expected_version=1)  # labels lost meanwhile
    assert main(["import-labels", str(path), str(tmp_path / "out" / name), "--author", "dan"]) == 0
    state = LabelStore(path).load()
    assert state.version == 3
    assert [
        (s.behaviour, round(s.start_s - T0, 3), round(s.end_s - T0, 3)) for s in state.segments
    ] == [(s.behaviour, round(s.start_s - T0, 3), round(s.end_s - T0, 3)) for s in segs]
