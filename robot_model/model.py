"""Load robot descriptions (URDF) through Pinocchio, resolving ``package://`` and ``model://`` URIs.

Example::

    from robot_model import load_ergocub
    robot = load_ergocub()              # the real ergoCub if installed, else the embedded one
    print(robot.name, robot.source, robot.model.nq)

Mesh URIs follow the robotology convention (``resolve_robotics_uri_py``): ``package://P/x.stl``
is looked up as ``<root>/P/x.stl`` for every root in the explicit ``package_dirs`` and in the
model path variables (GAZEBO_MODEL_PATH, ROS_PACKAGE_PATH, AMENT_PREFIX_PATH/share, ...).
"""

from __future__ import annotations

import logging
import os
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import pinocchio as pin
import resolve_robotics_uri_py as rru

logger = logging.getLogger(__name__)

Source = Literal["embedded", "real"]

#: Environment variables searched (in this order) for ``ergoCub/robots/<robot>/model.urdf``.
#: AMENT_PREFIX_PATH and CONDA_PREFIX entries are install prefixes: their ``share/`` folder is
#: searched (``<prefix>/share/ergoCub/robots/...``, as ergocub-software installs itself).
MODEL_PATH_VARIABLES: tuple[str, ...] = (
    "GAZEBO_MODEL_PATH",
    "ROS_PACKAGE_PATH",
    "AMENT_PREFIX_PATH",
    "GZ_SIM_RESOURCE_PATH",
    "IGN_GAZEBO_RESOURCE_PATH",
    "SDF_PATH",
    "CONDA_PREFIX",
)

#: The variables of :data:`MODEL_PATH_VARIABLES` whose entries are prefixes (``share/`` searched).
PREFIX_VARIABLES: frozenset[str] = frozenset({"AMENT_PREFIX_PATH", "CONDA_PREFIX"})

#: The variables a folder can be added to (the others name install prefixes).
_SEARCH_PATH_VARIABLES = tuple(v for v in MODEL_PATH_VARIABLES if v not in PREFIX_VARIABLES)

DEFAULT_ERGOCUB = "ergoCubSN001"


class RobotModelError(Exception):
    """A robot description could not be found, parsed or used."""


class URDFNotFoundError(RobotModelError, FileNotFoundError):
    """The URDF file (or a named robot) does not exist."""


class URDFParseError(RobotModelError, ValueError):
    """Pinocchio could not build a model from the URDF."""


class MeshNotFoundError(RobotModelError, FileNotFoundError):
    """A visual mesh URI of the URDF does not resolve to an existing file."""


@dataclass(frozen=True)
class RobotModel:
    """A loaded robot: the Pinocchio model plus where it came from.

    Example::

        robot = load_urdf("robot_model/ergocub/ergoCub.urdf")
        data = robot.model.createData()

    ``model`` and ``visual_model`` are Pinocchio objects (mutable by nature): treat them as
    read-only descriptions and make your own ``Data`` buffers.
    """

    name: str
    urdf: Path
    model: pin.Model = field(repr=False)
    visual_model: pin.GeometryModel | None = field(default=None, repr=False)
    package_dirs: tuple[Path, ...] = ()
    source: Source = "real"

    @property
    def joint_names(self) -> list[str]:
        """Names of the model's joints, in Pinocchio order (without "universe")."""
        return list(self.model.names)[1:]

    @property
    def total_mass(self) -> float:
        """Sum of all link masses [kg]."""
        return float(sum(inertia.mass for inertia in self.model.inertias))


def embedded_urdf() -> Path:
    """Path of the project's own ergoCub URDF (primitive visuals, SN001 kinematics).

    Example::

        robot = load_urdf(embedded_urdf())
    """
    path = Path(__file__).resolve().parent / "ergocub" / "ergoCub.urdf"
    if not path.is_file():
        raise URDFNotFoundError(
            f"embedded URDF missing at {path}; regenerate it with "
            "`python -m robot_model.ergocub.generate`"
        )
    return path


def model_path_roots(environ: Mapping[str, str] | None = None) -> list[tuple[str, Path]]:
    """The folders the model path variables name, in search order, with the variable of each.

    Example::

        model_path_roots({"AMENT_PREFIX_PATH": "/opt/ros/jazzy"})
        # [('AMENT_PREFIX_PATH', PosixPath('/opt/ros/jazzy/share'))]

    ``environ`` defaults to ``os.environ``. Prefix variables (:data:`PREFIX_VARIABLES`) give
    their ``share/`` folder. Empty entries are skipped; folders are not checked for existence.
    """
    env = os.environ if environ is None else environ
    roots: list[tuple[str, Path]] = []
    for var in MODEL_PATH_VARIABLES:
        for entry in env.get(var, "").split(os.pathsep):
            if not entry.strip():
                continue
            root = Path(entry.strip()).expanduser()
            roots.append((var, root / "share" if var in PREFIX_VARIABLES else root))
    return roots


