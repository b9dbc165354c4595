"""Which robot descriptions are installed, and which one a log should use.

Example::

    from robot_model.discovery import discover_robots, robot_for_log, robots_table

    found = discover_robots()                 # ergoCubs on the model paths, then iCubs
    print(robots_table(found))                # what `neme robots` prints
    choice = robot_for_log("ergoCubSN002", found=found)
    print(choice.name, choice.reason)         # the description for that log, and why
    robot = choice.load()                     # a RobotModel (real, or the embedded fallback)

ergoCub descriptions (icub-tech-iit/ergocub-software) are found through the model path
variables (:data:`robot_model.MODEL_PATH_VARIABLES`, in that order, each entry in order), as
``<entry>/ergoCub/robots/<robot>/model.urdf``; the first occurrence of a URDF wins, exactly as
:func:`robot_model.find_ergocub` (and so :func:`robot_model.load_ergocub`) searches. iCub
descriptions come from the ``icub-models`` Python package when it is installed.
"""

from __future__ import annotations

import difflib
import logging
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from .model import (
    DEFAULT_ERGOCUB,
    MODEL_PATH_VARIABLES,
    RobotModel,
    embedded_urdf,
    ergocub_package,
    load_urdf,
    model_path_roots,
)

logger = logging.getLogger(__name__)

Distribution = Literal["ergocub-software", "icub-models"]

#: The ``variable`` of robots that come from the icub-models Python package.
ICUB_MODELS = "icub-models"


@dataclass(frozen=True)
class FoundRobot:
    """One installed robot description.

    Example::

        robot = discover_robots()[0]
        robot.name, robot.variable, robot.has_meshes   # ('ergoCubSN002', 'GAZEBO_MODEL_PATH', True)

    ``package_root`` is the folder that contains the package folder (``ergoCub/`` or ``iCub/``),
    the package dir for ``package://`` URIs. ``variable`` is the environment variable whose
    entry found it (or ``"icub-models"``). ``has_meshes`` is True when every visual mesh URI of
    the URDF resolves to a file (the robot renders with its real meshes); ``missing_meshes``
    counts the ones that do not.
    """

    name: str
    urdf: Path
    package_root: Path
    variable: str
    has_meshes: bool
    source: Distribution
    missing_meshes: int = 0

    @property
    def is_ergocub(self) -> bool:
        """True for ergoCub descriptions (ergocub-software)."""
        return self.source == "ergocub-software"

    def load(self, *, visuals: bool = True) -> RobotModel:
        """Load this description (without visuals when its meshes are missing).

        Example::

            robot = discover_robots()[0].load()
        """
        with_visuals = visuals and self.has_meshes
        if visuals and not self.has_meshes:
            logger.warning(
                "%s: %d visual meshes do not resolve; loading %s without visuals",
                self.urdf,
                self.missing_meshes,
                self.name,
            )
        return load_urdf(
            self.urdf, [self.package_root], visuals=with_visuals, name=self.name, source="real"
        )


@dataclass(frozen=True)
class RobotChoice:
    """The description chosen for a log, and why.

    Example::

        choice = robot_for_log("ergoCubSN001")
        choice.source, choice.exact, choice.reason
        # ('real', True, 'ergoCubSN001 found through GAZEBO_MODEL_PATH')

    ``requested`` is the log's ``yarp_robot_name`` ("" when the log has none). ``robot`` is the
    chosen installed description, None for the embedded fallback (then ``urdf`` is the embedded
    URDF). ``exact`` says whether the chosen robot is the requested one. ``warning`` is set when
    the kinematics may differ from the robot of the log (another unit, or the embedded SN001
    twin for a non-SN001 log); it is also logged.
    """

    requested: str
    name: str
    urdf: Path
    source: Literal["real", "embedded"]
    exact: bool
    reason: str
    robot: FoundRobot | None = None
    warning: str | None = None

    @property
    def variable(self) -> str | None:
        """The environment variable that found the chosen description (None if embedded)."""
        return self.robot.variable if self.robot is not None else None

    def load(self, *, visuals: bool = True) -> RobotModel:
        """Load the chosen description.

        Example::

            robot = robot_for_log("ergoCubSN002").load(visuals=False)
        """
        if self.robot is None:
            return load_urdf(self.urdf, visuals=visuals, name="ergoCub", source="embedded")
        return self.robot.load(visuals=visuals)


# ---------------------------------------------------------------------------------------
# discovery
# ---------------------------------------------------------------------------------------
def _mesh_uris(urdf: Path) -> list[str]:
    """The filenames of the visual meshes of a URDF (empty if it does not parse)."""
    try:
        root = ET.parse(urdf).getroot()
    except (ET.ParseError, OSError) as exc:
        logger.warning("cannot read %s: %s", urdf, exc)
        return []
    return [
        mesh.get("filename", "")
        for link in root.iter("link")
        for visual in link.iter("visual")
        for mesh in visual.iter("mesh")
    ]


