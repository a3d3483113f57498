"""Plots and animations (matplotlib, Agg backend, imported lazily by each module).

``jaxevo.plot.world``: arenas, trajectories, sensor rays and rollout animations of the
2D world.
"""
