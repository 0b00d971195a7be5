"""Benchmark: the grasp's disturbance test on model exchange, Dormand-Prince against Rosenbrock-W.

The case is the suite's: the 200 g square beside the straight 30-link arm at
(0.75, 0.075, 0), its grasp planned on the true shape, pushed onto the arm
(270 deg) until it slips.  The same test runs with ``grasp.integrator:
dopri5`` (the baseline, in the same run) and ``rosenbrock`` (the default);
the benchmark prints the wall time, the coupled ODE's right-hand sides and
the force held with each, and their ratios.  ``--quick`` pushes away from the
arm to 80 % of the prediction instead (the suite's test), a shorter trial.
The ramp is the scenario's (``grasp.ramp_time``).
"""

from __future__ import annotations

import math
from pathlib import Path

__all__ = ["run"]

_ROOT = Path(__file__).resolve().parents[2]
POSE = (0.75, 0.075, 0.0)


def run(quick: bool = False) -> int:
    """Time the square's disturbance test with each model-exchange solver; print both and their ratios.

    Parameters
    ----------
    quick : bool
        Push away from the arm to 80 % of the prediction (the suite's case) instead of onto it until
        it slips.

    Returns
    -------
    int
        0.
    """
    from ..files.scenario import load_scenario
    from ..run.grasp_run import _plan, base_motor_force, resolve_grasp_settings, trial_settings
    from ..run.grasp_trial import hold_test
    from ..run.scene import Scene

    direction, top = (math.pi / 2, 0.8) if quick else (3 * math.pi / 2, 1.5)
    rows = []
    for method in ("dopri5", "rosenbrock"):
        sc = load_scenario(_ROOT / "scenarios" / "cuboid_30link.yaml",
                           {"simulation.mode": "model-exchange", "simulation.me_method": method,
                            "object": str(_ROOT / "models" / "square_200g.yaml"), "object_pose": list(POSE)})
        scene = Scene(sc)
        settings = resolve_grasp_settings(scene)
        truth = scene.object_spec.polygon(POSE)
        plan = _plan(scene, "truth", truth, truth, float(scene.object_spec.contact.mu), settings, [direction])
        settings = trial_settings(scene, settings, plan)
        rate = base_motor_force(scene, truth) / settings.ramp_time
        h = hold_test(scene, plan.q_reference, POSE, direction, rate, top * plan.predicted[0], settings,
                      q_pre=plan.q_pre, preload=plan.preload, polygon=plan.polygon)
        rows.append((method, h))
        print(f"{method:<11} wall {h.wall_time:7.1f} s  simulated {h.sim_time:6.2f} s  right-hand sides "
              f"{h.rhs_evaluations:>8}  held {h.held:.3f} N ({h.reason})", flush=True)
    (_, a), (_, b) = rows
    print(f"rosenbrock / dopri5: wall {b.wall_time / a.wall_time:.2f}, right-hand sides "
          f"{b.rhs_evaluations / max(a.rhs_evaluations, 1):.2f}, held {b.held - a.held:+.3f} N")
    return 0
