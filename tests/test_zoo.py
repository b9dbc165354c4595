"""`neme zoo`: a policy zoo trained, rolled out, scored and benched in one resumable call."""

from __future__ import annotations

import hashlib
import json
import math
import shutil

import pytest

pytest.importorskip("mujoco")

from conftest import write_untrained_neme

from neme.cli import main
from neme.evaluation.policies import PolicyConfig, PolicyExistsError, ensure_policy
from neme.evaluation.policies.episodes import _split_entries, read_episodes
from neme.evaluation.success import read_trials
from neme.evaluation.zoo import STAGES, ZooConfig, ZooError, ZooMember, build_zoo, default_zoo
from neme.io.rollouts import load_policy
from neme.workspace import Workspace

TINY = dict(epochs=2, hidden=8, window=4, horizon=2)


def tiny_zoo(**changes) -> ZooConfig:
    """Three members: an LSTM, a Transformer and an LSTM on a quarter of the data."""
    members = (
        ZooMember("lstm_s0", PolicyConfig("full", seed=0, **TINY)),
        ZooMember("tf_s0", PolicyConfig("full", architecture="transformer", seed=0, **TINY)),
        ZooMember("lstm_d25_s0", PolicyConfig("full", seed=0, data_fraction=0.25, **TINY)),
    )
    return ZooConfig(members, behaviours=("still",), trials=1, **changes)


