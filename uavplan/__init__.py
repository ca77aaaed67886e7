"""uavplan: multi-objective mission planning for electric quadrotors (decomposition PSO + SVR trajectories)."""

__version__ = "0.1.0"
