"""Discovery of installed robot descriptions and the choice of the description of a log."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from robot_model import (
    DEFAULT_ERGOCUB,
    MODEL_PATH_VARIABLES,
    discover_robots,
    embedded_urdf,
    find_ergocub,
    model_path_roots,
    robot_for_log,
    robots_table,
)
from robot_model.discovery import default_ergocub

ERGOCUBS = ["ergoCubSN001", "ergoCubSN002"]

#: A minimal URDF of one link (a stand-in install, written by the tests).
TINY_URDF = "<robot name='{name}'><link name='root_link'/></robot>\n"


def ergocubs(environ: dict[str, str]):
    return discover_robots(environ, include_icub=False)


def by_name(found, name: str):
    return next(r for r in found if r.name == name)


# ---------------------------------------------------------------------------------------
# discovery
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "variable", [v for v in MODEL_PATH_VARIABLES if v not in ("AMENT_PREFIX_PATH", "CONDA_PREFIX")]
)
def test_both_ergocubs_are_found_through_each_search_path_variable(shared_robots, variable):
    env = {variable: str(shared_robots)}
    found = ergocubs(env)
    assert [r.name for r in found] == ERGOCUBS
    for r in found:
        assert r.variable == variable and r.source == "ergocub-software" and r.is_ergocub
        assert r.package_root == shared_robots.resolve()
        assert r.urdf == shared_robots.resolve() / "ergoCub" / "robots" / r.name / "model.urdf"
        assert r.urdf == find_ergocub(r.name, environ=env)  # the same precedence as load_ergocub
    sn001, sn002 = found
    assert sn002.has_meshes and sn002.missing_meshes == 0
    assert not sn001.has_meshes and sn001.missing_meshes > 0  # its .obj meshes are not shipped


def test_entries_may_name_the_package_or_its_robots_folder_and_are_listed_once(shared_robots):
    package = shared_robots / "ergoCub"
    for entry in (package, package / "robots"):
        found = ergocubs({"SDF_PATH": f"/nonexistent:{entry}"})
        assert [r.name for r in found] == ERGOCUBS, entry
        assert all(r.package_root == shared_robots.resolve() for r in found)
        assert find_ergocub("ergoCubSN002", environ={"SDF_PATH": str(entry)}) == found[1].urdf
    # the same install through three variables: listed once, with the first variable
    env = {
        "SDF_PATH": str(package / "robots"),
        "ROS_PACKAGE_PATH": str(package),
        "GAZEBO_MODEL_PATH": str(shared_robots),
    }
    found = ergocubs(env)
    assert [(r.name, r.variable) for r in found] == [(n, "GAZEBO_MODEL_PATH") for n in ERGOCUBS]


def test_ament_prefix_layout_through_a_symlinked_prefix(shared_robots, tmp_path):
    prefix = tmp_path / "install"
    (prefix / "share").mkdir(parents=True)
    (prefix / "share" / "ergoCub").symlink_to(shared_robots / "ergoCub", target_is_directory=True)
    env = {"AMENT_PREFIX_PATH": f"{tmp_path / 'empty_prefix'}:{prefix}"}
    assert model_path_roots(env) == [
        ("AMENT_PREFIX_PATH", tmp_path / "empty_prefix" / "share"),
        ("AMENT_PREFIX_PATH", prefix / "share"),
    ]
    found = ergocubs(env)
    assert [(r.name, r.variable) for r in found] == [(n, "AMENT_PREFIX_PATH") for n in ERGOCUBS]
    assert by_name(found, "ergoCubSN002").has_meshes  # package://ergoCub/... resolves
    assert by_name(found, "ergoCubSN001").urdf == find_ergocub(environ=env)
    # a prefix is searched under share/ only; CONDA_PREFIX is a prefix too
    assert ergocubs({"AMENT_PREFIX_PATH": str(shared_robots)}) == []
    assert [r.variable for r in ergocubs({"CONDA_PREFIX": str(prefix)})] == ["CONDA_PREFIX"] * 2


def test_the_first_install_in_search_order_wins(shared_robots, tmp_path):
    other = tmp_path / "other"
    urdf = other / "ergoCub" / "robots" / "ergoCubSN001" / "model.urdf"
    urdf.parent.mkdir(parents=True)
    urdf.write_text(TINY_URDF.format(name="ergoCubSN001"), encoding="utf-8")
    env = {"SDF_PATH": str(shared_robots), "GAZEBO_MODEL_PATH": str(other)}
    found = ergocubs(env)
    assert [(r.name, r.variable) for r in found] == [
        ("ergoCubSN001", "GAZEBO_MODEL_PATH"),
        ("ergoCubSN001", "SDF_PATH"),
        ("ergoCubSN002", "SDF_PATH"),
    ]
    assert found[0].urdf == urdf.resolve() == find_ergocub(environ=env)
    assert found[0].has_meshes  # no meshes at all: nothing is missing
    assert default_ergocub(found) is found[0]
    assert robot_for_log("ergoCubSN001", found=found).urdf == urdf.resolve()


def test_nothing_set_finds_no_ergocub(tmp_path):
    assert ergocubs({}) == []
    empty = dict.fromkeys(MODEL_PATH_VARIABLES, "")
    assert ergocubs(empty) == []
    assert ergocubs({"GAZEBO_MODEL_PATH": f"{tmp_path / 'missing'}:{tmp_path}"}) == []


def test_icub_models_are_listed_after_the_ergocubs(shared_robots):
    icub_models = pytest.importorskip("icub_models")
    found = discover_robots({"GAZEBO_MODEL_PATH": str(shared_robots)})
    assert [r.name for r in found[:2]] == ERGOCUBS
    icubs = found[2:]
    assert {r.name for r in icubs} == set(icub_models.get_robot_names())
    assert all(
        r.variable == "icub-models" and r.source == "icub-models" and not r.is_ergocub
        for r in icubs
    )
    assert by_name(icubs, "iCubGazeboV2_5").has_meshes
    choice = robot_for_log("iCubGazeboV2_5", found=found)
    assert choice.exact and choice.variable == "icub-models"
    assert choice.load(visuals=False).model.existJointName("l_shoulder_pitch")


# ---------------------------------------------------------------------------------------
# the description of a log
# ---------------------------------------------------------------------------------------
def test_a_log_gets_the_robot_it_names(shared_robots, caplog):
    env = {"GAZEBO_MODEL_PATH": str(shared_robots)}
    with caplog.at_level(logging.WARNING, logger="robot_model"):
        sn001 = robot_for_log("ergoCubSN001", env)
        sn002 = robot_for_log("ergoCubSN002", env)
    assert caplog.records == []
    for choice, name in ((sn001, "ergoCubSN001"), (sn002, "ergoCubSN002")):
        assert (choice.requested, choice.name, choice.source, choice.exact) == (
            name,
            name,
            "real",
            True,
        )
        assert choice.urdf == find_ergocub(name, environ=env)
        assert choice.variable == "GAZEBO_MODEL_PATH" and "GAZEBO_MODEL_PATH" in choice.reason
        assert choice.warning is None
    robot = sn002.load()
    assert robot.name == "ergoCubSN002" and robot.source == "real"
    assert robot.visual_model is not None and robot.visual_model.ngeoms > 50
    # the name is matched exactly first, then regardless of case
    assert robot_for_log("ergocubsn002", env).name == "ergoCubSN002"


def test_a_robot_without_its_meshes_loads_without_visuals(shared_robots, caplog):
    choice = robot_for_log("ergoCubSN001", {"ROS_PACKAGE_PATH": str(shared_robots)})
    with caplog.at_level(logging.WARNING, logger="robot_model"):
        robot = choice.load()
    assert robot.urdf == choice.urdf and robot.visual_model is None
    assert "without visuals" in caplog.text


def test_an_unknown_name_gets_the_closest_ergocub_with_a_warning(shared_robots, caplog):
    found = ergocubs({"GAZEBO_MODEL_PATH": str(shared_robots)})
    with caplog.at_level(logging.WARNING, logger="robot_model"):
        choice = robot_for_log("ergoCubSN007", found=found)
    assert (choice.name, choice.source, choice.exact) == ("ergoCubSN002", "real", False)
    assert choice.warning and "ergoCubSN007" in choice.warning and "ergoCubSN002" in choice.warning
    assert choice.warning in caplog.text
    assert "ergoCubSN001, ergoCubSN002" in choice.reason  # what is installed
    assert robot_for_log("ergoCubSN000", found=found).name == "ergoCubSN001"  # nearest serial
    assert robot_for_log("ergoCubGazeboV1", found=found).name in ERGOCUBS


def test_a_log_without_a_name_gets_the_default(shared_robots):
    found = ergocubs({"GAZEBO_MODEL_PATH": str(shared_robots)})
    for name in (None, "", "  "):
        choice = robot_for_log(name, found=found)
        assert choice.requested == "" and choice.name == DEFAULT_ERGOCUB and choice.exact
        assert "no yarp_robot_name" in choice.reason


def test_nothing_installed_falls_back_to_the_embedded_description(caplog):
    with caplog.at_level(logging.WARNING, logger="robot_model"):
        sn001 = robot_for_log("ergoCubSN001", {}, found=[])
    assert (sn001.source, sn001.robot, sn001.variable, sn001.exact) == (
        "embedded",
        None,
        None,
        False,
    )
    assert sn001.urdf == embedded_urdf()
    assert "embedded" in sn001.reason and "GAZEBO_MODEL_PATH" in sn001.reason
    assert sn001.warning is None and caplog.records == []  # the embedded one is SN001's twin
    robot = sn001.load(visuals=False)
    assert robot.source == "embedded" and robot.urdf == embedded_urdf()
    # the discovery runs when no list is given (only icub-models may be installed here)
    assert robot_for_log("ergoCubSN001", {}).source == "embedded"


def test_an_unknown_name_with_nothing_installed_is_embedded_with_a_reason(caplog):
    with caplog.at_level(logging.WARNING, logger="robot_model"):
        choice = robot_for_log("ergoCubSN042", found=[])
    assert choice.source == "embedded" and choice.requested == "ergoCubSN042" and not choice.exact
    assert "no ergoCub description found" in choice.reason
    assert choice.warning and "ergoCubSN042" in choice.warning and choice.warning in caplog.text


# ---------------------------------------------------------------------------------------
# the `neme robots` table
# ---------------------------------------------------------------------------------------
def test_table_lists_the_robots_and_marks_the_default(shared_robots):
    table = robots_table(ergocubs({"GAZEBO_MODEL_PATH": str(shared_robots)}))
    lines = table.splitlines()
    assert lines[0].split() == ["name", "found", "via", "meshes", "urdf"]
    row1 = next(line for line in lines if "ergoCubSN001" in line and "model.urdf" in line)
    row2 = next(line for line in lines if "ergoCubSN002" in line and "model.urdf" in line)
    assert row1.startswith("*") and not row2.startswith("*")
    assert "GAZEBO_MODEL_PATH" in row1 and " no " in row1 and " yes " in row2
    assert (
        str(shared_robots.resolve() / "ergoCub" / "robots" / "ergoCubSN002" / "model.urdf") in row2
    )
    assert "load_ergocub() loads ergoCubSN001 from GAZEBO_MODEL_PATH (without its meshes)" in table
    assert "Fallback: the embedded" in table and str(embedded_urdf()) in table


def test_table_without_robots_says_the_embedded_one_is_used(shared_robots):
    empty = robots_table([])
    assert "No robot descriptions found" in empty and "GAZEBO_MODEL_PATH" in empty
    assert "load_ergocub() loads the embedded description" in empty
    only_sn002 = robots_table(
        [r for r in ergocubs({"SDF_PATH": str(shared_robots)}) if r.name == "ergoCubSN002"]
    )
    assert "*" not in only_sn002.split("\n")[1]
    assert "load_ergocub() loads the embedded description: no ergoCubSN001 installed" in only_sn002


def test_default_environment_is_os_environ(shared_robots, monkeypatch):
    for var in MODEL_PATH_VARIABLES:
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("GZ_SIM_RESOURCE_PATH", str(shared_robots))
    assert [r.variable for r in discover_robots(include_icub=False)] == ["GZ_SIM_RESOURCE_PATH"] * 2
    assert robot_for_log("ergoCubSN002").variable == "GZ_SIM_RESOURCE_PATH"
    assert Path(find_ergocub()) == by_name(discover_robots(include_icub=False), "ergoCubSN001").urdf
