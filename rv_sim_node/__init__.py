"""rv_sim_node: the virtual RV-reducer rig. Its physics (params, kinematics, dynamics) imports no rclpy."""

import os as _os

# The compiled kernel is cached (numba cache=True). Keep the cache in a user-writable place so that an installed,
# read-only package still gets a warm start; an explicit NUMBA_CACHE_DIR wins.
_os.environ.setdefault("NUMBA_CACHE_DIR", _os.path.join(_os.path.expanduser("~"), ".cache", "rv-rig", "numba"))

__version__ = "0.1.0"
