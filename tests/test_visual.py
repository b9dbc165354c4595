"""The robot's visuals (robot_model.visual): STL reading, quaternions, visual parts, pose tracks."""

from __future__ import annotations

import os
import struct

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from robot_model import (
    CONTROLLED_JOINTS,
    MeshFormatError,
    PoseTrack,
    RobotModelError,
    VisualError,
    capsule_mesh,
    load_ergocub,
    load_mesh,
    read_stl,
    robot_visual,
    rotation_to_wxyz,
)

trimesh = pytest.importorskip("trimesh")


# ---------------------------------------------------------------------------- helpers
@pytest.fixture(scope="module")
def robot():
    return load_ergocub(prefer_real=False)


@pytest.fixture(scope="module")
def visual(robot):
    return robot_visual(robot)


@pytest.fixture(scope="module")
def sn002(shared_robots):
    return load_ergocub("ergoCubSN002", path=shared_robots)


def tetrahedron() -> np.ndarray:
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3]], np.float32)
    return p[[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]]  # (4 faces, 3 corners, 3)


def binary_stl(triangles: np.ndarray, header: bytes = b"") -> bytes:
    """A binary STL of triangles (F, 3, 3), zero normals and attributes."""
    body = b"".join(
        np.zeros(3, "<f4").tobytes() + t.astype("<f4").tobytes() + b"\0\0" for t in triangles
    )
    return header.ljust(80, b" ") + struct.pack("<I", len(triangles)) + body


def ascii_stl(triangles: np.ndarray) -> str:
    facets = "".join(
        "facet normal 0 0 0\n outer loop\n"
        + "".join(f"  vertex {x:e} {y:e} {z:e}\n" for x, y, z in tri)
        + " endloop\nendfacet\n"
        for tri in triangles
    )
    return f"solid part\n{facets}endsolid part\n"


def random_joints(robot, n: int, seed: int) -> np.ndarray:
    """n configurations of the controlled joints, uniform within their limits."""
    model = robot.model
    idx = [model.joints[model.getJointId(j)].idx_q for j in CONTROLLED_JOINTS]
    lo, hi = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
    return np.random.default_rng(seed).uniform(lo, hi, (n, len(idx)))


def geometry_placements(robot, visual, q: np.ndarray) -> np.ndarray:
    """Pinocchio's placements (T, G, 4, 4) of every geometry in root_link, one frame at a time."""
    model, geom = robot.model, robot.visual_model
    data, gdata = model.createData(), geom.createData()
    out = np.empty((len(q), geom.ngeoms, 4, 4))
    for t, row in enumerate(q):
        pin.forwardKinematics(model, data, visual.kinematics.full_configuration(row))
        pin.updateFramePlacements(model, data)
        pin.updateGeometryPlacements(model, data, geom, gdata)
        base = data.oMf[model.getFrameId("root_link")].inverse()
        out[t] = [(base * gdata.oMg[g]).homogeneous for g in range(geom.ngeoms)]
    return out


def homogeneous(position: np.ndarray, wxyz: np.ndarray) -> np.ndarray:
    """4x4 matrices (..., 4, 4) of positions and w, x, y, z quaternions (by scipy)."""
    M = np.zeros(np.shape(position)[:-1] + (4, 4))
    xyzw = np.asarray(wxyz, np.float64)[..., [1, 2, 3, 0]]
    M[..., :3, :3] = (
        Rotation.from_quat(xyzw.reshape(-1, 4)).as_matrix().reshape(M.shape[:-2] + (3, 3))
    )
    M[..., :3, 3] = position
    M[..., 3, 3] = 1.0
    return M


def assert_posed_as_pinocchio(robot, visual, positions, wxyz, q, atol: float) -> None:
    expected = geometry_placements(robot, visual, q)
    index = {g.name: k for k, g in enumerate(robot.visual_model.geometryObjects)}
    columns = [index[p.name] for p in visual.parts]
    np.testing.assert_allclose(homogeneous(positions, wxyz), expected[:, columns], atol=atol)


