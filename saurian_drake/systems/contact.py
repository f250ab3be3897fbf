"""How a station's contact forces arise: what the controller needs to split
its measured `generalized_contact_forces` into the feet's.

Below both the station (which says it) and the controller (which uses it).
"""

import dataclasses


@dataclasses.dataclass(frozen=True)
class ContactSensing:
    """How a station's `generalized_contact_forces` arise, for the feet's split.

    Each foot is a sphere of `radius_m` whose centre is `center_m` above the
    foot frame along its +z axis (both 0: a point foot). `lagged`: the forces
    are those of the plant step that produced the measured state (a discrete
    plant), so they are split at the configuration one sample before.
    """

    radius_m: float = 0.0
    center_m: float = 0.0
    lagged: bool = False
