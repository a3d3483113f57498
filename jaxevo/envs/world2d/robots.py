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

Both robots run at the papers' 100 ms control period.
"""

from __future__ import annotations

import numpy as np

from jaxevo.envs.world2d.params import Robot, _f32

KHEPERA_IR_POSITIONS_DEG = (68.0, 43.0, 13.0, -13.0, -43.0, -68.0, -158.0, 158.0)
KHEPERA_IR_DIRECTIONS_DEG = (90.0, 45.0, 10.0, -10.0, -45.0, -90.0, 180.0, 180.0)
EPUCK_IR_POSITIONS_DEG = (-17.4, -48.5, -90.0, -149.0, 149.0, 90.0, 48.5, 17.4)
EPUCK_IR_DIRECTIONS_DEG = (-18.0, -45.0, -90.0, -142.0, 142.0, 90.0, 45.0, 18.0)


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
    )


ROBOTS = {"khepera": khepera, "epuck": epuck}


def make_robot(name: str, **overrides) -> Robot:
    """A robot preset by name (``"khepera"`` or ``"epuck"``)."""
    if name not in ROBOTS:
        raise ValueError(f"unknown robot {name!r}: choose one of {sorted(ROBOTS)}")
    return ROBOTS[name](**overrides)