def _env_roots(environ: Mapping[str, str] | None = None) -> list[Path]:
    return [root for _, root in model_path_roots(environ)]


def ergocub_package(root: Path) -> Path | None:
    """The ``ergoCub`` package folder a model path entry points at, or None.

    Example::

        ergocub_package(Path("/opt/share"))   # PosixPath('/opt/share/ergoCub') if installed

    An entry may be the folder that contains ``ergoCub/`` (``<prefix>/share``), the ``ergoCub``
    folder itself, or its ``robots/`` folder (as robotology setups put in GAZEBO_MODEL_PATH).
    """
    candidates = [root / "ergoCub"]
    if root.name == "ergoCub":
        candidates.append(root)
    if root.name == "robots" and root.parent.name == "ergoCub":
        candidates.append(root.parent)
    return next((package for package in candidates if (package / "robots").is_dir()), None)


def find_ergocub(
    robot: str = DEFAULT_ERGOCUB,
    explicit: str | os.PathLike[str] | None = None,
    *,
    environ: Mapping[str, str] | None = None,
) -> Path | None:
    """Find a real ergoCub URDF, or return None.

    Example::

        path = find_ergocub("ergoCubSN002")   # e.g. .../ergoCub/robots/ergoCubSN002/model.urdf

    Looks at ``explicit`` first (a ``model.urdf`` file, a robot folder, the ``ergoCub`` package
    folder or the folder that contains it), then at every entry of the model path variables
    (:data:`MODEL_PATH_VARIABLES`, read from ``environ``, by default ``os.environ``) for
    ``ergoCub/robots/<robot>/model.urdf`` (see :func:`ergocub_package` for the layouts).
    An explicit path that holds no URDF raises :class:`URDFNotFoundError` (a typo should not
    silently fall back to another model).
    """
    relative = Path("ergoCub") / "robots" / robot / "model.urdf"
    if explicit is not None:
        base = Path(explicit).expanduser()
        candidates = [
            base,
            base / "model.urdf",
            base / "robots" / robot / "model.urdf",
            base / relative,
        ]
        for candidate in candidates:
            if candidate.is_file():
                return candidate.resolve()
        raise URDFNotFoundError(
            f"no ergoCub URDF at {base}: expected a model.urdf file or a folder containing "
            f"{relative} (tried {', '.join(str(c) for c in candidates)})"
        )
    for root in _env_roots(environ):
        package = ergocub_package(root)
        candidate = package / "robots" / robot / "model.urdf" if package is not None else None
        if candidate is not None and candidate.is_file():
            return candidate.resolve()
    return None


def _resolve_uri(uri: str, urdf_dir: Path, package_dirs: Sequence[Path]) -> Path:
    """Absolute path of a mesh URI; relative paths are relative to the URDF's folder."""
    if "://" not in uri and not uri.startswith("file:"):
        path = Path(uri) if Path(uri).is_absolute() else urdf_dir / uri
        if not path.is_file():
            raise FileNotFoundError(uri)
        return path.resolve()
    with warnings.catch_warnings():  # duplicates / missing env folders are not our error
        warnings.simplefilter("ignore")
        return Path(rru.resolve_robotics_uri(uri, package_dirs=[str(p) for p in package_dirs]))


def _resolved_urdf_text(path: Path, package_dirs: Sequence[Path]) -> str:
    """The URDF text with every visual mesh filename replaced by an absolute path."""
    tree = ET.parse(path)
    for link in tree.getroot().iter("link"):
        for visual in link.iter("visual"):
            for mesh in visual.iter("mesh"):
                uri = mesh.get("filename", "")
                try:
                    mesh.set("filename", str(_resolve_uri(uri, path.parent, package_dirs)))
                except FileNotFoundError:
                    raise MeshNotFoundError(
                        f"{path}: mesh {uri!r} of link {link.get('name')!r} not found. Pass "
                        "package_dirs=[<folder containing the package folder>] (for "
                        "package://ergoCub/... the folder that contains 'ergoCub/'), or add that "
                        f"folder to one of {', '.join(_SEARCH_PATH_VARIABLES)}; or load with "
                        "visuals=False"
                    ) from None
    return ET.tostring(tree.getroot(), encoding="unicode")


