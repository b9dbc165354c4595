"""A robot's visuals for drawing: meshes, primitives and their poses along a trajectory.

Example:
    >>> import numpy as np
    >>> from robot_model import PoseTrack, load_ergocub, robot_visual
    >>> visual = robot_visual(load_ergocub(prefer_real=False))
    >>> visual.parts[0].shape, visual.parts[0].wxyz.shape
    ('box', (4,))
    >>> track = PoseTrack(visual, np.zeros((10, 21)))
    >>> track.fill()
    >>> track.positions.shape == (10, len(visual.anchors), 3), track.wxyz.shape[-1]
    (True, 4)

Everything here is viser-ready: positions in metres and unit quaternions as w, x, y, z.

:func:`robot_visual` reads the visual geometries of a description's Pinocchio geometry model
(boxes, cylinders, spheres and capsules as primitives, mesh files by path) with their
placements, colours and scales. Links that no driven joint separates are rigid together, so
each geometry is placed relative to an *anchor*: the child link of the nearest driven joint
above it (or a base-fixed link, for the legs and the pelvis). A drawing then has a handful of
moving nodes, one per anchor, and :class:`PoseTrack` holds their poses for every frame of a
trajectory, computed in blocks with the batched :meth:`Kinematics.poses`. The composition of
an anchor's pose with a geometry's placement is the geometry's pose in the base frame
(``root_link``), as Pinocchio's ``updateGeometryPlacements`` gives it
(:meth:`RobotVisual.part_poses`).

Mesh files are read once per process (:func:`load_mesh`): STL with :func:`read_stl`, other
formats through trimesh.
"""

from __future__ import annotations

import logging
import re
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .kinematics import Kinematics
from .model import RobotModel, RobotModelError

logger = logging.getLogger(__name__)

#: Height of ergoCub's root_link above the floor [m], used when the model has no ``l_sole``.
ROOT_HEIGHT_M = 0.78

#: Frames per block of a :class:`PoseTrack` (one batched forward kinematics call each).
POSE_BLOCK_FRAMES = 2048


class MeshFormatError(RobotModelError, ValueError):
    """A mesh file could not be read."""


class VisualError(RobotModelError, ValueError):
    """A robot's visuals could not be built or posed (no visual model, bad joint angles)."""


# ======================================================================================
# meshes
# ======================================================================================
@dataclass(frozen=True)
class TriangleMesh:
    """An indexed triangle mesh: vertices (V, 3) float32 and faces (F, 3) int32.

    Example:
        >>> mesh = capsule_mesh(0.05, 0.1)
        >>> mesh.vertices.dtype, mesh.faces.dtype, mesh.faces.shape[1]
        (dtype('float32'), dtype('int32'), 3)

    The arrays are read-only: one mesh is shared by every drawing through :func:`load_mesh`.
    """

    vertices: np.ndarray
    faces: np.ndarray

    def __post_init__(self) -> None:
        for arr in (self.vertices, self.faces):
            arr.flags.writeable = False


def _indexed(corners: np.ndarray) -> TriangleMesh:
    """Merge the identical corners (F, 3, 3) of a triangle soup into an indexed mesh."""
    flat = np.ascontiguousarray(corners.reshape(-1, 3), dtype=np.float32)
    if len(flat) == 0:
        return TriangleMesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32))
    # Exact duplicates only (STL writers repeat each shared corner bit for bit).
    keys = flat.view(np.dtype((np.void, flat.dtype.itemsize * 3))).ravel()
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    return TriangleMesh(flat[first], inverse.reshape(-1, 3).astype(np.int32))


_STL_RECORD = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attr", "<u2")])


