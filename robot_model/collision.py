"""The collision geometry of a robot description, as plain records placed in link frames.

Example::

    from robot_model import collision_shapes, load_ergocub
    robot = load_ergocub(prefer_real=False, visuals=False)
    shapes = collision_shapes(robot, ["l_forearm", "l_hand_palm"])
    [(s.link, s.kind) for s in shapes]   # [('l_forearm', 'cylinder'), ('l_hand_palm', 'box'), ...]

The geometry is read with Pinocchio's collision model (``pin.buildGeomFromUrdf(...,
pin.GeometryType.COLLISION)``): primitives (box, cylinder, sphere) keep their sizes, meshes their
file and scale. Each shape is placed in the frame of the nearest of the requested links that
carries it: a shape of a link further down the tree (a finger under the palm) is attached to
that ancestor at the description's neutral configuration (fingers straight).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

from .model import MeshNotFoundError, RobotModel, RobotModelError

__all__ = ["CollisionShape", "collision_shapes"]

Kind = Literal["box", "cylinder", "sphere", "mesh"]


@dataclass(frozen=True)
class CollisionShape:
    """One collision shape of a link.

    Attributes:
        link: the requested link whose frame ``placement`` is in.
        kind: ``box``, ``cylinder`` (its axis along z), ``sphere`` or ``mesh``.
        size: half-sizes (box, 3), (radius, half-length) (cylinder), (radius,) (sphere), the
            mesh's scale (mesh, 3).
        placement: (4, 4) pose of the shape in the link's frame.
        mesh: the mesh file (mesh only).
        owner: the description's link that carries the shape (``link`` or a link below it).
    """

    link: str
    kind: Kind
    size: tuple[float, ...]
    placement: np.ndarray = field(repr=False)
    mesh: Path | None = None
    owner: str = ""


def _size(obj) -> tuple[Kind, tuple[float, ...]]:
    geom = obj.geometry
    name = type(geom).__name__
    if name == "Box":
        return "box", tuple(float(v) for v in geom.halfSide)
    if name == "Cylinder":
        return "cylinder", (float(geom.radius), float(geom.halfLength))
    if name == "Sphere":
        return "sphere", (float(geom.radius),)
    if obj.meshPath:
        return "mesh", tuple(float(v) for v in obj.meshScale)
    raise RobotModelError(
        f"collision geometry {obj.name!r} is a {name}; only boxes, cylinders, spheres and "
        "meshes are read"
    )


def collision_shapes(robot: RobotModel, links: Sequence[str]) -> list[CollisionShape]:
    """The collision shapes of ``links`` and of the links below them (each attached to the
    nearest requested ancestor), in the order of the description.

    Raises:
        RobotModelError: a requested link is not in the description.
        MeshNotFoundError: a collision mesh of the description cannot be loaded.
    """
    model = robot.model
    missing = [name for name in links if not model.existFrame(name)]
    if missing:
        raise RobotModelError(f"{robot.urdf}: no link named {', '.join(missing)}")
    try:
        geom = pin.buildGeomFromUrdf(
            model,
            str(robot.urdf),
            pin.GeometryType.COLLISION,
            package_dirs=[str(p) for p in robot.package_dirs],
        )
    except (RuntimeError, ValueError) as exc:
        raise MeshNotFoundError(
            f"{robot.urdf}: its collision geometry could not be loaded ({exc}); pass the "
            "folder that contains the package folder as package_dirs"
        ) from exc
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    frames = {name: model.getFrameId(name) for name in links}
    out = []
    for obj in geom.geometryObjects:
        joint = model.frames[obj.parentFrame].parentJoint
        chain = list(model.supports[joint])  # joints from the root down to the shape's
        owner = model.frames[obj.parentFrame].name
        # the requested link deepest in the chain (the shape's own link first on a tie)
        best = None
        for name, fid in frames.items():
            j = model.frames[fid].parentJoint
            if j in chain:
                key = (chain.index(j), name == owner)
                if best is None or key > best[0]:
                    best = (key, name, fid)
        if best is None:
            continue
        _, link, fid = best
        world = data.oMi[joint] * obj.placement
        local = data.oMf[fid].actInv(world).homogeneous
        kind, size = _size(obj)
        mesh = Path(obj.meshPath) if kind == "mesh" else None
        if mesh is not None and not mesh.is_file():
            raise MeshNotFoundError(f"{robot.urdf}: collision mesh {mesh} of {owner!r} not found")
        out.append(CollisionShape(link, kind, size, np.array(local), mesh, owner))
    return out
