"""The JAX 2D differential-drive world: Khepera and e-puck with their sensors.

Rebuilds, as pure vmappable JAX, the simulators papers 000-002 ran in C (Khepera
Simulator, EvoRobot*): walls, cylinders, lights and floor zones as padded masked arrays;
IR proximity (analytic rays or a Miglino et al. 1995-style lookup table), ambient
light, floor and linear-camera sensors with noise, rangefinders and bumpers (Kheperax,
Lehman & Stanley's mazes); exact differential-drive kinematics
with tunnelling-free collisions. See ``world`` for the reset / step contract,
``params`` for the pytrees, ``sensors`` and ``motion`` for the models, ``arenas`` for
the paper arenas, ``swarm`` for several robots per arena (``Swarm``: K robots
stepped together, seeing and bumping each other, LEDs and a short-range channel).

Example::

    world = World(WorldConfig(camera=True))
    params = make_params(ens3_arena(1), khepera())
    state = world.reset(key, params)
    state, obs, info = jax.jit(world.step)(key, state, jnp.array([1.0, 0.8]), params)
"""

from jaxevo.envs.world2d.arenas import (
    ARENAS,
    ENS3_LEVELS,
    box_walls,
    ens3_arena,
    foraging_arena,
    hard_maze_arena,
    kheperax_arena,
    lightswitch_arena,
    make_world_arena,
    maze_goal,
    medium_maze_arena,
    random_arena,
    rl_arena,
    trap_maze_arena,
)
from jaxevo.envs.world2d.params import (
    BLACK,
    GREY,
    WHITE,
    Arena,
    Obs,
    Robot,
    SensorParams,
    StepInfo,
    WorldConfig,
    WorldParams,
    WorldState,
    make_arena,
    pad_arena,
    stack_arenas,
)
from jaxevo.envs.world2d.robots import (
    ROBOTS,
    epuck,
    khepera,
    kheperax_robot,
    make_robot,
    maze_robot,
)
from jaxevo.envs.world2d.sensors import (
    ir_from_raw,
    ir_response,
    ir_to_raw,
    light_from_raw,
    light_to_raw,
    make_ir_table,
)
from jaxevo.envs.world2d.swarm import (
    Swarm,
    SwarmConfig,
    SwarmInfo,
    SwarmObs,
    SwarmParams,
    SwarmState,
    check_poses,
    swarm_params,
)
from jaxevo.envs.world2d.world import (
    World,
    advance,
    make_params,
    observe,
    reset,
    sensor_params,
    sensor_rays,
    step,
)

__all__ = [
    "ARENAS",
    "BLACK",
    "ENS3_LEVELS",
    "GREY",
    "ROBOTS",
    "WHITE",
    "Arena",
    "Obs",
    "Robot",
    "SensorParams",
    "StepInfo",
    "Swarm",
    "SwarmConfig",
    "SwarmInfo",
    "SwarmObs",
    "SwarmParams",
    "SwarmState",
    "World",
    "WorldConfig",
    "WorldParams",
    "WorldState",
    "advance",
    "box_walls",
    "check_poses",
    "ens3_arena",
    "epuck",
    "foraging_arena",
    "hard_maze_arena",
    "ir_from_raw",
    "ir_response",
    "ir_to_raw",
    "khepera",
    "kheperax_arena",
    "kheperax_robot",
    "light_from_raw",
    "light_to_raw",
    "lightswitch_arena",
    "make_arena",
    "make_ir_table",
    "make_params",
    "make_robot",
    "make_world_arena",
    "maze_goal",
    "maze_robot",
    "medium_maze_arena",
    "observe",
    "pad_arena",
    "random_arena",
    "reset",
    "rl_arena",
    "sensor_params",
    "sensor_rays",
    "stack_arenas",
    "trap_maze_arena",
    "step",
    "swarm_params",
]
