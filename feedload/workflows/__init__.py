"""What a user runs: one direction (point), the sweep, a slew, the envelope a slew can reach, and parameter studies. Each takes a Config and returns typed results; files are written at the edges (feedload.io)."""

from feedload.solver.options import available_cores

__all__ = ["available_cores"]