def _mesh_resolves(uri: str, urdf_dir: Path, roots: Sequence[Path]) -> bool:
    """Whether a mesh URI names an existing file (robotology ``package://``/``model://`` rules)."""
    for scheme in ("package://", "model://"):
        if uri.startswith(scheme):
            rest = uri[len(scheme) :]
            return bool(rest) and any((root / rest).is_file() for root in roots)
    if uri.startswith("file://"):
        return Path(uri[len("file://") :]).is_file()
    if "://" in uri or not uri:
        return False
    path = Path(uri)
    return (path if path.is_absolute() else urdf_dir / path).is_file()


def _missing_meshes(urdf: Path, package_root: Path, extra_roots: Sequence[Path]) -> int:
    roots = [package_root, *extra_roots]
    return sum(not _mesh_resolves(uri, urdf.parent, roots) for uri in _mesh_uris(urdf))


def _icub_robots(seen: set[Path]) -> list[FoundRobot]:
    try:
        import icub_models
    except ImportError:
        return []
    found: list[FoundRobot] = []
    package_root = Path(icub_models.get_models_path()).resolve().parent.parent  # holds iCub/
    for name in sorted(icub_models.get_robot_names()):
        urdf = Path(icub_models.get_model_file(name)).resolve()
        if urdf in seen or not urdf.is_file():
            continue
        seen.add(urdf)
        missing = _missing_meshes(urdf, package_root, ())
        found.append(
            FoundRobot(name, urdf, package_root, ICUB_MODELS, missing == 0, "icub-models", missing)
        )
    return found


def discover_robots(
    environ: Mapping[str, str] | None = None, *, include_icub: bool = True
) -> list[FoundRobot]:
    """Every installed robot description: ergoCubs on the model paths, then icub-models' iCubs.

    Example::

        discover_robots({"GAZEBO_MODEL_PATH": "/opt/share"}, include_icub=False)
        # [FoundRobot(name='ergoCubSN001', ...), FoundRobot(name='ergoCubSN002', ...)]

    ``environ`` defaults to ``os.environ``. ergoCubs come in the precedence order of
    :func:`robot_model.find_ergocub` (variables in :data:`robot_model.MODEL_PATH_VARIABLES`
    order, entries in order, robots by name within an install); a URDF reached through several
    entries is listed once, with the first variable that found it. The same robot name in two
    installs is listed twice: the first one is what ``load_ergocub(name)`` loads.
    """
    roots = model_path_roots(environ)
    all_roots = [root for _, root in roots]
    seen: set[Path] = set()
    found: list[FoundRobot] = []
    for variable, root in roots:
        package = ergocub_package(root)
        if package is None:
            continue
        for urdf in sorted((package / "robots").glob("*/model.urdf")):
            resolved = urdf.resolve()
            if resolved in seen or not resolved.is_file():
                continue
            seen.add(resolved)
            # the folder that contains ergoCub/ (URIs are package://ergoCub/...); the unresolved
            # one if a symbolic link gave the package folder another name
            package_root = (
                resolved.parents[3] if resolved.parents[2].name == "ergoCub" else package.parent
            )
            missing = _missing_meshes(resolved, package_root, all_roots)
            found.append(
                FoundRobot(
                    urdf.parent.name,
                    resolved,
                    package_root,
                    variable,
                    missing == 0,
                    "ergocub-software",
                    missing,
                )
            )
    if include_icub:
        found.extend(_icub_robots(seen))
    logger.debug("discovered %d robot descriptions", len(found))
    return found


# ---------------------------------------------------------------------------------------
# choosing the description of a log
# ---------------------------------------------------------------------------------------
_SERIAL = re.compile(r"SN(\d+)$", re.IGNORECASE)


def _closest(requested: str, candidates: Sequence[FoundRobot]) -> FoundRobot:
    """The candidate most like ``requested``: the nearest serial number (SN003 -> SN002), else
    the most similar name; ties go to the lower serial, then to the search order."""
    serial = _SERIAL.search(requested)

    def key(item: tuple[int, FoundRobot]) -> tuple[float, float, int]:
        index, robot = item
        other = _SERIAL.search(robot.name)
        if serial is not None and other is not None:
            return (abs(int(other.group(1)) - int(serial.group(1))), int(other.group(1)), index)
        similarity = difflib.SequenceMatcher(None, requested.lower(), robot.name.lower()).ratio()
        return (float("inf"), -similarity, index)

    return min(enumerate(candidates), key=key)[1]


def _searched() -> str:
    return ", ".join(MODEL_PATH_VARIABLES)


