"""Reference objects and answers used across the tests, in one place.

Expected values here come from outside the code under test: the paper, closed-form
geometry, or independent libraries (Pinocchio, shapely).
"""

from __future__ import annotations