def snapshot(root) -> dict[str, tuple[str, int]]:
    """Every file under ``policies/``: its content hash and modification time."""
    return {
        str(p.relative_to(root)): (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
        for p in sorted((root / "policies").rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def zoo_root(small_dataset, tmp_path_factory):
    root = tmp_path_factory.mktemp("zoo") / "data"
    shutil.copytree(small_dataset, root)
    write_untrained_neme(root, Workspace(root).read_split("test"), hidden=8)
    result = build_zoo(root, tiny_zoo(), progress=False)
    return root, result


def test_the_default_zoo_has_both_xbg_variants_a_transformer_and_a_quarter_of_the_data():
    zoo = default_zoo()
    configs = {m.name: m.config for m in zoo.members}
    assert zoo.checkpoints >= 72 and all(c.epochs == 12 for c in configs.values())
    assert {configs[f"xbg_s{s}"].variant for s in range(3)} == {"full"}
    assert {configs[f"xbg_rgb_s{s}"].variant for s in range(3)} == {"image2d"}
    assert {configs[f"tf_s{s}"].architecture for s in range(2)} == {"transformer"}
    assert [configs[f"xbg_d25_s{s}"].data_fraction for s in range(2)] == [0.25, 0.25]
    assert (
        len({(c.variant, c.architecture, c.data_fraction, c.seed) for c in configs.values()}) == 10
    )


@pytest.mark.slow  # the zoo fixture trains and benches 3 policies (about a minute)
def test_every_member_is_trained_with_its_config_then_scored_and_benched(zoo_root):
    root, result = zoo_root
    zoo = tiny_zoo()
    subjects = Workspace(root).manifest.splits["test"]
    assert [m.name for m in result.members] == list(zoo.names)
    for report in result.members:
        member = zoo.member(report.name)
        policy = load_policy(root / "policies" / member.name)
        assert policy.checkpoint_names == ("epoch_01", "epoch_02")
        fields = {k: v for k, v in policy.meta["training"].items() if k in member.config.to_dict()}
        assert PolicyConfig.from_dict(fields) == member.config
        ckpt = json.loads((policy.root / "checkpoints" / "epoch_02" / "config.json").read_text())
        assert ckpt["model"]["architecture"] == member.config.architecture
        assert policy.rollout_paths("epoch_02")  # rolled out on the test split
        assert list((policy.root / "scores").glob("*.json"))  # scored with the workspace's NeME
        trials = read_trials(policy.root / "bench" / "trials.csv")
        assert len(trials) == 2 * len(subjects)  # checkpoints x test subjects x 1 trial of still
        assert report.trained and report.scored == 2 and report.trials == len(trials)
        assert set(report.seconds) == set(STAGES) and min(report.seconds.values()) >= 0
        assert not (policy.root / "bench" / "episodes").exists()  # the zoo keeps only the log


@pytest.mark.slow  # the zoo fixture trains and benches 3 policies (about a minute)
def test_a_data_fraction_of_a_quarter_trains_on_the_first_quarter_of_each_recording(zoo_root):
    root, _ = zoo_root
    spec = PolicyConfig("full").observation
    lengths = [
        len(e.actions) for e in read_episodes(root, _split_entries(root, "train"), spec, "", False)
    ]
    w, h = TINY["window"], TINY["horizon"]

    def windows(name: str) -> dict:
        config = root / "policies" / name / "checkpoints" / "epoch_01" / "config.json"
        return json.loads(config.read_text())["extra"]["windows"]

    full, quarter = windows("lstm_s0"), windows("lstm_d25_s0")
    assert full["train"] == sum(n - w - h + 1 for n in lengths)
    assert quarter["train"] == sum(math.ceil(n / 4) - w - h + 1 for n in lengths)
    assert quarter["train"] < full["train"] / 3
    assert quarter["validation"] == full["validation"]  # validation stays whole


@pytest.mark.slow  # the zoo fixture trains and benches 3 policies (about a minute)
def test_a_rerun_trains_and_benches_nothing(zoo_root):
    root, _ = zoo_root
    before = snapshot(root)
    again = build_zoo(root, tiny_zoo(), progress=False)
    assert snapshot(root) == before
    assert not any(m.built for m in again.members)


@pytest.mark.slow  # the zoo fixture trains and benches 3 policies (about a minute)
def test_a_member_trained_differently_is_refused_before_anything_is_built(zoo_root):
    root, _ = zoo_root
    before = snapshot(root)
    members = (
        ZooMember("new_s0", PolicyConfig("full", seed=0, **TINY)),
        ZooMember("tf_s0", PolicyConfig("full", architecture="transformer", seed=1, **TINY)),
    )
    with pytest.raises(PolicyExistsError, match=r"tf_s0 \(seed: 0 -> 1\)"):
        build_zoo(root, ZooConfig(members, behaviours=("still",), trials=1), progress=False)
    assert snapshot(root) == before  # not even new_s0


@pytest.mark.slow  # the zoo fixture trains and benches 3 policies (about a minute)
def test_a_policy_trained_before_data_fraction_existed_is_kept(zoo_root, tmp_path):
    root, _ = zoo_root
    pdir = tmp_path / "lstm_s0"
    shutil.copytree(root / "policies" / "lstm_s0", pdir)
    manifest = pdir / "policy.json"
    meta = json.loads(manifest.read_text())
    del meta["training"]["data_fraction"]
    manifest.write_text(json.dumps(meta))
    assert ensure_policy(root, pdir, PolicyConfig("full", seed=0, **TINY), False) is False
    with pytest.raises(PolicyExistsError, match="data_fraction: 1.0 -> 0.5"):
        ensure_policy(root, pdir, PolicyConfig("full", data_fraction=0.5, **TINY), False)


def test_a_zoo_file_reads_back_and_unknown_fields_are_refused_naming_them(tmp_path):
    path = tiny_zoo().write(tmp_path / "zoo.json")
    assert ZooConfig.read(path) == tiny_zoo()
    d = json.loads(path.read_text())
    d["members"][1]["config"]["learning_rate"] = 1e-3
    path.write_text(json.dumps(d))
    with pytest.raises(ZooError, match=r"zoo.json: members\[1\]: member 'tf_s0': .*learning_rate"):
        ZooConfig.read(path)
    path.write_text(json.dumps({"members": [], "trails": 3}))
    with pytest.raises(ZooError, match=r"zoo.json: unknown ZooConfig field\(s\) \['trails'\]"):
        ZooConfig.read(path)
    with pytest.raises(ZooError, match="used more than once"):
        ZooConfig((ZooMember("a"), ZooMember("a")))
    with pytest.raises(ZooError, match="folder name"):
        ZooMember("../elsewhere")
    with pytest.raises(Exception, match=r"data_fraction=0 must be a number in \(0, 1\]"):
        PolicyConfig(data_fraction=0)


@pytest.mark.slow
def test_the_cli_builds_a_zoo_from_a_file_and_trains_a_named_policy(zoo_root, tmp_path, capsys):
    root, _ = zoo_root
    path = tiny_zoo().write(tmp_path / "zoo.json")
    assert main(["zoo", "--data", str(root), "--config", str(path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert all(f"{name} " in out and "kept" in out for name in tiny_zoo().names)
    assert "wall time per stage: train" in out and "bench" in out
    argv = ["policy", "train", "--dataset", str(root), "--name", "tf_d50", "--arch",
            "transformer", "--data-fraction", "0.5", "--epochs", "1", "--hidden", "8",
            "--window", "4", "--horizon", "2", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    assert "tf_d50" in capsys.readouterr().out
    training = load_policy(root / "policies" / "tf_d50").meta["training"]
    assert (training["architecture"], training["data_fraction"]) == ("transformer", 0.5)
    assert main(["policy", "train", "--dataset", str(root), "--arch", "transformer"]) == 2
    assert "--arch" in capsys.readouterr().err  # the baselines have fixed architectures


@pytest.mark.slow
def test_autoregressive_rollouts_from_the_cli_are_scored_as_their_own_columns(zoo_root, tmp_path):
    from neme.evaluation.scoring import score_policies

    root, _ = zoo_root
    data = tmp_path / "data"
    shutil.copytree(root, data, ignore=shutil.ignore_patterns("bench", "scores"))
    assert main(["policy", "rollout", "--data", str(data), "--policy", "lstm_s0",
                 "--autoregressive", "--quiet"]) == 0  # fmt: skip
    policy = load_policy(data / "policies" / "lstm_s0")
    tests = Workspace(data).manifest.splits["test"]
    for ck in policy.checkpoints:
        assert len(list((policy.root / "rollouts_ar" / ck.name).glob("*.npz"))) == len(tests)
    ws = Workspace(data)
    (scores,) = score_policies([policy], ws.read_split("test"), ws.default_classifier().path,
                               kinematics=ws.kinematics, progress=False)  # fmt: skip
    rows = scores.per_checkpoint()
    assert rows[["mA_ar", "mF1_ar", "dtw_ar"]].notna().all().all()
    # fed back its own joints, an undertrained policy drifts from the teleoperated motion
    assert (rows["dtw_ar"] >= rows["dtw"] - 1e-9).all()
