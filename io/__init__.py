"""uavplan.io: everything that leaves the planner (Zenoh, MAVLink, MCAP)."""
