"""Contacts on an object and their planar friction cones (the conventions of :mod:`octocosim.grasp.wrench_quality`).

A :class:`Contact` is a point on the object's boundary touched by a link, with
the object's inward normal there and a Coulomb friction coefficient; its cone
is spanned by the edges ``n +- mu t`` (``t`` the counter-clockwise
perpendicular of ``n``), or by ``n`` alone without friction.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Contact", "contact_edges"]


@dataclass(frozen=True)
class Contact:
    """One contact: link index (1-based), world point, inward object normal, friction.

    Parameters
    ----------
    link : int
        The link touching the object, 1-based.
    point : array_like, shape (2,)
        The contact point on the object's boundary, world frame, m.
    normal : array_like, shape (2,)
        The object's inward normal there; any non-zero length (it is normalised).
    mu : float
        Coulomb friction coefficient (0: frictionless).

    Examples
    --------
    >>> c = Contact(3, (0.1, 0.0), (-1.0, 0.0), mu=0.3)
    >>> c.link, c.normal.tolist()
    (3, [-1.0, 0.0])
    """

    link: int
    point: np.ndarray
    normal: np.ndarray
    mu: float = 0.0

    def __post_init__(self):
        n = np.asarray(self.normal, float).reshape(2)
        norm = float(np.hypot(*n))
        if norm == 0:
            raise ValueError("contact normal must be non-zero")
        if self.mu < 0:
            raise ValueError(f"friction coefficient must be >= 0, got {self.mu}")
        object.__setattr__(self, "point", np.asarray(self.point, float).reshape(2))
        object.__setattr__(self, "normal", n / norm)



def contact_edges(contacts: Sequence[Contact]) -> tuple[np.ndarray, np.ndarray]:
    """Cone edges of all contacts: (2, ne) unit-normal-force edge forces and the contact of each.

    Parameters
    ----------
    contacts : sequence of Contact
        Two edges per contact with friction, one (the normal) without.

    Examples
    --------
    >>> e, owner = contact_edges([Contact(1, (0, 0), (0, 1), mu=0.5), Contact(2, (1, 0), (1, 0))])
    >>> e.T.tolist(), owner.tolist()
    ([[-0.5, 1.0], [0.5, 1.0], [1.0, 0.0]], [0, 0, 1])
    """
    cols, owner = [], []
    for i, c in enumerate(contacts):
        n = c.normal
        t = np.array([-n[1], n[0]])
        edges = [n] if c.mu == 0 else [n + c.mu * t, n - c.mu * t]
        cols += edges
        owner += [i] * len(edges)
    return (np.array(cols, float).T.reshape(2, -1) + 0.0), np.array(owner, int)
