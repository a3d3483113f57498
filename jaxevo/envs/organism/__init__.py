"""MJX robot organisms: docked cube modules with one hinge each (paper 003, D3).

Papers/snn-cpg-organisms.txt, section 4.3. ``morphology`` describes the tree of modules,
``mjcf`` writes the MuJoCo model, ``env`` steps it under jit/vmap, ``fitness`` holds the
STRAIGHTON and DISTANCE terms, ``control`` runs one network per module (Izhikevich by
default) and evaluates an organism.
"""

from jaxevo.envs.organism.control import (
    ModuleController,
    evaluate_organism,
    run_frames,
)
from jaxevo.envs.organism.env import (
    ORGANISMS,
    OrganismEnv,
    OrganismObs,
    OrganismParams,
    OrganismState,
    make,
)
from jaxevo.envs.organism.fitness import FITNESS, distance, get_fitness, straight_on
from jaxevo.envs.organism.mjcf import BodyConfig, to_mjcf
from jaxevo.envs.organism.morphology import (
    AXES,
    FACES,
    Morphology,
    disrupted,
    quadruped,
    random_tree,
    snake,
)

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
    "make",
    "quadruped",
    "random_tree",
    "run_frames",
    "snake",
    "straight_on",
    "to_mjcf",
]
