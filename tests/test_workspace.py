"""The data root as one Workspace: a lab's own recordings end to end, each recording with its
own robot's kinematics, the split rule, and the listings the CLI and the app share."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import write_policy, write_untrained_neme

from neme.cli import main
from neme.io.mcap import write_recording
from neme.recording import Recording
from neme.workspace import (
    DatasetManifest,
    ManifestError,
    UnknownClassifierError,
    UnknownRecordingError,
    Workspace,
)

#: A lab's people, the split each is in, and the robot each session was recorded on.
LAB = {"ana": "train", "ben": "train", "cleo": "validation", "dan": "test"}


def lab_recording(index: int, person: str, robot: str = "ergoCubSN001") -> Recording:
    """A one-minute session, as a lab's logger would save it: its own ids, no synthetic extras."""
    from neme.synth import draw_subject, generate_session

    rec = generate_session(draw_subject(index + 1, seed=3), minutes=1.0, seed=100 + index)
    meta = dataclasses.replace(
        rec.meta, id=f"{person}_take1", subject=person, robot=robot, source="lab", extra={}
    )
    return dataclasses.replace(rec, meta=meta)


def write_lab(root: Path, manifest: dict, robots: dict[str, str] | None = None) -> Path:
    for i, person in enumerate(LAB):
        rec = lab_recording(i, person, (robots or {}).get(person, "ergoCubSN001"))
        write_recording(root / "recordings" / f"{rec.meta.id}.mcap", rec)
    (root / "dataset.json").write_text(json.dumps(manifest, indent=2))
    return root


def lab_splits() -> dict:
    return {"splits": {s: [p for p, sp in LAB.items() if sp == s] for s in set(LAB.values())}}


@pytest.fixture(scope="module")
def lab(tmp_path_factory) -> Path:
    """A lab's folder: four MCAP recordings and a hand-written manifest of subjects by split."""
    return write_lab(tmp_path_factory.mktemp("lab"), lab_splits())


# ---------------------------------------------------------------------------------------
# a lab's own recordings, end to end
# ---------------------------------------------------------------------------------------
def test_a_lab_manifest_of_splits_only_lists_its_recordings_by_subject(lab):
    ws = Workspace(lab)
    assert ws.manifest.synthetic is None and ws.manifest.recordings is None
    assert [r.id for r in ws.recordings()] == [f"{p}_take1" for p in sorted(LAB)]
    assert [r.id for r in ws.recordings("train")] == ["ana_take1", "ben_take1"]
    assert [r.id for r in ws.recordings("test")] == ["dan_take1"]
    rec = ws.read("dan_take1")
    assert rec.rate_hz == pytest.approx(10.0) and rec.meta.subject == "dan"


@pytest.mark.slow
def test_a_lab_trains_evaluates_and_scores_a_policy_through_the_cli_and_the_library(
    lab, tmp_path, capsys
):
    from neme.classifier.datasets import load_dataset
    from neme.evaluation.scoring import score_policy

    ws = Workspace(lab)
    out = ws.classifier_dir("lstm_L32")
    train = ["train", "--dataset", str(lab), "--out", str(out), "--hidden", "8"]
    train += ["--window", "8", "--stride", "4", "--eval-stride", "4", "--epochs", "1", "--quiet"]
    assert main(train) == 0
    capsys.readouterr()
    assert ws.default_classifier().path == out
    data = load_dataset(lab)
    assert data.identity["seed"] is None
    assert data.identity["subjects"] == {
        "train": ["ana", "ben"],
        "validation": ["cleo"],
        "test": ["dan"],
    }
    assert [s.id for s in data.splits["test"]] == ["dan_take1"]

    assert main(["evaluate", str(out), "--dataset", str(lab), "--json"]) == 0
    assert list(json.loads(capsys.readouterr().out)["recordings"]) == ["dan_take1"]
    assert main(["info", str(lab)]) == 0
    info = capsys.readouterr().out
    assert "4 recordings" in info and "seed" not in info

    test = ws.read_split("test")
    write_policy(lab, "mine", test, {"epoch_01": 0.02, "epoch_02": 0.2})
    assert main(["score", "--data", str(lab), "--quiet", "--json"]) == 0
    [cli] = json.loads(capsys.readouterr().out)
    assert cli["policy"] == "mine" and cli["neme"]["name"] == "lstm_L32"
    assert main(["report", "--data", str(lab), "--out", str(tmp_path / "r"), "--quiet"]) == 0
    assert (tmp_path / "r" / "table2.csv").is_file()

    lib = score_policy(ws.policy("mine"), test, out, cache=False, progress=False)
    by_row = {(r["checkpoint"], r["behaviour"]): r for r in cli["rows"]}
    for r in lib.rows.to_dict("records"):
        mine = by_row[(r["checkpoint"], r["behaviour"])]
        for key in ("mA", "mF1", "dtw"):
            got = np.nan if mine[key] is None else mine[key]
            assert got == pytest.approx(r[key], nan_ok=True), (r["behaviour"], key)
    avg = lib.per_checkpoint()
    assert avg["dtw"].iloc[0] < avg["dtw"].iloc[1]  # the noisier checkpoint is further away


