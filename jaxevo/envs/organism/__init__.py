"""MJX robot organisms: docked cube modules with one hinge each (paper 003, D3).

Papers/snn-cpg-organisms.txt, section 4.3. ``morphology`` describes the tree of modules,
``mjcf`` writes the MuJoCo model, ``env`` steps it under jit/vmap, ``fitness`` holds the
STRAIGHTON and DISTANCE terms, ``control`` runs one network per module (Izhikevich by
default) and evaluates an organism, ``online`` runs the paper's online evolution (one
organism never reset, its evaluations following each other).

Headless video: when no ``MUJOCO_GL`` is set, there is no display and an EGL library is
installed, importing this package sets ``MUJOCO_GL=egl`` (before MuJoCo is imported
here) so that ``jaxevo.plot.organism.render_video`` can render offscreen.
"""

import contextlib
import ctypes.util
import io
import os

if (
    "MUJOCO_GL" not in os.environ
    and not os.environ.get("DISPLAY")
    and ctypes.util.find_library("EGL")
):
    os.environ["MUJOCO_GL"] = "egl"

# MJX prints "Failed to import warp" to stdout when the optional MuJoCo Warp backend is
# absent; jaxevo never uses it, and the line would pollute every CLI output.
with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx  # noqa: F401

from jaxevo.envs.organism.control import (  # noqa: E402
    ModuleController,
    evaluate_organism,
    run_frames,
    set_docked,
)
from jaxevo.envs.organism.env import (  # noqa: E402
    ORGANISMS,
    OrganismEnv,
    OrganismObs,
    OrganismParams,
    OrganismState,
    make,
    preset_morphology,
)
from jaxevo.envs.organism.fitness import (  # noqa: E402
    FITNESS,
    distance,
    get_fitness,
    locomotion_fitness,
    straight_on,
)
from jaxevo.envs.organism.mjcf import BodyConfig, to_mjcf  # noqa: E402
from jaxevo.envs.organism.morphology import (  # noqa: E402
    AXES,
    FACES,
    Morphology,
    disrupted,
    quadruped,
    random_organism,
    random_tree,
    snake,
)
from jaxevo.envs.organism.online import online_evolution  # noqa: E402

__all__ = [
    "AXES",
    "FACES",
    "FITNESS",
    "ORGANISMS",
    "BodyConfig",
    "ModuleController",
    "Morphology",
    "OrganismEnv",
    "OrganismObs",
    "OrganismParams",
    "OrganismState",
    "disrupted",
    "distance",
    "evaluate_organism",
    "get_fitness",
    "locomotion_fitness",
    "make",
    "online_evolution",
    "preset_morphology",
    "quadruped",
    "random_organism",
    "random_tree",
    "run_frames",
    "set_docked",
    "snake",
    "straight_on",
    "to_mjcf",
]
