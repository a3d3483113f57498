"""Robot presets: the Khepera (papers 000 and 002) and the e-puck (paper 001).

Khepera I (Mondada, Franzi & Ienne 1993; K-Team user manual):

* body diameter 55 mm (radius 27.5 mm), wheel base 53 mm;
* maximum speed 0.08 m/s: the speed unit of the Khepera is 8 mm/s (one encoder pulse per
  10 ms) and evolutionary-robotics controllers (Floreano & Mondada; Nolfi & Floreano
  2000) drive each wheel in -10..10 units; the hardware can go faster (~1 m/s);
* 8 IR proximity sensors, 6 front and 2 rear; position angles on the body
  (+68, +43, +13, -13, -43, -68, -158, +158) deg and direction angles
  (+90, +45, +10, -10, -45, -90, 180, 180) deg, sensor 0 on the left side, 5 on the
  right, 6 rear-right, 7 rear-left (as in the KiKS Khepera simulator); ~5 cm range;
* ambient light is measured by the same 8 sensors in passive mode;
* one floor-colour sensor under the body between the wheels (paper 002, fig. 1c);
* K213 linear vision turret: 64 photoreceptors over a 36 deg field (paper 002).

e-puck (Mondada et al. 2009; GCtronic specification):

* diameter 70 mm, wheel base 53 mm, maximum speed 0.129 m/s (1000 steps/s);
* 8 IR sensors at (-17, -49, -90, -149, +149, +90, +49, +17) deg on the body pointing
  (-18, -45, -90, -142, +142, +90, +45, +18) deg, ps0 front-right, clockwise (the
  geometry of the Enki simulator's e-puck); light measured by the same sensors;
* 3 ground sensors at the front, 30 mm ahead of the centre, 10 mm apart (left, centre,
  right);
* camera: modelled as a linear camera of 56 deg field of view.

Both robots run at the papers' 100 ms control period. Their ``range_angles`` are
Kheperax's three lasers (-45, 0, +45 deg), computed only with
``WorldConfig(rangefinder=True)``.

Maze robots (control period ``dt = 1``, one simulator step, speeds per step):

* ``kheperax_robot()``: Kheperax's (Grillotti & Templier; fastsim, Mouret & Doncieux
  2012) Khepera-like disk of radius 0.015 in a unit maze, wheel distance twice the
  radius, wheel displacement at most 0.025 per step (``action_scale``), 3 lasers at
  -45, 0, +45 deg from the centre (range 0.2 in ``sensor_params(range_max=...)``).
* ``maze_robot()``: Lehman & Stanley's (2011) hard-maze robot in their map units
  divided by 100 (1 unit = 1 cm): radius 8 units, 6 rangefinders at -90, -45, 0, 45,
  90 and 180 deg (range 100 units), at most 3 units per step *(reconstructed: their
  robot integrates forward and angular accelerations; here the outputs drive the two
  wheels directly)*.
"""

from __future__ import annotations

import numpy as np

from jaxevo.envs.world2d.params import Robot, _f32

KHEPERA_IR_POSITIONS_DEG = (68.0, 43.0, 13.0, -13.0, -43.0, -68.0, -158.0, 158.0)
KHEPERA_IR_DIRECTIONS_DEG = (90.0, 45.0, 10.0, -10.0, -45.0, -90.0, 180.0, 180.0)
EPUCK_IR_POSITIONS_DEG = (-17.4, -48.5, -90.0, -149.0, 149.0, 90.0, 48.5, 17.4)
EPUCK_IR_DIRECTIONS_DEG = (-18.0, -45.0, -90.0, -142.0, 142.0, 90.0, 45.0, 18.0)
KHEPERAX_LASERS_DEG = (-45.0, 0.0, 45.0)
MAZE_RANGEFINDERS_DEG = (-90.0, -45.0, 0.0, 45.0, 90.0, 180.0)


def _deg(values) -> np.ndarray:
    return np.deg2rad(np.asarray(values, np.float64))


def khepera(*, max_speed: float = 0.08, dt: float = 0.1) -> Robot:
    """The Khepera I: 55 mm, 8 IR (6 front, 2 rear) doubling as light sensors,
    one central floor sensor, a 36 deg linear camera."""
    return Robot(
        radius=_f32(0.0275),
        wheel_base=_f32(0.053),
        max_speed=_f32(max_speed),
        dt=_f32(dt),
        ir_positions=_f32(_deg(KHEPERA_IR_POSITIONS_DEG)),
        ir_directions=_f32(_deg(KHEPERA_IR_DIRECTIONS_DEG)),
        light_positions=_f32(_deg(KHEPERA_IR_POSITIONS_DEG)),
        light_directions=_f32(_deg(KHEPERA_IR_DIRECTIONS_DEG)),
        ground_offsets=_f32([[0.0, 0.0]]),
        camera_fov=_f32(np.deg2rad(36.0)),
        range_angles=_f32(_deg(KHEPERAX_LASERS_DEG)),
    )


def epuck(*, max_speed: float = 0.129, dt: float = 0.1) -> Robot:
    """The e-puck: 70 mm, 8 IR doubling as light sensors, 3 front ground sensors."""
    return Robot(
        radius=_f32(0.035),
        wheel_base=_f32(0.053),
        max_speed=_f32(max_speed),
        dt=_f32(dt),
        ir_positions=_f32(_deg(EPUCK_IR_POSITIONS_DEG)),
        ir_directions=_f32(_deg(EPUCK_IR_DIRECTIONS_DEG)),
        light_positions=_f32(_deg(EPUCK_IR_POSITIONS_DEG)),
        light_directions=_f32(_deg(EPUCK_IR_DIRECTIONS_DEG)),
        ground_offsets=_f32([[0.03, 0.01], [0.03, 0.0], [0.03, -0.01]]),
        camera_fov=_f32(np.deg2rad(56.0)),
        range_angles=_f32(_deg(KHEPERAX_LASERS_DEG)),
    )


def _maze_robot(radius, wheel_base, max_speed, range_deg, dt) -> Robot:
    return khepera(max_speed=max_speed, dt=dt).replace(
        radius=_f32(radius),
        wheel_base=_f32(wheel_base),
        range_angles=_f32(_deg(range_deg)),
    )


def kheperax_robot(*, max_speed: float = 0.025, dt: float = 1.0) -> Robot:
    """Kheperax's disk robot: radius 0.015, wheel distance 0.03, 3 lasers."""
    return _maze_robot(0.015, 0.03, max_speed, KHEPERAX_LASERS_DEG, dt)


def maze_robot(*, max_speed: float = 0.03, dt: float = 1.0) -> Robot:
    """Lehman & Stanley's hard-maze robot (cm units): radius 0.08, 6 rangefinders."""
    return _maze_robot(0.08, 0.16, max_speed, MAZE_RANGEFINDERS_DEG, dt)


ROBOTS = {
    "khepera": khepera,
    "epuck": epuck,
    "kheperax": kheperax_robot,
    "maze": maze_robot,
}


def make_robot(name: str, **overrides) -> Robot:
    """A robot preset by name (``"khepera"``, ``"epuck"``, ``"kheperax"``, ``"maze"``)."""
    if name not in ROBOTS:
        raise ValueError(f"unknown robot {name!r}: choose one of {sorted(ROBOTS)}")
    return ROBOTS[name](**overrides)
