"""The bench's payload in MuJoCo, its hands made of the robot description's collision geometry:
held by level palms, dropped when they part, sliding off past the friction angle; trials are
independent and step together."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from neme.bench import HAND_LINKS, HandPoses, PayloadConfig, PayloadWorld
from neme.errors import ConfigError

CENTRE = np.array([0.35, 0.0, 0.95])


def _world(n: int, config: PayloadConfig | None = None, robot=None, gap_m: float = 0.02):
    world = PayloadWorld(n, config, robot)
    hands = world.level_palms(CENTRE, gap_m=gap_m)
    world.set_hands(hands)
    top = CENTRE + [0.0, 0.0, world.box_on_palms_m + 0.002]
    world.place_box(np.tile(top, (n, 1)))
    return world, hands


def _run(world: PayloadWorld, hands, seconds: float, dt: float = 0.1) -> list[np.ndarray]:
    held = []
    for k in range(int(round(seconds / dt))):
        world.step(hands(k * dt) if callable(hands) else hands, dt)
        held.append(world.held())
    return held


def test_a_box_on_level_closed_palms_stays_for_5_s():
    world, hands = _world(1)
    held = _run(world, hands, 0.5)  # it settles on the forearms and fingertips
    start = world.box_position().copy()
    held += _run(world, hands, 5.0)
    assert all(h[0] for h in held[3:])  # held from the first steps to the end
    drift = np.linalg.norm(world.box_position() - start)
    assert drift < 0.01, f"the box crept {drift * 100:.1f} cm on still palms"


def test_palms_moved_apart_drop_the_box_within_1_s():
    config = PayloadConfig()
    world, hands = _world(1)
    assert all(h[0] for h in _run(world, hands, 1.0)[3:])
    apart = world.level_palms(CENTRE, gap_m=2 * config.box_half_m[1] + 0.3)
    held = _run(world, apart, 1.0)
    assert not held[-1][0]
    assert world.box_position()[0, 2] < CENTRE[2] - config.fallen_m  # it fell, not hovering
    assert not world.touching().any()


@pytest.mark.parametrize(
    "tilt_deg, stays", [(8.0, True), (11.0, True), (18.0, False), (24.0, False)]
)
def test_palms_tilted_past_the_friction_angle_let_it_slide_off(tilt_deg, stays):
    # friction angle atan(0.3) = 16.7 deg. The box leans 9 deg forward on the forearms and
    # fingertips (level_palms), so tilted sideways its slope reaches the friction angle at
    # atan(sqrt(0.3^2 - tan(9 deg)^2)) = 14.3 deg, long before it would tip over the lower
    # hand (about 50 deg)
    config = PayloadConfig(friction=0.3)
    world, level = _world(1, config)
    _run(world, level, 0.5)
    ramp = lambda t: world.level_palms(
        CENTRE, gap_m=0.02, tilt_rad=np.radians(tilt_deg) * min(1.0, t / 2.0), tilt_axis="x"
    )
    _run(world, ramp, 2.0)  # tilt slowly (2 s), then hold it 2 s
    start = world.box_position().copy()
    held = _run(world, ramp(2.0), 2.0)
    slid = np.linalg.norm(world.box_position() - start)
    assert bool(held[-1][0]) is stays, f"slid {slid * 100:.1f} cm at {tilt_deg} deg"
    if stays:
        assert slid < 0.01


def test_trials_are_independent_and_step_together():
    n = 3
    world, hands = _world(n)
    _run(world, hands, 0.5)
    apart = hands.moved([0.0, 0.4, 0.0], side=0, trials=[1]).moved([0.0, -0.4, 0.0], 1, [1])
    held = _run(world, apart, 1.0)
    assert held[-1].tolist() == [True, False, True]
    np.testing.assert_allclose(world.box_position()[0], world.box_position()[2], atol=1e-9)


def test_the_hands_are_the_collision_geometry_of_the_description(tmp_path):
    import mujoco

    from robot_model import embedded_urdf, load_urdf

    text = embedded_urdf().read_text()
    # the left forearm's collision cylinder, 5.2 cm in the description, made 4.4 cm
    old = '<cylinder radius="0.052" length="0.18"/>'
    assert text.count(old) == 2  # both forearms
    urdf = tmp_path / "ergoCub.urdf"
    urdf.write_text(text.replace(old, '<cylinder radius="0.044" length="0.18"/>', 1))
    worlds = [PayloadWorld(1), PayloadWorld(1, robot=load_urdf(urdf, visuals=False))]
    sizes = []
    for w in worlds:
        body = mujoco.mj_name2id(w.model, mujoco.mjtObj.mjOBJ_BODY, "l_forearm0")
        g = w.model.body_geomadr[body]
        assert w.model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER
        sizes.append(w.model.geom_size[g, :2].tolist())
    assert sizes == [[0.052, 0.09], [0.044, 0.09]]
    # the palm's three boxes (palm, fingers, thumb) are where the description puts them
    w = worlds[0]
    w.set_hands(w.level_palms(CENTRE))
    body = mujoco.mj_name2id(w.model, mujoco.mjtObj.mjOBJ_BODY, "l_hand_palm0")
    assert w.model.body_geomnum[body] == 3
    palm_geom = w.model.body_geomadr[body]
    np.testing.assert_allclose(w.model.geom_size[palm_geom], [0.0505, 0.0235, 0.05])
    # the forearm's top with the wrist straight: the cylinder's y (0.002) less the wrist's
    # offset from the forearm (0.002), plus its radius
    np.testing.assert_allclose(w.hand_top_m, 0.002 - 0.002 + 0.052, atol=1e-9)


def test_a_real_description_brings_its_collision_meshes(shared_robots):
    import mujoco

    from robot_model import load_ergocub

    robot = load_ergocub("ergoCubSN002", path=shared_robots / "ergoCub", visuals=False)
    world, hands = _world(1, robot=robot)
    meshes = world.model.geom_type == mujoco.mjtGeom.mjGEOM_MESH
    owners = {s.owner for s in world.shapes}
    assert meshes.sum() == len(world.shapes) == 32  # forearm, wrist, palm, 12 finger parts
    assert {"l_hand_thumb_3", "r_hand_index_3", "l_forearm"} <= owners
    assert {s.link for s in world.shapes} == set(HAND_LINKS)
    held = _run(world, hands, 2.0)
    assert all(h[0] for h in held[3:])


def test_bad_settings_are_refused_with_the_field_named():
    with pytest.raises(ConfigError, match="mass_kg"):
        PayloadConfig(mass_kg=0.0)
    with pytest.raises(ConfigError, match="weld_time_constant_s"):
        PayloadConfig(weld_time_constant_s=0.001, timestep_s=0.002)
    with pytest.raises(ConfigError, match="pos must have shape"):
        HandPoses(np.zeros((2, 3)), np.zeros((2, 8, 3, 3)))
    world = PayloadWorld(2)
    with pytest.raises(ConfigError, match="for 1 trials, the world has 2"):
        world.set_hands(PayloadWorld(1).level_palms())
