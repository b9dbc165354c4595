"""The bench's payload in MuJoCo: held by level palms, dropped when they part, sliding off past
the friction angle; trials are independent and step together."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from neme.bench import HandPoses, PayloadConfig, PayloadWorld, hands_to_box_m
from neme.errors import ConfigError

CENTRE = np.array([0.35, 0.0, 0.95])


def _world(n: int, hands: HandPoses, config: PayloadConfig | None = None) -> PayloadWorld:
    world = PayloadWorld(n, config)
    world.set_hands(hands)
    top = CENTRE + [0.0, 0.0, hands_to_box_m(world.config) + 0.002]
    world.place_box(np.tile(top, (n, 1)))
    return world


def _run(world: PayloadWorld, hands, seconds: float, dt: float = 0.1) -> list[np.ndarray]:
    held = []
    for k in range(int(round(seconds / dt))):
        world.step(hands(k * dt) if callable(hands) else hands, dt)
        held.append(world.held())
    return held


def test_a_box_on_level_closed_palms_stays_for_5_s():
    hands = HandPoses.level_palms(1, CENTRE, gap_m=0.02)
    world = _world(1, hands)
    start = world.box_position().copy()
    held = _run(world, hands, 5.0)
    assert all(h[0] for h in held[3:])  # held from the first steps to the end
    drift = np.linalg.norm(world.box_position() - start)
    assert drift < 0.01, f"the box crept {drift * 100:.1f} cm on still palms"


def test_palms_moved_apart_drop_the_box_within_1_s():
    config = PayloadConfig()
    hands = HandPoses.level_palms(1, CENTRE, gap_m=0.02)
    world = _world(1, hands)
    assert all(h[0] for h in _run(world, hands, 1.0)[3:])
    apart = HandPoses.level_palms(1, CENTRE, gap_m=2 * config.box_half_m[1] + 0.3)
    held = _run(world, apart, 1.0)
    assert not held[-1][0]
    assert world.box_position()[0, 2] < CENTRE[2] - config.fallen_m  # it fell, not hovering
    assert not world.touching().any()


@pytest.mark.parametrize(
    "tilt_deg, stays", [(10.0, True), (14.0, True), (20.0, False), (25.0, False)]
)
def test_palms_tilted_past_the_friction_angle_let_it_slide_off(tilt_deg, stays):
    # friction angle atan(0.3) = 16.7 deg, well before the box would tip over the palms' edges
    # (about 31 deg for 10 cm palms under a 15 cm box)
    config = PayloadConfig(friction=0.3)
    level = HandPoses.level_palms(1, CENTRE, gap_m=0.02)
    world = _world(1, level, config)
    _run(world, level, 0.5)
    ramp = lambda t: HandPoses.level_palms(
        1, CENTRE, gap_m=0.02, tilt_rad=np.radians(tilt_deg) * min(1.0, t / 2.0)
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
    hands = HandPoses.level_palms(n, CENTRE, gap_m=0.02)
    world = _world(n, hands)
    _run(world, hands, 0.5)
    apart = HandPoses.level_palms(n, CENTRE, gap_m=0.02)
    apart.palm_pos[1, 0, 1] += 0.4  # trial 1 only: the left palm leaves
    apart.palm_pos[1, 1, 1] -= 0.4
    apart.elbow[1, 0, 1] += 0.4
    apart.wrist[1, 0, 1] += 0.4
    apart.elbow[1, 1, 1] -= 0.4
    apart.wrist[1, 1, 1] -= 0.4
    held = _run(world, apart, 1.0)
    assert held[-1].tolist() == [True, False, True]
    np.testing.assert_allclose(world.box_position()[0], world.box_position()[2], atol=1e-9)


def test_bad_settings_are_refused_with_the_field_named():
    with pytest.raises(ConfigError, match="mass_kg"):
        PayloadConfig(mass_kg=0.0)
    with pytest.raises(ConfigError, match="weld_time_constant_s"):
        PayloadConfig(weld_time_constant_s=0.001, timestep_s=0.002)
    with pytest.raises(ConfigError, match="palm_pos must have shape"):
        HandPoses(
            np.zeros((2, 3)), np.zeros((2, 2, 3, 3)), np.zeros((2, 2, 3)), np.zeros((2, 2, 3))
        )
    world = PayloadWorld(2)
    with pytest.raises(ConfigError, match="for 1 trials, the world has 2"):
        world.set_hands(HandPoses.level_palms(1))
