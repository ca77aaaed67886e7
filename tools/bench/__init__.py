"""Benchmarks of uavplan against its peers (OMPL + minimum snap, pymoo) and the physical limit."""
