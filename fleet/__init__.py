"""uavplan.fleet: mission files, orchestration, the command-line interface, planner service and ledger."""
