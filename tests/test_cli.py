"""The `neme` command end to end on a small synthetic dataset."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest
from conftest import figures_in_html

from neme.behaviours import NAMES
from neme.cli import main
from neme.io.mcap import read_recording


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
    assert not re.search(r"<script[^>]*src=\"https?:", html)  # plotly.js inlined: opens offline
    assert "window.Plotly" in html or "Plotly=" in html.replace(" ", "")
    [fig] = figures_in_html(out)
    titles = {a.text for a in fig.layout.annotations}  # the subplots' titles
    assert {"Left arm (rad)", "Motor currents (A)"} <= titles
    rec = read_recording(_first_recording(small_dataset))
    joint = next(t for t in fig.data if t.name == "l_elbow")
    assert 100 < len(joint.x) <= 4000  # min/max decimated, extremes kept
    elbow = rec.channels["joints"].column("l_elbow")
    assert min(joint.y) == pytest.approx(elbow.min()) and max(joint.y) == pytest.approx(elbow.max())


def test_a_bad_file_gives_a_clear_error_not_a_traceback(tmp_path):
    bad = tmp_path / "notes.mcap"
    bad.write_text("this is not an MCAP file")
    proc = subprocess.run(
        [sys.executable, "-m", "neme.cli", "info", str(bad)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert "notes.mcap" in proc.stderr and "Traceback" not in proc.stderr
    missing = subprocess.run(
        [sys.executable, "-m", "neme.cli", "info", str(tmp_path / "absent.mcap")],
        capture_output=True,
        text=True,
    )
    assert missing.returncode == 2 and "absent.mcap" in missing.stderr


def test_every_error_the_library_raises_on_purpose_derives_from_neme_error():
    import inspect
    import pkgutil

    import app
    import neme
    from neme.errors import NemeError

    classes = {}
    for pkg in (neme, app):
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            module = __import__(info.name, fromlist=["_"])
            for name, obj in vars(module).items():
                if (
                    inspect.isclass(obj)
                    and issubclass(obj, Exception)
                    and obj.__module__ == info.name
                ):
                    classes[f"{info.name}.{name}"] = obj
    assert len(classes) > 40
    assert [n for n, c in classes.items() if not issubclass(c, NemeError)] == []
    # the built-in bases callers rely on are kept
    from neme.io.atomic import TargetExistsError
    from neme.recording import RecordingError

    assert issubclass(RecordingError, ValueError) and issubclass(TargetExistsError, FileExistsError)


def test_a_user_error_is_one_line_with_exit_code_2_and_debug_shows_its_traceback(tmp_path):
    bad = tmp_path / "notes.mcap"
    bad.write_text("this is not an MCAP file")
    plain = subprocess.run(
        [sys.executable, "-m", "neme.cli", "info", str(bad)], capture_output=True, text=True
    )
    assert plain.returncode == 2 and "Traceback" not in plain.stderr
    assert plain.stderr.strip().count("\n") == 0 and plain.stderr.startswith("neme info: error:")
    debug = subprocess.run(
        [sys.executable, "-m", "neme.cli", "--debug", "info", str(bad)],
        capture_output=True,
        text=True,
    )
    assert debug.returncode == 2 and "Traceback" in debug.stderr
    assert debug.stderr.rstrip().endswith(plain.stderr.strip())


def test_a_bug_is_not_dressed_as_a_user_error(monkeypatch):
    import argparse

    import neme.cli as cli

    def buggy(args: argparse.Namespace) -> int:
        import numpy as np

        return int(np.zeros(3).reshape(2, 2).sum())  # numpy's ValueError: a bug, not the user's

    real = cli.build_parser

    def parser():
        p = real()
        p._subparsers._group_actions[0].choices["robots"].set_defaults(func=buggy)
        return p

    monkeypatch.setattr(cli, "build_parser", parser)
    with pytest.raises(ValueError, match="reshape"):
        main(["robots"])
