"""The gait library of Sec. 5.1-5.2: Bézier virtual constraints, their
optimization with the zero dynamics as the behavioural constraint, the
q_d_aux(Θ, sl) surfaces, and the Poincaré analysis of the hybrid zero
dynamics (Sec. 4, Appendix A).

A walking controller needs only `load_library()` (no optimizer):

    lib = load_library()
    s = lib.surfaces.phase(theta, sl)
    q_d, dq_d, ddq_d = (lib.surfaces.evaluate(theta, sl, k) for k in range(3))
"""

from saurian_drake.gaits.bezier import VirtualConstraints
from saurian_drake.gaits.library import Gait, GaitLibrary, GaitSurfaces, load_library

__all__ = ["Gait", "GaitLibrary", "GaitSurfaces", "VirtualConstraints", "load_library"]
