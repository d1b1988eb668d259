"""feedload: minimum-energy attitude of flexible feed guides and the load on a gun's feed mechanism.

The physics contract is MODEL.md (shipped beside the project as ``../shared/MODEL.md``).
"""

__version__ = "0.1.0"
