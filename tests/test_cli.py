"""The `neme` command end to end on a small synthetic dataset."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from neme.behaviours import NAMES
from neme.cli import main


def _first_recording(root):
    return sorted((root / "recordings").glob("*.mcap"))[0]


def test_synth_writes_recordings_and_a_manifest_with_subject_splits(small_dataset):
    manifest = json.loads((small_dataset / "dataset.json").read_text())
    files = sorted(p.name for p in (small_dataset / "recordings").glob("*.mcap"))
    assert files == sorted(r["id"] + ".mcap" for r in manifest["recordings"])
    splits = manifest["splits"]
    assert set(splits) == {"train", "validation", "test"}
    flat = [s for v in splits.values() for s in v]
    assert len(flat) == len(set(flat)) == 3  # each subject in exactly one split


def test_info_on_a_recording_lists_channels_rate_joints_and_segments(small_dataset, capsys):
    assert main(["info", str(_first_recording(small_dataset))]) == 0
    out = capsys.readouterr().out
    assert "recorded at 100 Hz, read at 10 Hz" in out
    for channel in ("joints", "walking", "currents", "human"):
        assert f"\n    {channel} " in out
    assert "neck_pitch, neck_roll, neck_yaw, camera_tilt" in out
    for name in NAMES:
        assert f"\n  {name} " in out
    assert "/joint_states" in out and "sensor_msgs/msg/JointState" in out


def test_info_on_a_dataset_summarises_splits(small_dataset, capsys):
    assert main(["info", str(small_dataset)]) == 0
    out = capsys.readouterr().out
    assert "3 recordings" in out
    for split in ("train", "validation", "test"):
        assert f"\n  {split}" in out


def test_plot_writes_a_self_contained_html_timeline(small_dataset, tmp_path):
    out = tmp_path / "rec.html"
    assert main(["plot", str(_first_recording(small_dataset)), "--out", str(out)]) == 0
    html = out.read_text()
    assert "plotly" in html and "Left arm (rad)" in html and "Motor currents (A)" in html
    assert not re.search(r"<script[^>]*src=\"https?:", html)  # plotly.js inlined: opens offline


def test_a_bad_file_gives_a_clear_error_not_a_traceback(tmp_path):
    bad = tmp_path / "notes.mcap"
    bad.write_text("this is not an MCAP file")
    proc = subprocess.run([sys.executable, "-m", "neme.cli", "info", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "notes.mcap" in proc.stderr and "Traceback" not in proc.stderr
    missing = subprocess.run([sys.executable, "-m", "neme.cli", "info", str(tmp_path / "absent.mcap")],
                             capture_output=True, text=True)
    assert missing.returncode == 2 and "absent.mcap" in missing.stderr