# ---------------------------------------------------------------------------- STL
def test_read_stl_reads_binary_and_ascii_files_with_known_triangles(tmp_path):
    tris = tetrahedron()
    binary = tmp_path / "tet.stl"  # a binary STL whose header starts with "solid", as some write
    binary.write_bytes(binary_stl(tris, header=b"solid tetrahedron"))
    text = tmp_path / "tet_ascii.stl"
    text.write_text(ascii_stl(tris))
    for path in (binary, text):
        mesh = read_stl(path)
        assert mesh.vertices.shape == (4, 3) and mesh.faces.shape == (4, 3)  # shared corners merged
        np.testing.assert_array_equal(mesh.vertices[mesh.faces], tris)
        assert mesh.vertices.dtype == np.float32 and mesh.faces.dtype == np.int32
        assert not mesh.vertices.flags.writeable and not mesh.faces.flags.writeable


def test_read_stl_reads_what_trimesh_reads(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    sphere.apply_translation([0.1, -0.2, 0.5])
    for encoding in ("binary", "ascii"):
        path = tmp_path / f"sphere_{encoding}.stl"
        sphere.export(path, file_type="stl" if encoding == "binary" else "stl_ascii")
        ours = read_stl(path)
        theirs = trimesh.load(path, force="mesh", process=False)  # one vertex per corner
        np.testing.assert_allclose(ours.vertices[ours.faces], theirs.triangles, atol=1e-6)
        assert len(ours.vertices) == len(sphere.vertices)  # corners merged back into vertices


def test_an_empty_binary_stl_is_an_empty_mesh(tmp_path):
    path = tmp_path / "empty.stl"
    path.write_bytes(binary_stl(np.zeros((0, 3, 3), np.float32)))
    mesh = read_stl(path)
    assert mesh.vertices.shape == (0, 3) and mesh.faces.shape == (0, 3)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"\x00" * 90, "not an STL file"),
        (b"solid x\nvertex 0 0 0\nvertex 1 0 0\nendsolid x\n", "multiple of 3"),
        (b"solid x\nendsolid x\n", "multiple of 3"),
        (b"solid x\nvertex 0 0 zero\nvertex 1 0 0\nvertex 0 1 0\nendsolid x\n", "bad vertex"),
    ],
)
def test_read_stl_rejects_what_is_not_an_stl_and_names_the_file(tmp_path, content, message):
    path = tmp_path / "bad.stl"
    path.write_bytes(content)
    with pytest.raises(MeshFormatError, match=message) as caught:
        read_stl(path)
    assert str(path) in str(caught.value)
    assert isinstance(caught.value, RobotModelError) and isinstance(caught.value, ValueError)


def test_load_mesh_reads_each_file_once_and_again_when_it_changes(tmp_path):
    path = tmp_path / "part.stl"
    path.write_bytes(binary_stl(tetrahedron()))
    first = load_mesh(path)
    assert load_mesh(str(path)) is first
    path.write_bytes(binary_stl(tetrahedron()[:2]))
    os.utime(path, ns=(1, 1))  # a new modification time, whatever the clock's resolution
    assert len(load_mesh(path).faces) == 2


def test_load_mesh_reads_other_formats_through_trimesh(tmp_path):
    box = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    path = tmp_path / "box.obj"
    box.export(path)
    mesh = load_mesh(path)
    assert mesh.faces.shape == (12, 3) and mesh.vertices.dtype == np.float32
    np.testing.assert_allclose(np.ptp(mesh.vertices, axis=0), (0.1, 0.2, 0.3), atol=1e-6)


def test_capsule_mesh_spans_cylinder_and_caps():
    mesh = capsule_mesh(0.05, 0.1)
    assert np.isclose(mesh.vertices[:, 2].max(), 0.15) and np.isclose(
        mesh.vertices[:, 2].min(), -0.15
    )
    assert np.isclose(np.hypot(mesh.vertices[:, 0], mesh.vertices[:, 1]).max(), 0.05, atol=1e-6)
    assert mesh.faces.min() == 0 and mesh.faces.max() < len(mesh.vertices)


# ---------------------------------------------------------------------------- quaternions
def rotations_with_half_turns(n: int = 500, seed: int = 3) -> np.ndarray:
    axes = np.array(
        [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -1, 0], [0, 1, -1], [-1, 1, 1]]
    )
    axes = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    return np.concatenate(
        [
            Rotation.random(n, random_state=seed).as_matrix(),
            Rotation.from_rotvec(np.pi * axes).as_matrix(),  # half-turns: w = 0
            Rotation.from_rotvec((np.pi - 1e-7) * axes).as_matrix(),  # nearly
            Rotation.from_rotvec(1e-9 * axes).as_matrix(),  # nearly the identity
            np.eye(3)[None],
        ]
    )


