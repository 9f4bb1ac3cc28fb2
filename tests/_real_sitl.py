"""The real ArduCopter (ArduPilot's SITL build) as a test vehicle: :mod:`sitl_stubs.ardupilot_sitl`.

The launcher lives in the package so that scripts (``scripts/fly_sitl.py``) fly with it too; the
tests import it from here, as before.
"""

from sitl_stubs.ardupilot_sitl import (BUILD_HINT, DEFAULT_BINARY, INNER_PORT, RealCopter, binary,
                                       namespace_problem, real_copter)

__all__ = ["BUILD_HINT", "DEFAULT_BINARY", "INNER_PORT", "RealCopter", "binary", "namespace_problem", "real_copter"]
