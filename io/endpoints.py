"""The loopback endpoints a ground station on the same machine finds with no configuration (no imports: the
command line names them in its help without loading Zenoh)."""

from __future__ import annotations

RENDEZVOUS_PORT = 7457
RENDEZVOUS = f"tcp/127.0.0.1:{RENDEZVOUS_PORT}"
"""Where ``serve``/``watch`` host the default rendezvous (a Zenoh router on loopback) and ``plan`` finds it."""
ROUTER = "tcp/127.0.0.1:7447"
"""A local ``zenohd`` (its default port), used when it runs."""
