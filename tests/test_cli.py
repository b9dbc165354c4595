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


# train and sweep: options built from the config dataclasses -----------------------------------
def _parsed(*argv: str):
    from neme.cli import build_parser

    return build_parser().parse_args(list(argv))


def test_train_options_default_to_the_config_dataclasses():
    import dataclasses

    from neme.classifier.models import ModelConfig
    from neme.classifier.train import TrainConfig

    args = _parsed("train", "--dataset", "d", "--out", "o")
    model, train = ModelConfig(), TrainConfig()
    for f in dataclasses.fields(ModelConfig):
        if f.name not in ("input_dim", "num_classes", "options"):
            assert getattr(args, f.name) == getattr(model, f.name), f.name
    for f in dataclasses.fields(TrainConfig):
        if f.name not in ("model", "features"):
            assert getattr(args, f.name) == getattr(train, f.name), f.name
    # the documented flags and their defaults
    assert (args.architecture, args.window, args.lr, args.batch_size) == ("lstm", 32, 1e-3, 256)
    assert (args.eval_stride, args.weight_decay, args.threads, args.quiet) == (1, 1e-2, 2, False)
    given = _parsed(
        "train", "--dataset", "d", "--out", "o", "--arch", "mamba2", "--window", "16",
        "--weight-decay", "0", "--batch-size", "8", "--boundary", "pure",
    )  # fmt: skip
    assert (given.architecture, given.window, given.weight_decay) == ("mamba2", 16, 0.0)
    assert (given.batch_size, given.boundary) == (8, "pure")


def test_sweep_options_default_to_the_sweep_config():
    from neme.classifier.sweep import SweepConfig

    args = _parsed("sweep", "--dataset", "d", "--out", "o")
    d = SweepConfig()
    assert (args.grid, args.seeds, args.workers) == (d.grid, list(d.seeds), d.workers)
    assert args.architectures is None is d.architectures and args.windows is None is d.windows
    given = _parsed(
        "sweep", "--dataset", "d", "--out", "o", "--arch", "lstm", "mamba", "--windows", "16",
        "--seeds", "3", "4", "--grid", "paper",
    )  # fmt: skip
    config = SweepConfig(given.grid, given.seeds, given.workers, given.architectures, given.windows)
    assert config == SweepConfig("paper", (3, 4), 2, ("lstm", "mamba"), (16,))


def test_synth_and_policy_train_options_default_to_their_configs():
    from neme.evaluation.policies import PolicyConfig
    from neme.synth import SynthConfig

    assert _parsed("synth", "--out", "o").difficulty == SynthConfig().difficulty
    args = _parsed("policy", "train", "--dataset", "d")
    assert (args.epochs, args.seed) == (PolicyConfig().epochs, PolicyConfig().seed) == (12, 0)
    assert _parsed("policy", "train", "--dataset", "d", "--epochs", "3").epochs == 3
    d = PolicyConfig()
    assert (args.variant, args.architecture, args.data_fraction) == (d.variant, "lstm", 1.0)
    assert args.name is None  # the baselines, unless a policy is named


@pytest.mark.parametrize(
    "argv, listed",
    [
        (["train", "--arch", "nope"], "lstm', 'transformer', 'xlstm', 'mamba', 'mamba2'"),
        (["train", "--boundary", "nope"], "'keep', 'drop', 'pure'"),
        (["sweep", "--arch", "lstm", "nope"], "lstm', 'transformer', 'xlstm', 'mamba', 'mamba2'"),
        (["sweep", "--grid", "nope"], "'paper', 'reduced'"),
    ],
)
def test_an_unknown_choice_is_refused_by_argparse_listing_the_choices(argv, listed, capsys):
    with pytest.raises(SystemExit) as refused:
        _parsed(argv[0], "--dataset", "d", "--out", "o", *argv[1:])
    assert refused.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'nope'" in err and listed in err


def test_train_help_lists_the_options_with_their_help(capsys):
    with pytest.raises(SystemExit):
        _parsed("train", "--help")
    out = capsys.readouterr().out
    assert "--arch {lstm,transformer,xlstm,mamba,mamba2}" in out
    assert "window length L in frames at 10 Hz" in out and "--eval-stride" in out


def test_commands_other_than_train_and_sweep_do_not_import_torch():
    code = (
        "import sys; from neme.cli import build_parser; "
        "build_parser().parse_args(['info', 'x.mcap']); print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