def test_rotation_to_wxyz_matches_scipy_with_w_non_negative():
    R = rotations_with_half_turns()
    q = rotation_to_wxyz(R)
    assert q.shape == (len(R), 4) and q.dtype == np.float64 and np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    expected = Rotation.from_matrix(R).as_quat(scalar_first=True)
    expected *= np.where(expected[:, :1] < 0, -1.0, 1.0)
    same_sign = np.where(np.einsum("ij,ij->i", q, expected)[:, None] < 0, -1.0, 1.0)
    np.testing.assert_allclose(q, same_sign * expected, atol=1e-12)  # (w = 0: either sign)
    np.testing.assert_allclose(Rotation.from_quat(q, scalar_first=True).as_matrix(), R, atol=1e-12)


def test_rotation_to_wxyz_is_batched_over_any_leading_axes():
    R = rotations_with_half_turns(n=593)[:600]
    flat = rotation_to_wxyz(R)
    np.testing.assert_array_equal(
        rotation_to_wxyz(R.reshape(2, 3, 100, 3, 3)), flat.reshape(2, 3, 100, 4)
    )
    np.testing.assert_array_equal(rotation_to_wxyz(R[7]), flat[7])
    np.testing.assert_array_equal(rotation_to_wxyz(R.astype(np.float32)).dtype, np.float64)


def test_rotation_to_wxyz_rejects_arrays_that_are_not_rotation_matrices():
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, 3\)"):
        rotation_to_wxyz(np.eye(4))
    with pytest.raises(ValueError, match="must have shape"):
        rotation_to_wxyz(np.zeros(9))


# ---------------------------------------------------------------------------- visual parts
def test_the_embedded_description_has_one_part_per_geometry(robot, visual):
    names = [g.name for g in robot.visual_model.geometryObjects]
    assert [p.name for p in visual.parts] == names
    assert {p.shape for p in visual.parts} <= {"box", "cylinder", "sphere", "capsule"}
    assert all(p.mesh_path is None and len(p.rgba) == 4 for p in visual.parts)
    assert {"l_hand_palm", "r_hand_palm", "head"} <= set(visual.anchors)
    assert set(visual.anchors).isdisjoint(visual.fixed)
    assert {p.anchor for p in visual.parts} == set(visual.anchors) | set(visual.fixed)
    for part in visual.parts:
        assert part.position.shape == (3,) and part.wxyz.shape == (4,) and part.wxyz[0] >= 0
    assert visual.root_height == pytest.approx(0.7793, abs=1e-4)  # root_link above the sole


def test_robot_visual_is_built_once_per_loaded_model(robot, visual):
    assert robot_visual(robot) is visual
    assert robot_visual(load_ergocub(prefer_real=False)) is not visual  # another model object


def test_a_robot_loaded_without_visuals_says_how_to_load_it():
    with pytest.raises(VisualError, match="visuals=True"):
        robot_visual(load_ergocub(prefer_real=False, visuals=False))


def test_joints_of_the_wrong_shape_or_not_finite_are_refused(visual):
    for bad in (np.zeros(21), np.zeros((0, 21)), np.zeros((5, 20))):
        with pytest.raises(VisualError, match=r"expected \(T, 21\)"):
            visual.check_joints(bad)
    q = np.zeros((5, 21))
    q[2, 3] = np.nan
    with pytest.raises(VisualError, match="1 of 5 frames"):
        visual.check_joints(q)
    assert isinstance(VisualError("x"), RobotModelError) and isinstance(
        VisualError("x"), ValueError
    )


# ---------------------------------------------------------------------------- pose tracks
def test_part_poses_equal_pinocchio_geometry_placements(robot, visual):
    q = random_joints(robot, 25, seed=5)
    positions, wxyz = visual.part_poses(q)
    assert positions.shape == (25, len(visual.parts), 3) and wxyz.shape == (
        25,
        len(visual.parts),
        4,
    )
    assert_posed_as_pinocchio(robot, visual, positions, wxyz, q, atol=1e-9)