def test_recordings_listed_by_the_manifest_need_no_synthetic_field(tmp_path):
    root = write_lab(
        tmp_path,
        {
            "splits": {"train": ["ana", "ben"], "test": ["dan"]},
            "recordings": [
                {"id": "ana_take1", "subject": "ana"},
                {"id": "ben_take1", "path": "recordings/ben_take1.mcap", "subject": "ben"},
                {"id": "dan_take1", "subject": "dan", "split": "test", "session": 1},
                {"id": "cleo_take1", "subject": "cleo", "split": "validation"},
            ],
        },
    )
    ws = Workspace(root)
    assert {s: [r.id for r in ws.recordings(s)] for s in ("train", "validation", "test")} == {
        "train": ["ana_take1", "ben_take1"],
        "validation": ["cleo_take1"],
        "test": ["dan_take1"],
    }
    assert ws.splits()["validation"] == []  # cleo is placed by the entry's own split


# ---------------------------------------------------------------------------------------
# each recording with its own robot
# ---------------------------------------------------------------------------------------
def test_a_recording_made_on_sn002_is_scored_with_sn002_kinematics(
    shared_robots, tmp_path, monkeypatch, capsys
):
    from neme.evaluation.scoring import score_policy
    from robot_model import Kinematics, load_ergocub, load_urdf
    from robot_model.model import MODEL_PATH_VARIABLES

    for variable in MODEL_PATH_VARIABLES:
        monkeypatch.delenv(variable, raising=False)
    monkeypatch.setenv("GAZEBO_MODEL_PATH", str(shared_robots))
    root = write_lab(tmp_path, lab_splits(), robots={"dan": "ergoCubSN002"})
    ws = Workspace(root)
    [rec] = ws.read_split("test")
    assert rec.meta.robot == "ergoCubSN002"
    sn002_urdf = (shared_robots / "ergoCub" / "robots" / "ergoCubSN002" / "model.urdf").resolve()
    assert ws.robot_choice(rec.meta.robot).urdf == sn002_urdf
    kin = ws.kinematics(rec)
    assert kin is ws.kinematics_for("ergoCubSN002")  # loaded once
    sn002 = Kinematics(load_urdf(sn002_urdf, [shared_robots.resolve()], visuals=False))
    embedded = Kinematics(load_ergocub(prefer_real=False, visuals=False))
    np.testing.assert_allclose(kin.keypoints(rec.joints), sn002.keypoints(rec.joints))
    head = kin.keypoint_frames.index("head")
    moved = np.abs(kin.keypoints(rec.joints) - embedded.keypoints(rec.joints))[:, head]
    assert moved.max() > 1e-3  # the two robots' heads differ by millimetres

    write_untrained_neme(root, [rec], hidden=8)
    write_policy(root, "mine", [rec], {"epoch_01": 0.1})
    assert main(["score", "--data", str(root), "--quiet", "--json", "--no-cache"]) == 0
    [cli] = json.loads(capsys.readouterr().out)
    dtw = {r["behaviour"]: r["dtw"] for r in cli["rows"]}

    def dtw_with(kinematics):
        s = score_policy(
            ws.policy("mine"), [rec], ws.default_classifier().path,
            kinematics=kinematics, cache=False, progress=False,
        )  # fmt: skip
        return dict(zip(s.rows["behaviour"], s.rows["dtw"]))

    with_sn002, with_embedded = dtw_with(sn002), dtw_with(embedded)
    assert dtw["all"] == pytest.approx(with_sn002["all"], rel=1e-9)  # JSON keeps 10 digits
    assert abs(with_sn002["all"] - with_embedded["all"]) > 1e-6 * with_sn002["all"]
    assert dtw_with(None)["all"] == pytest.approx(with_sn002["all"], rel=1e-12)  # the default


# ---------------------------------------------------------------------------------------
# the split rule and strictness
# ---------------------------------------------------------------------------------------
SPLITS = {"train": ["ana"], "validation": ["cleo"], "test": ["dan"]}


def manifest(*recordings: dict, **other) -> DatasetManifest:
    return DatasetManifest.from_dict({"splits": SPLITS, "recordings": list(recordings), **other})


