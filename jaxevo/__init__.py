"""jaxevo: neuroevolution for evolutionary robotics as one compiled JAX program.

Layers, each importing only those above it (see README, "Architecture"):
``nets`` -> ``genome`` -> ``strategies`` -> ``envs`` -> ``tasks`` -> ``run`` -> ``cli``.
"""

__version__ = "0.1.0"