def load_urdf(
    path: str | os.PathLike[str],
    package_dirs: Sequence[str | os.PathLike[str]] | None = None,
    *,
    visuals: bool = True,
    name: str | None = None,
    source: Source = "real",
) -> RobotModel:
    """Load any URDF as a fixed-base Pinocchio model, with its visual geometry.

    Example::

        robot = load_urdf("model.urdf", package_dirs=["/opt/share"])   # /opt/share/ergoCub/...

    ``package_dirs`` are roots that contain package folders. With ``visuals=False`` meshes are
    neither resolved nor loaded (kinematics and dynamics only).
    """
    path = Path(path).expanduser()
    if not path.is_file():
        raise URDFNotFoundError(
            f"URDF file not found: {path}; check the path or use load_ergocub()"
        )
    roots = tuple(Path(p).expanduser().resolve() for p in (package_dirs or ()))
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise URDFParseError(f"Pinocchio could not parse {path}: {exc}") from exc
    visual_model = None
    if visuals:
        text = _resolved_urdf_text(path, roots)
        try:
            visual_model = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL)
        except (RuntimeError, ValueError) as exc:
            raise URDFParseError(f"Pinocchio could not load the visuals of {path}: {exc}") from exc
    robot_name = name or model.name or path.stem
    logger.debug(
        "loaded %s from %s (%d dof, %s visuals)",
        robot_name,
        path,
        model.nq,
        visual_model.ngeoms if visual_model is not None else "no",
    )
    return RobotModel(robot_name, path.resolve(), model, visual_model, roots, source)


_LOGGED: set[str] = set()


def _log_once(message: str) -> None:
    """Which description is used, said once per process and description (not at every load)."""
    if message not in _LOGGED:
        _LOGGED.add(message)
        logger.info(message)


def load_ergocub(
    robot: str | None = None,
    path: str | os.PathLike[str] | None = None,
    prefer_real: bool = True,
    *,
    visuals: bool = True,
) -> RobotModel:
    """Load ergoCub: a real description when one is found, the embedded one otherwise.

    Example::

        robot = load_ergocub()                          # real SN001 if installed, else embedded
        robot = load_ergocub("ergoCubSN002")            # real meshes, when installed
        robot = load_ergocub(prefer_real=False)         # always the embedded description

    The real one is searched with :func:`find_ergocub` (``path``, then the model path
    variables). Its package root (the folder containing ``ergoCub/``) is passed as package dir.
    If a real model's meshes are missing, it is loaded without visuals (with a warning).
    """
    robot = robot or DEFAULT_ERGOCUB
    found = find_ergocub(robot, path) if (prefer_real or path is not None) else None
    if found is None:
        _log_once(
            f"using the embedded ergoCub description ({embedded_urdf().name}); no real {robot} "
            f"found in {', '.join(MODEL_PATH_VARIABLES)}"
        )
        return load_urdf(embedded_urdf(), visuals=visuals, name="ergoCub", source="embedded")
    package_root = (
        found.parents[3] if found.parent.parent.parent.name == "ergoCub" else found.parent
    )
    _log_once(f"using the real {robot} description at {found}")
    try:
        return load_urdf(found, [package_root], visuals=visuals, name=robot, source="real")
    except MeshNotFoundError as exc:
        logger.warning("%s; loading %s without visuals", exc, robot)
        return load_urdf(found, [package_root], visuals=False, name=robot, source="real")


def load_icub(name: str = "iCubGazeboV2_5", *, visuals: bool = True) -> RobotModel:
    """Load an iCub model by name from the ``icub-models`` package.

    Example::

        icub = load_icub("iCubGazeboV2_7")
    """
    try:
        import icub_models
    except ImportError as exc:  # pragma: no cover - icub-models is a dependency of the tests
        raise RobotModelError(
            "load_icub needs the icub-models package: pip install icub-models"
        ) from exc
    names = sorted(icub_models.get_robot_names())
    if name not in names:
        raise URDFNotFoundError(f"unknown iCub model {name!r}; icub-models has: {', '.join(names)}")
    urdf = Path(icub_models.get_model_file(name))
    package_root = Path(icub_models.get_models_path()).parent.parent  # holds iCub/meshes/...
    try:
        return load_urdf(urdf, [package_root], visuals=visuals, name=name)
    except MeshNotFoundError as exc:
        logger.warning("%s; loading %s without visuals", exc, name)
        return load_urdf(urdf, [package_root], visuals=False, name=name)
