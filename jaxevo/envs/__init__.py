"""Environments: the JAX 2D differential-drive world (``world2d``) and MJX organisms.

``jaxevo.envs.world2d`` is pure JAX (imported here); ``jaxevo.envs.organism`` needs the
``bodies`` extra (MuJoCo / MJX) and is imported on demand. Environments know nothing of
nets, genomes or strategies: ``reset(key, params) -> state``,
``step(key, state, action, params) -> (state, obs, info)``.
"""

from jaxevo.envs import world2d

__all__ = ["world2d"]