def read_stl(path: str | Path) -> TriangleMesh:
    """Read a binary or ASCII STL file into an indexed triangle mesh (units as in the file).

    Example:
        >>> import tempfile
        >>> with tempfile.TemporaryDirectory() as folder:
        ...     path = Path(folder, "triangle.stl")
        ...     _ = path.write_text(
        ...         "solid t\\nfacet normal 0 0 1\\nouter loop\\n"
        ...         "vertex 0 0 0\\nvertex 1 0 0\\nvertex 0 1 0\\nendloop\\nendfacet\\nendsolid t\\n"
        ...     )
        ...     mesh = read_stl(path)
        >>> mesh.vertices.shape, mesh.faces.shape
        ((3, 3), (1, 3))
        >>> mesh.vertices[mesh.faces].tolist()    # the triangle's corners, in the file's order
        [[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]]

    Binary STL: an 80-byte header, a little-endian uint32 triangle count, then 50 bytes per
    triangle (normal, three corners as float32, a uint16 attribute). A file whose size matches
    that layout is binary (even when the header starts with ``solid``, as some exporters
    write); otherwise it is parsed as ASCII (``vertex x y z`` lines). Corners repeated bit for
    bit are merged into one vertex.

    Raises:
        MeshFormatError: neither a well-formed binary nor an ASCII STL.
    """
    path = Path(path)
    data = path.read_bytes()
    if len(data) >= 84:
        count = int(np.frombuffer(data, "<u4", count=1, offset=80)[0])
        if len(data) == 84 + _STL_RECORD.itemsize * count:
            triangles = np.frombuffer(data, _STL_RECORD, count=count, offset=84)
            return _indexed(triangles["corners"])
    head = data[:512].lstrip().lower()
    if not head.startswith(b"solid"):
        raise MeshFormatError(
            f"{path}: not an STL file (size {len(data)} bytes does not match a "
            "binary STL and it does not start with 'solid'); export the mesh as STL again"
        )
    text = data.decode("ascii", errors="replace")
    numbers = re.findall(r"vertex\s+(\S+)\s+(\S+)\s+(\S+)", text)
    try:
        corners = np.array(numbers, dtype=np.float32)
    except ValueError as exc:
        raise MeshFormatError(f"{path}: bad vertex coordinates in ASCII STL ({exc})") from None
    if len(corners) == 0 or len(corners) % 3:
        raise MeshFormatError(
            f"{path}: ASCII STL with {len(corners)} vertices (expected a positive multiple of 3)"
        )
    return _indexed(corners.reshape(-1, 3, 3))


_MESH_CACHE: dict[tuple[str, int, int], TriangleMesh] = {}
_MESH_LOCK = threading.Lock()


def load_mesh(path: str | Path) -> TriangleMesh:
    """A mesh file as a :class:`TriangleMesh`, read once per process (cached by path and mtime).

    Example:
        >>> import tempfile
        >>> with tempfile.TemporaryDirectory() as folder:
        ...     path = Path(folder, "part.stl")
        ...     _ = path.write_text("solid p\\nvertex 0 0 0\\nvertex 1 0 0\\nvertex 0 1 0\\nendsolid p\\n")
        ...     load_mesh(path) is load_mesh(str(path))
        True

    STL is read by :func:`read_stl`; other formats (OBJ, DAE, PLY...) through trimesh.

    Raises:
        MeshFormatError: the file cannot be read as a mesh.
    """
    path = Path(path).resolve()
    stat = path.stat()
    key = (str(path), stat.st_mtime_ns, stat.st_size)
    with _MESH_LOCK:
        cached = _MESH_CACHE.get(key)
    if cached is not None:
        return cached
    if path.suffix.lower() == ".stl":
        mesh = read_stl(path)
    else:
        try:
            import trimesh
        except ImportError:  # pragma: no cover - trimesh comes with viser
            raise MeshFormatError(
                f"{path}: reading {path.suffix} meshes needs trimesh; install it or convert "
                "the mesh to STL"
            ) from None
        loaded = trimesh.load(path, force="mesh")
        mesh = TriangleMesh(
            np.asarray(loaded.vertices, np.float32), np.asarray(loaded.faces, np.int32)
        )
    with _MESH_LOCK:
        return _MESH_CACHE.setdefault(key, mesh)