def test_an_entry_agreeing_with_its_subjects_split_or_without_one_is_in_that_split():
    m = manifest(
        {"id": "a1", "subject": "ana", "split": "train"},
        {"id": "a2", "subject": "ana"},
        {"id": "x1", "subject": "xavier", "split": "test"},
        {"id": "y1", "subject": "yves"},
    )
    assert [m.split_of(r) for r in m.recordings] == ["train", "train", "test", None]


def test_an_entry_disagreeing_with_its_subjects_split_is_refused_naming_both():
    with pytest.raises(ManifestError) as e:
        manifest({"id": "ana_take7", "subject": "ana", "split": "test"})
    msg = str(e.value)
    assert "'ana_take7'" in msg and "'test'" in msg and "'train'" in msg and "'ana'" in msg


def test_a_subject_in_two_splits_and_unknown_split_names_are_refused():
    with pytest.raises(ManifestError, match="'ana' is in splits 'train' and 'test'"):
        DatasetManifest.from_dict({"splits": {"train": ["ana"], "test": ["ana"]}})
    with pytest.raises(ManifestError, match="unknown split 'holdout'"):
        DatasetManifest.from_dict({"splits": {"holdout": ["ana"]}})
    with pytest.raises(ManifestError, match="recording 'a1': unknown split 'dev'"):
        manifest({"id": "a1", "subject": "ana", "split": "dev"})


def test_unknown_keys_are_refused_naming_the_key(tmp_path):
    with pytest.raises(ManifestError, match=r"unknown DatasetManifest field\(s\) \['seed'\]"):
        manifest(seed=3)  # the synthetic world's seed belongs in its own section
    with pytest.raises(ManifestError, match=r"recording 'a1'.*\['subjetc'\]"):
        manifest({"id": "a1", "subject": "ana", "subjetc": "ana"})
    with pytest.raises(ManifestError, match=r"synthetic.*\['colour'\]"):
        manifest(synthetic={"seed": 0, "minutes": 1.0, "colour": "red"})
    (tmp_path / "dataset.json").write_text(json.dumps({"splits": SPLITS, "sessions": []}))
    with pytest.raises(ManifestError, match=r"dataset.json: unknown .*\['sessions'\]"):
        Workspace(tmp_path).recordings()


def test_paths_outside_the_root_duplicate_ids_and_a_missing_manifest_are_refused(tmp_path):
    with pytest.raises(ManifestError, match="must be relative"):
        manifest({"id": "a1", "subject": "ana", "path": "../elsewhere/a1.mcap"})
    with pytest.raises(ManifestError, match="'a1' is listed twice"):
        manifest({"id": "a1", "subject": "ana"}, {"id": "a1", "subject": "dan"})
    with pytest.raises(ManifestError, match="no dataset.json in .*neme synth"):
        Workspace(tmp_path).recordings()


def test_a_synthetic_manifest_of_the_first_format_is_still_read(small_dataset, tmp_path):
    ws = Workspace(small_dataset)
    new = json.loads(ws.manifest_path.read_text())
    old = {"format": "neme-synth-dataset/1", **new.pop("synthetic"), **new}
    old["format"] = "neme-synth-dataset/1"
    (tmp_path / "dataset.json").write_text(json.dumps(old))
    m = Workspace(tmp_path).manifest
    assert m == ws.manifest and m.synthetic.seed == 11
    assert DatasetManifest.from_dict(m.to_dict()) == m


def test_the_synthetic_world_writes_the_manifest_with_its_own_section(small_dataset):
    doc = json.loads((small_dataset / "dataset.json").read_text())
    assert list(doc) == ["format", "splits", "recordings", "synthetic"]
    assert doc["synthetic"]["seed"] == 11 and len(doc["synthetic"]["subjects"]) == 3
    ws = Workspace(small_dataset)
    for r in ws.recordings():
        assert r.split == ws.split_of(r)  # its entries' splits agree with the subjects'


