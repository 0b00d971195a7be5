"""octocosim: co-simulating whole-arm grasping.

A snake-like planar arm explores an unknown, free-moving object by touch
alone (the Octograsp algorithm) and the object's perimeter is rebuilt from
the contacts by an inverse convex hull.  The arm and the object are FMUs
generated from CasADi models.

The public API is re-exported here in data-flow order: errors and the model
contract, scenario files, arm dynamics, object and contact, co-simulation
master (and the direct in-process reference), controller and its linear
models and experiments, the momentum observer, Octograsp sequence, inverse convex hull and its
test shapes, evaluation, running, figures and reports, the parameter
studies and sweeps.
"""

from .errors import *  # noqa: F401,F403
from .model import *  # noqa: F401,F403
from .scenario import *  # noqa: F401,F403
from .armfile import *  # noqa: F401,F403
from .arm import *  # noqa: F401,F403
from .codegen import *  # noqa: F401,F403
from .objectfile import *  # noqa: F401,F403
from .contact import *  # noqa: F401,F403
from .fmu import *  # noqa: F401,F403
from .master import *  # noqa: F401,F403
from .direct import *  # noqa: F401,F403
from .control import *  # noqa: F401,F403
from .linear import *  # noqa: F401,F403
from .experiments import *  # noqa: F401,F403
from .observer import *  # noqa: F401,F403
from .octograsp import *  # noqa: F401,F403
from .shapes import *  # noqa: F401,F403
from .hull import *  # noqa: F401,F403
from .evaluate import *  # noqa: F401,F403
from .runner import *  # noqa: F401,F403
from .figures import *  # noqa: F401,F403
from .report import *  # noqa: F401,F403
from .studies import *  # noqa: F401,F403
from .sweep import *  # noqa: F401,F403

__version__ = "0.1.0"