def robot_for_log(
    yarp_robot_name: str | None,
    environ: Mapping[str, str] | None = None,
    *,
    found: Sequence[FoundRobot] | None = None,
) -> RobotChoice:
    """The description for a log recorded on ``yarp_robot_name``, with the reason.

    Example::

        choice = robot_for_log("ergoCubSN001")     # that robot's URDF if installed
        choice = robot_for_log("ergoCubSN007")     # closest installed ergoCub, with a warning
        robot = choice.load()

    Rules, in order: an installed description of that exact name (the first in search order,
    as :func:`robot_model.load_ergocub` would load it; case-insensitive if no exact match);
    else the closest installed ergoCub (nearest serial number, else most similar name), with a
    warning; else the embedded description (SN001 kinematics, primitive visuals), with a
    warning unless the log is from SN001. A log without a name is treated as
    ``ergoCubSN001``. ``found`` (from :func:`discover_robots`) saves a second search.
    """
    requested = (yarp_robot_name or "").strip()
    target = requested or DEFAULT_ERGOCUB
    robots = list(found) if found is not None else discover_robots(environ)
    unnamed = "" if requested else "the log names no robot (no yarp_robot_name); "
    match = next((r for r in robots if r.name == target), None) or next(
        (r for r in robots if r.name.lower() == target.lower()), None
    )
    if match is not None:
        return RobotChoice(
            requested,
            match.name,
            match.urdf,
            "real",
            True,
            f"{unnamed}{match.name} found through {match.variable} ({match.urdf})",
            match,
        )
    ergocubs = [r for r in robots if r.is_ergocub]
    if ergocubs:
        chosen = _closest(target, ergocubs)
        names = ", ".join(dict.fromkeys(r.name for r in ergocubs))
        warning = (
            f"{unnamed}no description of {target} is installed; using the closest one, "
            f"{chosen.name} ({chosen.variable}): its kinematics may differ from the robot "
            "of the log"
        )
        logger.warning("%s", warning)
        return RobotChoice(
            requested,
            chosen.name,
            chosen.urdf,
            "real",
            False,
            f"{warning}. Installed ergoCubs: {names}",
            chosen,
            warning,
        )
    urdf = embedded_urdf()
    reason = (
        f"{unnamed}no ergoCub description found through {_searched()}; using the "
        f"embedded description ({urdf.name}: {DEFAULT_ERGOCUB} kinematics, primitive "
        "visuals)"
    )
    warning = None
    if target.lower() != DEFAULT_ERGOCUB.lower():
        warning = (
            f"the log is from {target} but only the embedded description "
            f"({DEFAULT_ERGOCUB} kinematics) is available; install ergocub-software and "
            f"make it visible through one of {_searched()}"
        )
        logger.warning("%s", warning)
    return RobotChoice(requested, "ergoCub", urdf, "embedded", False, reason, None, warning)


# ---------------------------------------------------------------------------------------
# the `neme robots` table
# ---------------------------------------------------------------------------------------
def default_ergocub(found: Sequence[FoundRobot]) -> FoundRobot | None:
    """The description ``load_ergocub()`` loads by default (None: the embedded one).

    Example::

        default_ergocub(discover_robots())   # FoundRobot(name='ergoCubSN001', ...) or None
    """
    return next((r for r in found if r.is_ergocub and r.name == DEFAULT_ERGOCUB), None)


def robots_table(found: Sequence[FoundRobot]) -> str:
    """A plain-text table of the found descriptions, as ``neme robots`` prints it.

    Example::

        print(robots_table(discover_robots()))
        #    name          found via          meshes           urdf
        # *  ergoCubSN001  GAZEBO_MODEL_PATH  no (66 missing)  /opt/share/ergoCub/robots/...
        #    ergoCubSN002  GAZEBO_MODEL_PATH  yes              /opt/share/ergoCub/robots/...

    Columns: name, the variable that found it, whether its meshes resolve, the URDF. A ``*``
    marks the one ``load_ergocub()`` picks by default; the closing lines say which one that is
    and that the embedded description is the fallback.
    """
    default = default_ergocub(found)
    embedded = embedded_urdf()
    lines: list[str] = []
    if found:
        rows = [("", "name", "found via", "meshes", "urdf")]
        for r in found:
            meshes = "yes" if r.has_meshes else f"no ({r.missing_meshes} missing)"
            rows.append(("*" if r is default else "", r.name, r.variable, meshes, str(r.urdf)))
        widths = [max(len(row[i]) for row in rows) for i in range(4)]
        for row in rows:
            cells = [row[i].ljust(widths[i]) for i in range(4)] + [row[4]]
            lines.append("  ".join(cells).rstrip())
        lines.append("")
    else:
        lines.append(f"No robot descriptions found (searched {_searched()} and icub-models).")
    if default is not None:
        lines.append(
            f"* load_ergocub() loads {default.name} from {default.variable} "
            f"({'with' if default.has_meshes else 'without'} its meshes)."
        )
    else:
        lines.append(
            f"load_ergocub() loads the embedded description: no {DEFAULT_ERGOCUB} installed."
        )
    lines.append(
        f"Fallback: the embedded ergoCub description ({embedded}; {DEFAULT_ERGOCUB} "
        "kinematics, primitive visuals), used when no real one is found."
    )
    return "\n".join(lines) + "\n"


__all__ = [
    "FoundRobot",
    "ICUB_MODELS",
    "RobotChoice",
    "default_ergocub",
    "discover_robots",
    "robot_for_log",
    "robots_table",
]