# ---------------------------------------------------------------------------------------
# listings shared by the CLI and the app
# ---------------------------------------------------------------------------------------
def test_the_workspace_lists_classifiers_policies_and_trial_logs_as_the_cli_and_app_do(
    eval_root, tmp_path
):
    import shutil

    from app.catalog import DataRoot
    from app.evaluate import EvaluationData

    root = tmp_path / "root"
    shutil.copytree(eval_root, root)
    shutil.copytree(root / "neme" / "lstm_L32", root / "runs" / "sweep" / "lstm" / "checkpoint")
    shutil.copytree(root / "neme" / "lstm_L32", root / "neme" / "another")
    (root / "policies" / "noisy" / "trials.csv").write_text(
        "policy,checkpoint,subject,trial,behaviour,success\nnoisy,1,s1,1,wave,1\n"
    )
    (root / "trials.csv").write_text(
        "policy,checkpoint,subject,trial,behaviour,success\noracle,replay,s1,1,wave,0\n"
    )
    ws = Workspace(root)
    names = [c.name for c in ws.classifiers()]
    assert names == ["another", "lstm_L32", "runs/sweep/lstm"]
    assert ws.default_classifier().name == "lstm_L32"
    assert [n for n, _ in DataRoot(root).neme_checkpoints()] == names
    app = EvaluationData(ws)
    assert app.nemes() == names and app.default_neme == "lstm_L32"
    assert [p.name for p in ws.policies()] == ["noisy", "oracle"] == app.policies()
    logs = ws.trial_logs(extra=[tmp_path / "extra.csv"])
    assert logs == [
        tmp_path / "extra.csv",
        root / "policies" / "noisy" / "trials.csv",
        root / "trials.csv",
    ]
    rates = ws.success_rates()
    assert set(rates["policy"]) == {"noisy", "oracle"}
    assert set(app.success()["policy"]) == {"noisy", "oracle"}
    with pytest.raises(UnknownClassifierError, match="known: another, lstm_L32, runs/sweep/lstm"):
        ws.classifier("../neme/lstm_L32")
    with pytest.raises(UnknownRecordingError, match="known: "):
        ws.read("../recordings/x")
    shutil.rmtree(root / "neme" / "lstm_L32")
    assert Workspace(root).default_classifier().name == "another"


def test_the_catalogue_takes_subjects_and_splits_from_the_manifest(lab):
    from app.catalog import DataRoot

    rows = {e.id: (e.subject, e.split, e.frames) for e in DataRoot(lab).recordings()}
    assert rows == {
        "ana_take1": ("ana", "train", 600),
        "ben_take1": ("ben", "train", 600),
        "cleo_take1": ("cleo", "validation", 600),
        "dan_take1": ("dan", "test", 600),
    }


def test_bench_logs_are_trial_logs_and_a_policys_robot_trials_take_precedence(eval_root, tmp_path):
    import shutil

    from conftest import write_bench_log

    root = tmp_path / "root"
    shutil.copytree(eval_root, root, ignore=shutil.ignore_patterns("trials.csv"))
    noisy_bench = write_bench_log(
        root / "policies" / "noisy" / "bench" / "trials.csv",
        "noisy",
        {"epoch_01": {"s1": 9, "s2": 7}, "epoch_02": {"s1": 4, "s2": 2}},
    )
    oracle_bench = write_bench_log(
        root / "policies" / "oracle" / "bench" / "trials.csv", "oracle", {"replay": {"s1": 10}}
    )
    ws = Workspace(root)
    assert ws.trial_logs() == [noisy_bench, oracle_bench]
    rates = ws.success_rates().set_index(["policy", "checkpoint", "behaviour"])
    assert set(rates["source"]) == {"bench"}
    assert rates.loc[("noisy", "epoch_01", "overall"), "sr"] == pytest.approx(100 * 16 / 20)
    assert rates.loc[("noisy", "epoch_02", "wave"), "trials"] == 20

    # real deployments of noisy appear: its rates are theirs alone, the bench's are not pooled
    robot = root / "policies" / "noisy" / "trials.csv"
    robot.write_text(
        "policy,checkpoint,subject,trial,behaviour,success\n"
        "noisy,epoch_01,ana,1,wave,1\nnoisy,epoch_01,ana,2,wave,0\n"
    )
    assert ws.trial_logs() == [robot, oracle_bench]
    rates = ws.success_rates()
    noisy = rates[rates["policy"] == "noisy"].set_index(["checkpoint", "behaviour"])
    assert list(noisy.index) == [("epoch_01", "wave"), ("epoch_01", "overall")]
    assert noisy.loc[("epoch_01", "wave"), "trials"] == 2
    assert noisy.loc[("epoch_01", "wave"), "sr"] == pytest.approx(50.0)
    assert set(noisy["source"]) == {"robot"}
    assert set(rates.loc[rates["policy"] == "oracle", "source"]) == {"bench"}

    # robot trials of oracle in <root>/trials.csv and a bench log given as an extra file:
    # each policy is rated on its robot trials only
    (root / "trials.csv").write_text(
        "policy,checkpoint,subject,trial,behaviour,success\noracle,replay,bo,1,pick,0\n"
    )
    rates = ws.success_rates(extra=[noisy_bench])
    assert set(rates["source"]) == {"robot"}
    oracle = rates[rates["policy"] == "oracle"].set_index("behaviour")
    assert oracle.loc["overall", "trials"] == 1 and oracle.loc["overall", "sr"] == 0.0
    assert rates.loc[rates["policy"] == "noisy", "trials"].max() == 2