def capsule_mesh(
    radius: float, half_length: float, segments: int = 24, rings: int = 6
) -> TriangleMesh:
    """A capsule along z (a cylinder of half-length ``half_length`` with hemispherical caps).

    Example:
        >>> mesh = capsule_mesh(0.05, 0.1)
        >>> round(float(mesh.vertices[:, 2].max()), 6)
        0.15
    """
    phi = np.linspace(0.0, np.pi / 2, rings + 1)  # 0 at the equator, pi/2 at the pole
    upper = np.stack([radius * np.cos(phi), half_length + radius * np.sin(phi)], axis=-1)
    lower = upper[::-1] * (1.0, -1.0)
    profile = np.concatenate([lower, upper])  # (ring radius, z), bottom to top
    theta = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    r, z = profile[:, :1], profile[:, 1:]
    verts = np.stack(
        [r * np.cos(theta), r * np.sin(theta), np.broadcast_to(z, (len(profile), segments))], -1
    )
    idx = np.arange(len(profile) * segments).reshape(len(profile), segments)
    a, b = idx[:-1], np.roll(idx[:-1], -1, axis=1)
    c, d = idx[1:], np.roll(idx[1:], -1, axis=1)
    faces = np.concatenate(
        [np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)]
    )
    return TriangleMesh(verts.reshape(-1, 3).astype(np.float32), faces.astype(np.int32))


# ======================================================================================
# rotations
# ======================================================================================
def rotation_to_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) as w, x, y, z (w >= 0) of rotation matrices (..., 3, 3).

    Example:
        >>> rotation_to_wxyz(np.eye(3))
        array([1., 0., 0., 0.])
        >>> rotation_to_wxyz(np.diag([1.0, -1.0, -1.0])).round(12) + 0.0   # half a turn about x
        array([0., 1., 0., 0.])

    The conversion is ``viser.transforms.SO3.from_matrix`` (batched over the leading axes,
    stable for every rotation, half-turns included), normalised, with the sign chosen so that
    w >= 0: one rotation always gives the same quaternion.

    Raises:
        ValueError: ``R`` is not shaped (..., 3, 3).
    """
    from viser import transforms

    R = np.asarray(R, dtype=np.float64)
    if R.ndim < 2 or R.shape[-2:] != (3, 3):
        raise ValueError(f"rotation matrices must have shape (..., 3, 3), not {R.shape}")
    q = transforms.SO3.from_matrix(R).wxyz
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def _pose_to_pq(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (..., 3) and wxyz (..., 4) of homogeneous matrices (..., 4, 4)."""
    return M[..., :3, 3].copy(), rotation_to_wxyz(M[..., :3, :3])


def _pq_to_pose(position: np.ndarray, wxyz: np.ndarray) -> np.ndarray:
    """Homogeneous matrices (..., 4, 4) of positions (..., 3) and wxyz (..., 4)."""
    from viser import transforms

    position = np.asarray(position, dtype=np.float64)
    M = np.zeros(position.shape[:-1] + (4, 4))
    M[..., :3, :3] = transforms.SO3(np.asarray(wxyz, dtype=np.float64)).as_matrix()
    M[..., :3, 3] = position
    M[..., 3, 3] = 1.0
    return M


