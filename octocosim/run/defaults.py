"""Defaults derived from the arm's own parameters, for every scenario field left at ``auto``.

A scenario that gives only the arm, the object and the two poses should run
well on any arm.  The fields below default to ``auto`` and are resolved here
from the arm (its link count ``n``, lengths, radii, masses and inertias),
before anything else reads them.  ``w_1`` is the natural frequency of the
straight arm's base joint under the controller's stiffness, ``r`` the
links' largest capsule radius.

======================================  ==============================================================
field                                   derived value
======================================  ==============================================================
``controller.tip_stiffness``            ``w_1 = 12 rad/s``
                                        (:func:`~octocosim.controller.impedance.derived_tip_stiffness`;
                                        the paper's two arms sit at 11-12.5 rad/s)
``controller.damping_inertia``          ``held`` up to 6 links, ``free`` beyond (long chains of light
                                        links are unstable at 1 ms with ``held``)
``detection.method``                    ``reference_model`` up to 6 links, ``momentum_observer`` beyond
                                        (a free-running copy of a long held chain drifts)
``sequence.tip_speed``                  ``r w_1 / 2`` up to 6 links: a sweep overshoots by about half a
                                        link radius in the base joint's time constant before it is
                                        stopped; ``r w_1 / 4`` beyond (each stop of a long chain kicks
                                        the free object, by the square of the contact speed, and a
                                        30-link attempt stops 25-30 times)
``sequence.ramp_time``                  ``3 / w_1``
``sequence.initial_amplitude``          ``min(0.3, 3 / n)`` rad: at most 3 rad of curl over the chain
``sequence.hold_preload``               1 up to 6 links, 0.3 beyond (the held springs of a long chain
                                        otherwise go on pushing the object)
``sequence.unwind``                     ``together`` up to 6 links, ``reverse`` beyond (a wrapped
                                        long arm straightening at once drags the object)
``hull.localise_from``                  ``all`` up to 6 links, ``swept`` beyond (a wrapped long chain
                                        holds earlier contacts on the joints nearer the base)
``simulation.max_time``                 300 s plus 10 s per joint sweep of the budget (positions x
                                        attempts x n), times ``(r w_1 / 2) / tip_speed`` where the
                                        pace is slower than that
======================================  ==============================================================

The resolved values are reported in the run's ``summary.json``
(``derived_defaults``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["LONG_CHAIN", "chain_defaults", "resolve_defaults"]

#: Arms with more links than this are "long chains" for the rules above.
LONG_CHAIN = 6


def chain_defaults(n: int) -> dict:
    """The sequence fields whose ``auto`` value follows from the link count alone.

    Parameters
    ----------
    n : int
        Number of links.

    Returns
    -------
    dict
        ``initial_amplitude``, ``hold_preload`` and ``unwind`` for an arm of `n` links.

    Examples
    --------
    >>> chain_defaults(4)
    {'initial_amplitude': 0.3, 'hold_preload': 1.0, 'unwind': 'together'}
    >>> chain_defaults(30)["unwind"]
    'reverse'
    """
    long_chain = n > LONG_CHAIN
    return {"initial_amplitude": round(min(0.3, 3.0 / n), 4),
            "hold_preload": 0.3 if long_chain else 1.0,
            "unwind": "reverse" if long_chain else "together"}



def resolve_defaults(scenario, arm) -> tuple:
    """The scenario with every ``auto`` field of the table above resolved, and what was derived.

    Parameters
    ----------
    scenario : octocosim.files.scenario.Scenario
        A validated scenario.
    arm : octocosim.physics.arm.Arm
        Its arm, loaded.

    Returns
    -------
    (Scenario, dict)
        The resolved scenario (the input itself if nothing was ``auto``) and the derived
        values by dotted field name.
    """
    from ..controller.impedance import derived_tip_stiffness, impedance_gains
    from ..physics.arm import arm_parameter

    sc = scenario
    n = arm.n
    long_chain = n > LONG_CHAIN
    out: dict = {}
    c, d, q, sim = sc.controller, sc.detection, sc.sequence, sc.simulation
    if c.tip_stiffness == "auto":
        out["controller.tip_stiffness"] = round(derived_tip_stiffness(arm), 4)
    if c.damping_inertia == "auto":
        out["controller.damping_inertia"] = "free" if long_chain else "held"
    if d.method == "auto":
        out["detection.method"] = "momentum_observer" if long_chain else "reference_model"
    k_tip = out.get("controller.tip_stiffness", c.tip_stiffness)
    r = float(np.max(arm_parameter(arm, "radius")))
    w1 = None
    if "auto" in (q.tip_speed, q.ramp_time, sim.max_time):
        gains = impedance_gains(arm, float(k_tip), damping_inertia=out.get("controller.damping_inertia",
                                                                          c.damping_inertia))
        w1 = float(np.sqrt(gains.stiffness[0] / arm.mass_matrix(np.zeros(n))[0, 0]))
        if q.tip_speed == "auto":
            share = 0.25 if long_chain else 0.5
            out["sequence.tip_speed"] = round(share * r * w1, 5)
        if q.ramp_time == "auto":
            out["sequence.ramp_time"] = round(3.0 / w1, 4)
    for name, value in chain_defaults(n).items():
        if getattr(q, name) == "auto":
            out[f"sequence.{name}"] = value
    if sc.hull.localise_from == "auto":
        out["hull.localise_from"] = "swept" if long_chain else "all"
    if sim.max_time == "auto":
        # 10 s a sweep at half a link radius per base-joint time constant; a slower pace, longer
        pace = out.get("sequence.tip_speed", q.tip_speed)
        slow = 1.0 if pace == "none" else max(1.0, 0.5 * r * w1 / float(pace))
        out["simulation.max_time"] = round(300.0 + 10.0 * slow * q.positions * q.attempts_per_position * n, 1)
    if not out:
        return sc, out
    return sc.with_changes(**out), out
