"""A scenario's arm and object, loaded, and the ways to simulate and control them.

:class:`Scene` reads the arm and object files a scenario names, builds their
ODE models and signal layouts, and makes the parts a run puts together: the
coupled simulation the scenario asks for (co-simulation FMUs, model-exchange
FMUs or the monolithic in-process model), the controller and the detection
method's signal, and the sequence's per-joint sweep speeds, limits and move
timing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..physics.arm import arm_parameter

__all__ = ["Scene"]


class Scene:
    """The loaded arm and object of a scenario.

    Parameters
    ----------
    scenario : octocosim.files.scenario.Scenario
        A validated scenario.

    Attributes
    ----------
    scenario : octocosim.files.scenario.Scenario
        The scenario with its ``auto`` fields resolved (:func:`~octocosim.run.defaults.resolve_defaults`).
    derived : dict
        The values derived for them, by dotted field name.
    arm : octocosim.physics.arm.Arm
        The arm, at the scenario's first base pose.
    object_spec : octocosim.files.object_file.ObjectSpec
        The object.
    arm_model, object_model : octocosim.physics.ode_model.OdeModel
        Their ODE models (the object's sized for the arm's links and radius).
    arm_layout, object_layout : ArmLayout, ObjectLayout
        Where each signal lies in their outputs.
    """

    def __init__(self, scenario):
        from ..physics.arm import load_arm
        from ..physics.object_model import load_object, object_model
        from ..physics.signals import ArmLayout, ObjectLayout
        from .defaults import resolve_defaults

        self.arm = load_arm(scenario.resolve("arm"), base_pose=tuple(scenario.base_pose))
        # every 'auto' field, derived from the arm (see run/defaults.py)
        self.scenario, self.derived = resolve_defaults(scenario, self.arm)
        sc = self.scenario
        self.object_spec = load_object(sc.resolve("object"))
        self.n = self.arm.n
        self.radius = arm_parameter(self.arm, "radius")
        self.arm_model = self.arm.ode_model()
        self.object_model = object_model(self.object_spec, self.n)
        self._object_params = dict(self.object_spec.parameter_items(self.n, link_radius=self.radius))
        self.arm_layout = ArmLayout.of(self.arm_model)
        self.object_layout = ObjectLayout.of(self.object_model)
        self.h = sc.simulation.step
        # the co-simulation FMUs take their embedded integrators' settings as start values
        self._cosim = sc.simulation.mode in ("gauss-seidel", "jacobi", "error-controlled")

    # -- start values -------------------------------------------------------------
    def arm_start(self, base_pose, q0) -> dict:
        """The arm's start values: its parameters, the base pose, angles `q0`, at rest.

        Parameters
        ----------
        base_pose : (x, y, heading)
            World pose of the base, m and rad.
        q0 : array_like, shape (n,)
            Initial joint angles, rad.
        """
        values = {v.name: v.start for v in self.arm_model.parameters}
        values.update({"base.x": base_pose[0], "base.y": base_pose[1], "base.heading": base_pose[2]})
        values.update({f"q[{i + 1}]": float(q) for i, q in enumerate(q0)})
        values.update({f"qd[{i + 1}]": 0.0 for i in range(self.n)})
        values.update({f"tau_motor[{i + 1}]": 0.0 for i in range(self.n)})
        if self._cosim:
            values.update(self.scenario.simulation.integrators.arm.start_values())
        return values

    def object_start(self, pose) -> dict:
        """The object's start values: its parameters, at `pose`, at rest.

        Parameters
        ----------
        pose : (x, y, heading)
            World pose of the object's centroid, m and rad.
        """
        x, y, th = pose
        values = dict(self._object_params)
        values.update({v.name: 0.0 for v in self.object_model.states})
        values.update({"x": x, "y": y, "heading": th})
        if self._cosim:
            values.update(self.scenario.simulation.integrators.object.start_values())
        return values

    # -- the coupled simulation -----------------------------------------------------
    def fmu_paths(self, kind: str) -> tuple[Path, Path]:
        """The arm's and the object's FMUs of `kind` ('cs' or 'me'), built or taken from the cache.

        Parameters
        ----------
        kind : {'cs', 'me'}
            Co-simulation or model exchange.
        """
        from ..fmu.packaging import build_fmu

        v = self.scenario.simulation.fmi_version
        return build_fmu(self.arm_model, v, kind), build_fmu(self.object_model, v, kind)

    def stiff_indices(self) -> list[int]:
        """Where the arm's and the object's declared stiff states lie in the model-exchange state vector.

        The arm's states come first, then the object's, in each model's own order.
        """
        arm = [v.name for v in self.arm_model.states]
        obj = [v.name for v in self.object_model.states]
        return ([arm.index(name) for name in self.arm_model.stiff_states]
                + [len(arm) + obj.index(name) for name in self.object_model.stiff_states])

    def simulation(self, base_pose, q0, object_pose):
        """The coupled simulation ``simulation.mode`` asks for, initialised at these poses.

        Parameters
        ----------
        base_pose : (x, y, heading)
            World pose of the arm's base, m and rad.
        q0 : array_like, shape (n,)
            Initial joint angles, rad.
        object_pose : (x, y, heading)
            World pose of the object, m and rad.
        """
        from ..cosim.coupling import CoSimulation, impulse_names
        from ..cosim.model_exchange import ModelExchangeSimulation
        from ..fmu.instance import FMUInstance

        s = self.scenario.simulation
        arm_start = self.arm_start(base_pose, q0)
        obj_start = self.object_start(object_pose)
        if s.mode == "direct":
            from ..cosim.monolithic import DirectSimulation

            return DirectSimulation(self.arm_model, self.object_model, arm_start, obj_start, self.h, substeps=8)
        kind = "me" if s.mode == "model-exchange" else "cs"
        arm_path, obj_path = self.fmu_paths(kind)
        arm = FMUInstance(arm_path, kind, arm_start, [v.name for v in self.arm_model.inputs],
                          [v.name for v in self.arm_model.outputs], instance_name="arm")
        try:
            obj = FMUInstance(obj_path, kind, obj_start, [v.name for v in self.object_model.inputs],
                              [v.name for v in self.object_model.outputs] + impulse_names(self.n),
                              instance_name="object")
        except BaseException:
            arm.free()
            raise
        if kind == "me":
            return ModelExchangeSimulation(arm, obj, self.h, self.n, rtol=s.me_rtol, compiled=s.loop == "compiled",
                                           method=s.me_method, stiff=self.stiff_indices())
        if s.mode == "error-controlled":
            from ..cosim.error_control import ErrorControlledCoSimulation

            low, high = s.coupling_steps
            return ErrorControlledCoSimulation(arm, obj, self.h, self.n, order=s.order, tolerance=s.coupling_tolerance,
                                               min_step=low, max_step=high)
        return CoSimulation(arm, obj, self.h, self.n, mode=s.mode, order=s.order)

    @staticmethod
    def free(sim) -> None:
        """Free a simulation's FMU instances, if it has any.

        Parameters
        ----------
        sim : CoSimulation, ModelExchangeSimulation or DirectSimulation
            A simulation made by :meth:`simulation`.
        """
        release = getattr(sim, "release", None)
        if release is not None:
            release()
        for inst in (getattr(sim, "arm", None), getattr(sim, "obj", None)):
            if inst is not None:
                inst.free()

    # -- controller, detector, sequence ------------------------------------------------
    def controller(self):
        """The arm's controller and the detection method's signal (same law and gains)."""
        from ..controller.impedance import JointImpedanceController, impedance_gains
        from ..grasp.detection import detector_signal

        c = self.scenario.controller
        gains = impedance_gains(self.arm, c.tip_stiffness, c.damping_ratio, c.torque_kp, c.torque_ki, c.torque_kd,
                                c.damping_inertia)
        d = self.scenario.detection
        signal = detector_signal(d.method, self.arm, gains, self.h, c.feed_forward, d.observer_gain,
                                 localise=self.gathers_evidence)
        return JointImpedanceController(self.arm, gains, self.h, feed_forward=c.feed_forward), signal

    def move_time(self, q_from, q_to) -> float:
        """Shortest straighten or unwind move within ``sequence.torque_budget``, s.

        Parameters
        ----------
        q_from, q_to : array_like, shape (n,)
            Start and end of the move, rad.
        """
        from ..controller.profiles import move_time

        return move_time(self.arm, q_from, q_to, self.scenario.sequence.torque_budget)

    def sweep_speeds(self) -> np.ndarray:
        """Each joint's sweep speed: ``joint_speed``, or less where the tip would pass ``tip_speed``."""
        from ..controller.impedance import joint_levers

        seq = self.scenario.sequence
        speed = np.full(self.n, seq.joint_speed)
        if seq.tip_speed != "none":
            speed = np.minimum(speed, seq.tip_speed / joint_levers(self.arm))
        return speed

    def sweep_limits(self) -> np.ndarray:
        """Each joint's sweep limit: 0.05 rad short of its upper limit, or ``sweep_limit``."""
        limit = arm_parameter(self.arm, "q_max") - 0.05
        if self.scenario.sequence.sweep_limit is not None:
            limit = np.minimum(limit, self.scenario.sequence.sweep_limit)
        return limit

    def sequence(self, detector, sweep_limits=None, **config_changes):
        """An Octograsp sequence for this arm, with `detector` and the scenario's sequence settings.

        Parameters
        ----------
        detector : octocosim.grasp.detection.ContactDetector
            The threshold test.
        sweep_limits : array_like, shape (n,), optional
            Each joint's sweep limit, rad; default :meth:`sweep_limits`.
        **config_changes
            Fields of the ``sequence`` section replaced for this sequence only.
        """
        from ..grasp.sequence import OctograspSequence

        cfg = self.scenario.sequence
        if config_changes:
            cfg = cfg.model_copy(update=config_changes)
        return OctograspSequence(self.n, cfg, detector, self.sweep_limits() if sweep_limits is None else sweep_limits,
                                 self.move_time, self.sweep_speeds())

    @property
    def gathers_evidence(self) -> bool:
        """Whether a run gathers touch evidence: for the evidence model, the planner or the motion estimate."""
        sc = self.scenario
        return sc.hull.method == "evidence" or sc.sequence.planner == "planned" or sc.hull.motion

    def hull_extent(self) -> float:
        """``hull.extent``, m: as given, or the links' largest capsule radius."""
        ext = self.scenario.hull.extent
        return float(np.max(self.radius)) if ext == "auto" else float(ext)

    def loaded_torque(self, gains, thresholds) -> np.ndarray:
        """The contact torque about each joint that the detector should see: its threshold in N.m.

        Parameters
        ----------
        gains : octocosim.controller.impedance.ImpedanceGains
            The controller's gains; a threshold in rad is turned into N.m by the joint stiffness.
        thresholds : ndarray, shape (n,)
            The detector's thresholds, in the detection method's unit.
        """
        return gains.stiffness * thresholds if self.scenario.detection.unit == "rad" else thresholds