# ======================================================================================
# the robot's visual description
# ======================================================================================
@dataclass(frozen=True)
class VisualPart:
    """One visual geometry, placed relative to the moving node (anchor link) that carries it.

    Example:
        >>> from robot_model import load_ergocub
        >>> part = robot_visual(load_ergocub(prefer_real=False)).parts[0]
        >>> part.shape, len(part.size), part.position.shape, part.wxyz.shape
        ('box', 3, (3,), (4,))

    ``shape`` is ``"box"`` (``size``: full dimensions), ``"cylinder"`` (radius, height),
    ``"sphere"`` (radius), ``"capsule"`` (radius, half-length of its cylinder) or ``"mesh"``
    (``size`` empty, the file at ``mesh_path``, its vertices multiplied by ``scale``).
    ``position`` (3,) and ``wxyz`` (4,) place the geometry in its anchor's frame.
    """

    name: str
    link: str
    anchor: str
    shape: str
    size: tuple[float, ...]
    mesh_path: str | None
    scale: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    position: np.ndarray = field(repr=False)
    wxyz: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class RobotVisual:
    """A robot ready to draw: its visual parts grouped by the driven joint that moves them.

    Example:
        >>> from robot_model import load_ergocub
        >>> visual = robot_visual(load_ergocub(prefer_real=False))
        >>> "l_hand_palm" in visual.anchors, round(visual.root_height, 2)
        (True, 0.78)

    ``anchors`` are the moving nodes (child links of driven joints that carry visuals), in the
    order of a :class:`PoseTrack`'s columns; ``fixed`` the base-fixed nodes and their constant
    pose (position, wxyz); ``root_height`` the height of the base frame above the floor when the
    robot stands on its soles.
    """

    robot: RobotModel = field(repr=False)
    kinematics: Kinematics = field(repr=False)
    parts: tuple[VisualPart, ...]
    anchors: tuple[str, ...]
    fixed: dict[str, tuple[np.ndarray, np.ndarray]] = field(repr=False)
    root_height: float

    def check_joints(self, joints) -> np.ndarray:
        """``joints`` as a (T, J) float64 array of finite angles.

        Example:
            >>> from robot_model import load_ergocub
            >>> visual = robot_visual(load_ergocub(prefer_real=False))
            >>> visual.check_joints(np.zeros((2, 21))).shape
            (2, 21)

        Raises:
            VisualError: not (T, J) with T >= 1 in the kinematics' joint order, or not finite.
        """
        q = np.asarray(joints, dtype=np.float64)
        n = len(self.kinematics.joint_names)
        if q.ndim != 2 or q.shape[1] != n or len(q) == 0:
            raise VisualError(
                f"joints have shape {q.shape}; expected (T, {n}) in the order "
                f"{', '.join(self.kinematics.joint_names)}"
            )
        if not np.all(np.isfinite(q)):
            raise VisualError(
                f"joints are not all finite ({int((~np.isfinite(q)).any(axis=1).sum())} of "
                f"{len(q)} frames have NaN or inf); fill or drop those frames"
            )
        return q

    def anchor_poses(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (T, A, 3) and wxyz (T, A, 4), float32, of the anchors for joints (T, J).

        Example:
            >>> from robot_model import load_ergocub
            >>> visual = robot_visual(load_ergocub(prefer_real=False))
            >>> pos, wxyz = visual.anchor_poses(np.zeros((10, 21)))
            >>> pos.shape == (10, len(visual.anchors), 3)
            True
        """
        track = PoseTrack(self, self.check_joints(joints))
        track.fill()
        return track.positions, track.wxyz

    def part_poses(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (T, P, 3) and wxyz (T, P, 4) of every part in the base frame, float64.

        Example:
            >>> from robot_model import load_ergocub
            >>> visual = robot_visual(load_ergocub(prefer_real=False))
            >>> pos, wxyz = visual.part_poses(np.zeros((3, 21)))
            >>> pos.shape == (3, len(visual.parts), 3), wxyz.shape[-1]
            (True, 4)

        Each part's pose is its anchor's pose composed with its placement on the anchor: what
        Pinocchio's ``updateGeometryPlacements`` gives, relative to the base frame. Meant for
        checks and exports; a drawing poses its anchors (:class:`PoseTrack`), which is P / A
        times less data.
        """
        q = self.check_joints(joints)
        frames = sorted({p.anchor for p in self.parts})
        column = np.array([frames.index(p.anchor) for p in self.parts], dtype=np.int64)
        local = _pq_to_pose(
            np.stack([p.position for p in self.parts]).reshape(-1, 3),
            np.stack([p.wxyz for p in self.parts]).reshape(-1, 4),
        )  # (P, 4, 4)
        positions = np.empty((len(q), len(self.parts), 3))
        wxyz = np.empty((len(q), len(self.parts), 4))
        for start in range(0, len(q), POSE_BLOCK_FRAMES):
            block = slice(start, start + POSE_BLOCK_FRAMES)
            M = self.kinematics.poses(q[block], frames=frames)[:, column] @ local
            positions[block], wxyz[block] = _pose_to_pq(M)
        return positions, wxyz


class PoseTrack:
    """The anchors' poses for every frame of a trajectory, as float32, computed block by block.

    Example:
        >>> from robot_model import load_ergocub
        >>> visual = robot_visual(load_ergocub(prefer_real=False))
        >>> track = PoseTrack(visual, np.zeros((5000, 21)))   # nothing computed yet
        >>> pos, wxyz = track.frame(4321)   # computes that frame's block now
        >>> track.complete
        False
        >>> track.fill(); track.complete    # everything (a drawing runs this in a thread)
        True

    Blocks of :data:`POSE_BLOCK_FRAMES` frames are computed with one batched
    :meth:`Kinematics.poses` each, on demand (a frame asked for before :meth:`fill` reached it)
    or by :meth:`fill`; so filling can run in the background while frames are shown, and
    showing a frame never waits for more than one block. Setting :attr:`cancelled` stops
    :meth:`fill` at the next block.
    """

    def __init__(self, visual: RobotVisual, joints: np.ndarray) -> None:
        self.visual = visual
        self.joints = joints
        T, A = len(joints), len(visual.anchors)
        self.positions = np.empty((T, A, 3), np.float32)
        self.wxyz = np.empty((T, A, 4), np.float32)
        self._ready = np.zeros(-(-T // POSE_BLOCK_FRAMES), dtype=bool)
        # one lock per block: a frame asked for waits for its own block only, never for the
        # background fill's run of blocks (a single lock, re-taken block after block by the
        # filling thread, kept the first frame of a 3-hour recording waiting 0.9 s for all)
        self._locks = [threading.Lock() for _ in range(len(self._ready))]
        self.cancelled = threading.Event()

    @property
    def complete(self) -> bool:
        """Whether the poses of every frame are computed."""
        return bool(self._ready.all())

    def _block(self, b: int) -> None:
        if self._ready[b]:
            return
        with self._locks[b]:
            if self._ready[b]:
                return
            start = b * POSE_BLOCK_FRAMES
            q = self.joints[start : start + POSE_BLOCK_FRAMES]
            if len(self.visual.anchors):
                M = self.visual.kinematics.poses(q, frames=self.visual.anchors)
                p, w = _pose_to_pq(M)
                self.positions[start : start + len(q)] = p
                self.wxyz[start : start + len(q)] = w
            self._ready[b] = True

    def frame(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Positions (A, 3) and wxyz (A, 4) of the anchors at frame ``i``."""
        self._block(i // POSE_BLOCK_FRAMES)
        return self.positions[i], self.wxyz[i]

    def fill(self) -> None:
        """Compute every block not computed yet (stops early when :attr:`cancelled` is set)."""
        for b in range(len(self._ready)):
            if self.cancelled.is_set():
                return
            self._block(b)


def _shape_of(geometry) -> tuple[str, tuple[float, ...]] | None:
    kind = type(geometry).__name__
    if kind == "Box":
        return "box", tuple(float(v) * 2 for v in geometry.halfSide)
    if kind == "Cylinder":
        return "cylinder", (float(geometry.radius), 2 * float(geometry.halfLength))
    if kind == "Sphere":
        return "sphere", (float(geometry.radius),)
    if kind == "Capsule":
        return "capsule", (float(geometry.radius), float(geometry.halfLength))
    return None


_VISUAL_CACHE: dict[int, RobotVisual] = {}
_VISUAL_LOCK = threading.Lock()


def robot_visual(robot: RobotModel) -> RobotVisual:
    """The drawable description of a robot (built once per loaded model, then cached).

    Example:
        >>> from robot_model import load_ergocub
        >>> visual = robot_visual(load_ergocub(prefer_real=False))
        >>> [p.shape for p in visual.parts][:3]
        ['box', 'cylinder', 'cylinder']
        >>> robot_visual(visual.robot) is visual
        True

    Each visual geometry is attached to the nearest driven joint above its link (its child
    link is the anchor); joints that are not driven stay at their neutral value, so the
    placement of a geometry relative to its anchor is constant and computed here once.
    Geometries below no driven joint (the legs, the pelvis) are fixed to the base. A geometry
    that is neither a primitive nor an existing mesh file is left out, with a warning.

    Raises:
        VisualError: the robot was loaded without visuals.
    """
    with _VISUAL_LOCK:
        cached = _VISUAL_CACHE.get(id(robot))
        if cached is not None and cached.robot is robot:
            return cached
    if robot.visual_model is None:
        raise VisualError(
            f"robot {robot.name!r} was loaded without visuals; load it with visuals=True"
        )
    kin = Kinematics(robot)
    model = robot.model
    driven = {int(model.getJointId(n)) for n in kin.joint_names}

    def anchor_of(joint_id: int) -> tuple[str, bool]:
        jid = joint_id
        while jid > 0 and jid not in driven:
            jid = int(model.parents[jid])
        if jid == 0:
            return kin.base_frame or model.frames[1].name, False
        for frame in model.frames:  # the joint's child link (first body frame on it)
            if frame.parentJoint == jid and frame.type == pin.FrameType.BODY:
                return frame.name, True
        raise VisualError(  # pragma: no cover - URDF joints always have a child link
            f"joint {model.names[jid]!r} of {robot.name!r} has no child link"
        )

    geoms = list(robot.visual_model.geometryObjects)
    links = sorted({model.frames[g.parentFrame].name for g in geoms})
    link_anchor = {
        link: anchor_of(model.frames[model.getFrameId(link)].parentJoint) for link in links
    }
    anchor_names = sorted({a for a, _ in link_anchor.values()})
    names = list(dict.fromkeys(links + anchor_names))
    neutral = kin.poses(np.zeros((1, len(kin.joint_names))), frames=names)[0]
    pose = dict(zip(names, neutral))
    parts: list[VisualPart] = []
    for g in geoms:
        frame = model.frames[g.parentFrame]
        if frame.parentJoint != g.parentJoint:
            raise VisualError(
                f"geometry {g.name!r} of {robot.name!r}: its frame {frame.name!r} is on "
                "another joint than the geometry; fix the visual's link in the URDF"
            )
        local = frame.placement.inverse() * g.placement  # geometry in its link
        anchor, _moving = link_anchor[frame.name]
        rel = np.linalg.inv(pose[anchor]) @ pose[frame.name] @ np.asarray(local.homogeneous)
        shape = _shape_of(g.geometry)
        mesh_path = str(g.meshPath) if getattr(g, "meshPath", "") else None
        if shape is None:
            if mesh_path is None or not Path(mesh_path).is_file():
                logger.warning(
                    "geometry %s (%s) of %s is neither a primitive nor a mesh file; not drawn",
                    g.name,
                    type(g.geometry).__name__,
                    frame.name,
                )
                continue
            shape = ("mesh", ())
        p, w = _pose_to_pq(rel)
        rgba = tuple(float(c) for c in np.asarray(g.meshColor).reshape(-1)[:4])
        parts.append(
            VisualPart(
                g.name,
                frame.name,
                anchor,
                shape[0],
                shape[1],
                mesh_path if shape[0] == "mesh" else None,
                tuple(float(s) for s in np.asarray(g.meshScale).reshape(-1)[:3]),  # type: ignore[arg-type]
                rgba if len(rgba) == 4 else (0.8, 0.8, 0.8, 1.0),  # type: ignore[arg-type]
                p,
                w,
            )
        )
    used = {p.anchor for p in parts}
    driven_anchors = {a for a, is_moving in link_anchor.values() if is_moving}
    moving = tuple(a for a in anchor_names if a in used and a in driven_anchors)
    fixed = {a: _pose_to_pq(pose[a]) for a in sorted(used) if a not in moving}
    root_height = ROOT_HEIGHT_M
    if model.existFrame("l_sole"):
        root_height = float(
            -kin.poses(np.zeros((1, len(kin.joint_names))), frames=["l_sole"])[0, 0, 2, 3]
        )
    visual = RobotVisual(robot, kin, tuple(parts), moving, fixed, root_height)
    with _VISUAL_LOCK:
        _VISUAL_CACHE[id(robot)] = visual
    return visual
