"""octocosim: co-simulating whole-arm grasping.

A snake-like planar arm explores an unknown, free-moving object by touch
alone (the Octograsp algorithm) and the object's perimeter is rebuilt from
the contacts by an inverse convex hull.  The arm and the object are FMUs
generated from CasADi models.

The public API is re-exported here in data-flow order: model files and
symbolic dynamics, object and contact, FMUs, co-simulation master,
controller, Octograsp sequence, inverse convex hull, evaluation, reports.
"""

from .errors import *  # noqa: F401,F403
from .model import *  # noqa: F401,F403
from .arm import *  # noqa: F401,F403
from .contact import *  # noqa: F401,F403
from .hull import *  # noqa: F401,F403
from .evaluate import *  # noqa: F401,F403

__version__ = "0.1.0"