def test_a_pose_track_places_every_part_where_pinocchio_does(robot, visual):
    q = random_joints(robot, 25, seed=6)
    track = PoseTrack(visual, q)
    track.fill()
    anchors = {a: k for k, a in enumerate(visual.anchors)}
    positions = np.empty((len(q), len(visual.parts), 3))
    wxyz = np.empty((len(q), len(visual.parts), 4))
    for j, part in enumerate(visual.parts):
        if part.anchor in anchors:
            k = anchors[part.anchor]
            anchor = homogeneous(track.positions[:, k], track.wxyz[:, k])
        else:  # a base-fixed node
            anchor = homogeneous(*visual.fixed[part.anchor])[None]
        M = anchor @ homogeneous(part.position, part.wxyz)
        positions[:, j], wxyz[:, j] = M[:, :3, 3], rotation_to_wxyz(M[:, :3, :3])
    assert_posed_as_pinocchio(robot, visual, positions, wxyz, q, atol=2e-6)  # float32 track


def test_poses_are_computed_by_blocks_on_demand_and_in_the_background(robot, visual):
    q = random_joints(robot, 5000, seed=4)  # 3 blocks of frames
    track = PoseTrack(visual, q)
    assert not track.complete
    pos, wxyz = track.frame(4999)  # computes the last block only
    hand = visual.anchors.index("l_hand_palm")
    M = visual.kinematics.poses(q[[0, 2500, 4999]], frames=["l_hand_palm"])[:, 0]
    np.testing.assert_allclose(pos[hand], M[2, :3, 3], atol=1e-6)
    assert not track.complete
    track.fill()
    assert track.complete
    np.testing.assert_allclose(track.positions[[0, 2500], hand], M[:2, :3, 3], atol=1e-6)
    np.testing.assert_allclose(track.wxyz[2500, hand], rotation_to_wxyz(M[1, :3, :3]), atol=1e-6)


def test_a_frame_asked_for_during_the_fill_waits_for_its_own_block_only(robot, visual):
    import dataclasses
    import threading

    q = random_joints(robot, 5000, seed=5)  # 3 blocks
    track = PoseTrack(visual, q)
    inside, release = threading.Event(), threading.Event()
    poses = visual.kinematics.poses

    def slow_first_block(qq, frames):  # the fill is stuck computing block 0
        if np.shares_memory(qq, q[:1]):
            inside.set()
            release.wait(30)
        return poses(qq, frames=frames)

    slowed = type("SlowKinematics", (), {"poses": staticmethod(slow_first_block)})()
    track.visual = dataclasses.replace(visual, kinematics=slowed)
    filler = threading.Thread(target=track.fill, daemon=True)
    filler.start()
    assert inside.wait(30)
    asker = threading.Thread(target=track.frame, args=(4999,), daemon=True)
    asker.start()
    asker.join(20)  # a deadlock detector, not a timing: block 2 needs nothing of block 0
    stuck = asker.is_alive()
    release.set()
    filler.join(30)
    assert not stuck, "the last frame waited for the fill's first block"
    assert track.complete


def test_a_cancelled_track_stops_filling(visual):
    track = PoseTrack(visual, np.zeros((5000, 21)))
    track.cancelled.set()
    track.fill()
    assert not track.complete
    track.frame(10)  # a frame asked for is still computed
    np.testing.assert_array_equal(track.frame(10)[0], visual.anchor_poses(np.zeros((1, 21)))[0][0])


# ---------------------------------------------------------------------------- real meshes
def test_sn002_meshes_resolve_and_load(sn002):
    assert sn002.source == "real"
    visual = robot_visual(sn002)
    assert len(visual.parts) == sn002.visual_model.ngeoms
    assert {p.shape for p in visual.parts} == {"mesh"}
    for part in visual.parts:
        assert os.path.isfile(part.mesh_path), part.mesh_path
        mesh = load_mesh(part.mesh_path)
        assert len(mesh.faces) > 0 and mesh.faces.max() < len(mesh.vertices)
    head = next(p for p in visual.parts if p.name == "head_0")
    theirs = trimesh.load(head.mesh_path, force="mesh", process=False)
    ours = load_mesh(head.mesh_path)
    np.testing.assert_allclose(ours.vertices[ours.faces], theirs.triangles, atol=1e-6)
    size = np.ptp(ours.vertices, axis=0) * np.array(head.scale)
    assert 0.1 < size.max() < 0.5  # millimetres scaled to metres


def test_sn002_parts_are_posed_where_pinocchio_places_them(sn002):
    visual = robot_visual(sn002)
    q = random_joints(sn002, 10, seed=8)
    positions, wxyz = visual.part_poses(q)
    assert_posed_as_pinocchio(sn002, visual, positions, wxyz, q, atol=1e-9)
