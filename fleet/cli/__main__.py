"""``python -m uavplan.fleet.cli``: the same as ``uavplan-fleet``."""

from . import main

raise SystemExit(main())
