"""The robot descriptions: the embedded ergoCub against the real SN001/SN002, loading, discovery."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from robot_model import (
    MODEL_PATH_VARIABLES,
    MeshNotFoundError,
    RobotModelError,
    URDFNotFoundError,
    URDFParseError,
    embedded_urdf,
    find_ergocub,
    load_ergocub,
    load_icub,
    load_urdf,
)
from robot_model.ergocub import generate

SHARED_ROBOTS = Path(__file__).resolve().parents[1].parent / "shared" / "robots"
SN001 = SHARED_ROBOTS / "ergoCub" / "robots" / "ergoCubSN001" / "model.urdf"
SN002 = SHARED_ROBOTS / "ergoCub" / "robots" / "ergoCubSN002" / "model.urdf"
needs_shared = pytest.mark.skipif(
    not SN001.is_file(), reason="../shared/robots (real ergoCub URDFs) absent"
)


@pytest.fixture(scope="module")
def embedded():
    return load_urdf(embedded_urdf(), source="embedded")


@pytest.fixture(scope="module")
def sn001():
    return load_urdf(SN001, visuals=False)


@pytest.fixture
def no_model_paths(monkeypatch):
    for var in MODEL_PATH_VARIABLES:
        monkeypatch.delenv(var, raising=False)
    return monkeypatch


def test_generator_output_equals_committed_urdf():
    committed = embedded_urdf().read_text(encoding="utf-8")
    assert generate.build_urdf() == committed, (
        "run `python -m robot_model.ergocub.generate` and commit"
    )
    assert generate.build_urdf() == generate.build_urdf()  # deterministic


def test_generator_check_mode_detects_stale_file(tmp_path):
    stale = tmp_path / "ergoCub.urdf"
    stale.write_text("<robot/>", encoding="utf-8")
    assert generate.main(["--output", str(stale), "--check"]) == 1
    assert generate.main(["--output", str(stale)]) == 0
    assert generate.main(["--output", str(stale), "--check"]) == 0


def test_embedded_model_has_the_expected_structure(embedded):
    model = embedded.model
    assert model.nq == 33
    for frame in (
        "root_link",
        "chest",
        "head",
        "realsense",
        "l_hand_palm",
        "r_hand_palm",
        "l_sole",
        "r_sole",
    ):
        assert model.existFrame(frame), frame
    assert embedded.visual_model is not None and embedded.visual_model.ngeoms > 40
    # every visual is a primitive and has a colour (renders without any mesh file)
    for geom in embedded.visual_model.geometryObjects:
        assert type(geom.geometry).__name__ in ("Box", "Cylinder", "Sphere"), geom.name
        assert geom.meshColor[3] > 0


def test_embedded_robot_stands_about_1_5_m_tall(embedded):
    model, data = embedded.model, embedded.model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    sole_z = data.oMf[model.getFrameId("l_sole")].translation[2]
    assert np.isclose(sole_z, data.oMf[model.getFrameId("r_sole")].translation[2])
    head = data.oMf[model.getFrameId("head")].translation[2]
    # the helmet's top is about 0.19 m above the head frame
    assert 1.35 < head + 0.19 - sole_z < 1.65


@needs_shared
def test_joint_names_limits_and_axes_equal_sn001(embedded, sn001):
    ours, real = embedded.model, sn001.model
    names = list(ours.names[1:])
    assert len(names) == 33
    for name in names:
        assert real.existJointName(name), name
        a, b = ours.joints[ours.getJointId(name)], real.joints[real.getJointId(name)]
        assert ours.lowerPositionLimit[a.idx_q] == pytest.approx(
            real.lowerPositionLimit[b.idx_q], abs=1e-12
        ), name
        assert ours.upperPositionLimit[a.idx_q] == pytest.approx(
            real.upperPositionLimit[b.idx_q], abs=1e-12
        ), name
        axis = [np.asarray(_motion_axis(m, j)) for m, j in ((ours, a), (real, b))]
        np.testing.assert_allclose(axis[0], axis[1], atol=1e-9, err_msg=name)
        np.testing.assert_allclose(
            ours.jointPlacements[a.id].homogeneous,
            real.jointPlacements[b.id].homogeneous,
            atol=1e-9,
            err_msg=name,
        )


def _motion_axis(model, jmodel):
    data = jmodel.createData()
    jmodel.calc(data, np.zeros(1))
    return np.asarray(data.S).reshape(6)


@needs_shared
def test_forward_kinematics_equal_sn001_on_random_configurations(embedded, sn001):
    ours, real = embedded.model, sn001.model
    d_ours, d_real = ours.createData(), real.createData()
    names = list(ours.names[1:])
    frames = [f.name for f in ours.frames if f.type == pin.FrameType.BODY]
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(1000):
        q = rng.uniform(ours.lowerPositionLimit, ours.upperPositionLimit)
        q_real = pin.neutral(real)
        for name in names:
            q_real[real.joints[real.getJointId(name)].idx_q] = q[
                ours.joints[ours.getJointId(name)].idx_q
            ]
        pin.framesForwardKinematics(ours, d_ours, q)
        pin.framesForwardKinematics(real, d_real, q_real)
        for frame in frames:
            a = d_ours.oMf[ours.getFrameId(frame)].translation
            b = d_real.oMf[real.getFrameId(frame)].translation
            worst = max(worst, float(np.abs(a - b).max()))
    assert worst < 1e-6, f"embedded FK differs from SN001 by {worst} m"


@needs_shared
def test_total_mass_and_link_masses_match_sn001(embedded, sn001):
    ours = embedded.total_mass
    real = sn001.total_mass
    assert ours == pytest.approx(real, rel=0.02)
    assert 50 < ours < 60
    # each arm link carries the real mass (so gravity torques are realistic)
    for link in ("l_upper_arm", "l_forearm", "r_upper_arm", "r_forearm"):
        jid_ours = embedded.model.frames[embedded.model.getFrameId(link)].parentJoint
        jid_real = sn001.model.frames[sn001.model.getFrameId(link)].parentJoint
        assert embedded.model.inertias[jid_ours].mass == pytest.approx(
            sn001.model.inertias[jid_real].mass, rel=0.02
        )


@needs_shared
def test_sn002_loads_with_every_mesh_resolved():
    robot = load_urdf(SN002, package_dirs=[SHARED_ROBOTS])
    uris = {m.get("filename") for m in ET.parse(SN002).getroot().iter("mesh") if m.get("filename")}
    assert uris and all(u.startswith("package://ergoCub/") for u in uris)
    assert robot.visual_model is not None
    assert robot.visual_model.ngeoms == sum(1 for _ in ET.parse(SN002).getroot().iter("visual"))
    for geom in robot.visual_model.geometryObjects:
        assert Path(geom.meshPath).is_file(), geom.meshPath
        assert Path(geom.meshPath).resolve().is_relative_to(SHARED_ROBOTS.resolve())


@needs_shared
def test_missing_package_root_names_the_mesh_and_what_to_do(tmp_path, no_model_paths):
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(SN002.read_text(encoding="utf-8"), encoding="utf-8")  # a copy in tmp only
    with pytest.raises(MeshNotFoundError) as err:
        load_urdf(urdf, package_dirs=[tmp_path])
    message = str(err.value)
    assert (
        "package://ergoCub/meshes/" in message
        and str(urdf) in message
        and "package_dirs" in message
    )
    # without visuals the same file loads (kinematics only)
    assert load_urdf(urdf, visuals=False).visual_model is None


@needs_shared
def test_discovery_through_model_path_variables_picks_the_real_model(no_model_paths):
    for var in ("GAZEBO_MODEL_PATH", "ROS_PACKAGE_PATH", "GZ_SIM_RESOURCE_PATH", "SDF_PATH"):
        no_model_paths.setenv(var, str(SHARED_ROBOTS))
        assert find_ergocub("ergoCubSN001") == SN001.resolve(), var
        no_model_paths.delenv(var)
    no_model_paths.setenv("GAZEBO_MODEL_PATH", f"/nonexistent{':'}{SHARED_ROBOTS}")
    robot = load_ergocub("ergoCubSN002")
    assert robot.source == "real" and robot.urdf == SN002.resolve()
    assert robot.visual_model is not None and robot.visual_model.ngeoms > 50


@needs_shared
def test_ament_prefix_path_is_searched_under_share(tmp_path, no_model_paths):
    (tmp_path / "share").symlink_to(SHARED_ROBOTS)
    no_model_paths.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert find_ergocub("ergoCubSN001") is not None
    no_model_paths.setenv("AMENT_PREFIX_PATH", str(SHARED_ROBOTS))  # not a prefix: no share/
    assert find_ergocub("ergoCubSN001") is None


@needs_shared
def test_real_model_without_its_meshes_loads_without_visuals(no_model_paths, caplog):
    no_model_paths.setenv("ROS_PACKAGE_PATH", str(SHARED_ROBOTS))
    robot = load_ergocub()  # SN001: its .obj meshes are not shipped in ../shared
    assert robot.source == "real" and robot.name == "ergoCubSN001"
    assert robot.visual_model is None
    assert "without visuals" in caplog.text


@needs_shared
def test_explicit_path_wins_and_a_wrong_one_is_an_error(no_model_paths):
    assert find_ergocub("ergoCubSN002", explicit=SN002) == SN002.resolve()
    assert find_ergocub("ergoCubSN002", explicit=SHARED_ROBOTS) == SN002.resolve()
    assert find_ergocub("ergoCubSN002", explicit=SN002.parent) == SN002.resolve()
    robot = load_ergocub(path=SN001, visuals=False)
    assert robot.source == "real" and robot.urdf == SN001.resolve()
    with pytest.raises(URDFNotFoundError, match="no ergoCub URDF at"):
        find_ergocub(explicit=SHARED_ROBOTS / "nowhere")


def test_falls_back_to_the_embedded_model_when_nothing_is_installed(no_model_paths, caplog):
    for var in MODEL_PATH_VARIABLES:
        no_model_paths.setenv(var, "")
    assert find_ergocub() is None
    from robot_model import model

    no_model_paths.setattr(model, "_LOGGED", set())  # said once per process: say it here
    with caplog.at_level("INFO"):
        robot = load_ergocub()
    assert robot.source == "embedded" and robot.urdf == embedded_urdf()
    assert robot.visual_model is not None
    assert "embedded" in caplog.text
    assert load_ergocub(prefer_real=False).source == "embedded"


def test_bad_urdf_paths_and_files_raise_clear_errors(tmp_path):
    with pytest.raises(URDFNotFoundError, match="URDF file not found: .*missing.urdf"):
        load_urdf(tmp_path / "missing.urdf")
    broken = tmp_path / "broken.urdf"
    broken.write_text(
        "<robot name='x'><link name='a'/><joint name='j' type='revolute'>", encoding="utf-8"
    )
    with pytest.raises(URDFParseError, match="broken.urdf"):
        load_urdf(broken)
    assert issubclass(URDFParseError, RobotModelError)


def test_relative_mesh_paths_resolve_against_the_urdf_folder(tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "box.stl").write_text(
        "solid b\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
        "endloop\nendfacet\nendsolid b\n",
        encoding="utf-8",
    )
    urdf = tmp_path / "r.urdf"
    urdf.write_text(
        "<robot name='r'><link name='base'><visual><geometry><mesh filename='meshes/box.stl'/>"
        "</geometry></visual></link></robot>",
        encoding="utf-8",
    )
    robot = load_urdf(urdf)
    assert (
        Path(robot.visual_model.geometryObjects[0].meshPath)
        == (tmp_path / "meshes" / "box.stl").resolve()
    )


def test_icub_loads_by_name_from_icub_models():
    icub = load_icub("iCubGazeboV2_5")
    assert icub.model.existJointName("l_shoulder_pitch") and icub.model.existJointName("torso_yaw")
    assert icub.visual_model is not None and icub.visual_model.ngeoms > 20
    assert all(Path(g.meshPath).is_file() for g in icub.visual_model.geometryObjects)
    with pytest.raises(URDFNotFoundError, match="iCubGazeboV2_5"):
        load_icub("iCubNoSuchRobot")


def test_which_description_is_used_is_logged_once_not_at_every_load(caplog, monkeypatch):
    import logging

    from robot_model import load_ergocub, model

    monkeypatch.setattr(model, "_LOGGED", set())
    with caplog.at_level(logging.INFO, logger=model.logger.name):
        for _ in range(3):  # as the app loads it at every recording opened
            load_ergocub(prefer_real=False, visuals=False)
    said = [r for r in caplog.records if "embedded ergoCub description" in r.getMessage()]
    assert len(said) == 1
