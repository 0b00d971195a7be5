"""The co-simulation master: two co-simulation FMUs stepped at a fixed step, coupled by name.

Two coupled subsystems, the arm (inputs: motor commands and contact
forces; outputs: joint measurements and chain points) and the object
(inputs: chain points; outputs: contact forces), are connected wherever an
output of one has the name of an input of the other.  :class:`CoSimulation`
steps them at a fixed communication step, Gauss-Seidel in a declared order
or Jacobi, with the impulse coupling of the contact force.

Every coupled simulation (this one, :mod:`octocosim.cosim.model_exchange`
and :mod:`octocosim.cosim.monolithic`) presents the same small interface to
the run: ``step(tau_cmd)``, ``arm_outputs``, ``object_outputs``,
``reset_arm(...)``, ``t``.  Every FMI status is checked, and a non-finite
output stops the run with an :class:`~octocosim.errors.FMUError` naming the
FMU, the variable and the time.
"""

from __future__ import annotations

import numpy as np

from ..errors import FMUError
from ..fmu.instance import FMUInstance
from ..physics.signals import block

__all__ = ["CoupledPair", "CoSimulation", "connect_by_name", "impulse_names"]


def connect_by_name(outputs: list[str], inputs: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(out_idx, in_idx)`` of the outputs that feed inputs of the same name.

    Parameters
    ----------
    outputs : list of str
        Output names of one FMU.
    inputs : list of str
        Input names of the other; inputs without a namesake among `outputs` are left out.

    Examples
    --------
    >>> connect_by_name(["a", "b", "c"], ["c", "x", "a"])
    (array([2, 0]), array([0, 2]))
    """
    where = {name: i for i, name in enumerate(outputs)}
    pairs = [(where[name], j) for j, name in enumerate(inputs) if name in where]
    if not pairs:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    o, i = zip(*pairs)
    return np.array(o), np.array(i)


def _as_slice(index: np.ndarray):
    """A slice for consecutive indices (a view, cheaper than fancy indexing), else the indices."""
    if len(index) and np.all(np.diff(index) == 1):
        return slice(int(index[0]), int(index[-1]) + 1)
    return index


def _coupling(arm: FMUInstance, obj: FMUInstance):
    a_out, o_in = connect_by_name(arm.output_names, obj.input_names)
    o_out, a_in = connect_by_name(obj.output_names, arm.input_names)
    return a_out, o_in, o_out, a_in


def impulse_names(n_links: int) -> list[str]:
    """Names of the object model's impulse states, in the order :class:`CoSimulation` reads them.

    Parameters
    ----------
    n_links : int
        Number of arm links the object model serves.

    Examples
    --------
    >>> impulse_names(1)
    ['impulse[1].x', 'impulse[1].y', 'impulse_point[1].x', 'impulse_point[1].y', 'impulse_weight[1]']
    """
    force, moment, weight = _impulse_parts(range(1, n_links + 1))
    return force + moment + weight


def _impulse_parts(idx) -> tuple[list[str], list[str], list[str]]:
    return ([f"impulse[{i}].{a}" for i in idx for a in "xy"], [f"impulse_point[{i}].{a}" for i in idx for a in "xy"],
            [f"impulse_weight[{i}]" for i in idx])


class CoupledPair:
    """What both FMU couplings share: two instances, their name-matched connections, the outputs.

    Parameters
    ----------
    arm, obj : FMUInstance
        The arm's and the object's instances.
    h : float
        Communication step, s.
    n_cmd : int
        The arm's first `n_cmd` inputs are the motor commands; the rest are fed by name.
    """

    def __init__(self, arm: FMUInstance, obj: FMUInstance, h: float, n_cmd: int):
        self.arm, self.obj, self.h, self.n_cmd = arm, obj, float(h), n_cmd
        self._a_out, self._o_in, self._o_out, self._a_in = _coupling(arm, obj)
        self.t = 0.0

    @property
    def arm_outputs(self) -> np.ndarray:
        return self.arm.outputs

    @property
    def object_outputs(self) -> np.ndarray:
        return self.obj.outputs


class CoSimulation(CoupledPair):
    """Arm and object co-simulation FMUs stepped at a fixed communication step.

    Parameters
    ----------
    arm, obj : FMUInstance
        Co-simulation instances; the arm's first `n_cmd` inputs are the motor
        commands, the rest are fed from the object's outputs by name.
    h : float
        Communication step, s.
    n_cmd : int
        Number of motor commands, the arm's first inputs.
    mode : {'gauss-seidel', 'jacobi'}
    order : tuple of {'arm', 'object'}
        Gauss-Seidel order.
    coupling : {'impulse', 'sample'}
        How the contact force reaches the arm.  ``'sample'`` passes the force
        at the communication point.  ``'impulse'`` (default, needs the object's
        impulse states among `obj`'s outputs) passes the force averaged over
        the object's last step, and the force-weighted mean point: a contact
        stiffer than the communication step can resolve may start and end
        within one step, and sampling would then lose its momentum; the
        average hands the arm exactly the impulse the object received.
    """

    def __init__(self, arm: FMUInstance, obj: FMUInstance, h: float, n_cmd: int,
                 mode: str = "gauss-seidel", order=("arm", "object"), coupling: str = "impulse"):
        super().__init__(arm, obj, h, n_cmd)
        self.mode = mode
        self.order = tuple(order)
        self.coupling = coupling
        if coupling == "impulse":
            n = sum(1 for name in arm.input_names if name.startswith("f_contact[")) // 2
            names = impulse_names(n)
            missing = [m for m in names if m not in obj.output_names]
            if missing:
                raise FMUError(f"impulse coupling needs the object's {missing[0]} (and {len(missing) - 1} more)")
            self._imp = np.array([obj.output_names.index(m) for m in names])
            # where the force, the force-weighted point and the weight lie in the impulse vector
            self._parts = [block(names, part) for part in _impulse_parts(range(1, n + 1))]
            self._f_in = np.array([arm.input_names.index(f"f_contact[{i}].{a}") for i in range(1, n + 1)
                                   for a in "xy"])
            self._p_in = np.array([arm.input_names.index(f"p_contact[{i}].{a}") for i in range(1, n + 1)
                                   for a in "xy"])
            self._p_out = np.array([obj.output_names.index(f"p_contact[{i}].{a}") for i in range(1, n + 1)
                                    for a in "xy"])
            self._n = n
            self._imp, self._f_in, self._p_in, self._p_out = (_as_slice(i) for i in
                                                                (self._imp, self._f_in, self._p_in, self._p_out))
            self._last = obj.outputs[self._imp].copy()
        self._push_arm_to_object()
        self._push_object_to_arm()

    def _push_arm_to_object(self):
        self.obj.inputs[self._o_in] = self.arm.outputs[self._a_out]

    def _push_object_to_arm(self, averaged: bool = False, h: float | None = None):
        self.arm.inputs[self._a_in] = self.obj.outputs[self._o_out]
        if averaged and self.coupling == "impulse":
            n = self._n
            now = self.obj.outputs[self._imp]
            delta = now - self._last
            self._last[:] = now
            impulse, moment, weight = (delta[k] for k in self._parts)
            self.arm.inputs[self._f_in] = impulse * (1.0 / (self.h if h is None else h))
            touched = weight > 1e-12
            if touched.any():
                point = moment.reshape(n, 2) / np.maximum(weight, 1e-300)[:, None]
                inst = self.obj.outputs[self._p_out].reshape(n, 2)
                self.arm.inputs[self._p_in] = np.where(touched[:, None], point, inst).ravel()
            else:
                self.arm.inputs[self._p_in] = self.obj.outputs[self._p_out]

    def step(self, tau_cmd: np.ndarray) -> None:
        """Advance both FMUs by one communication step with motor command `tau_cmd`.

        Parameters
        ----------
        tau_cmd : array_like, shape (n_cmd,)
            Motor commands held over the step, N.m.
        """
        self.arm.inputs[: self.n_cmd] = tau_cmd
        self._advance(self.h)
        self.t += self.h

    def _advance(self, h: float) -> None:
        """One coupling step of length `h` in the declared scheme, the commands already in the arm's inputs."""
        arm, obj = self.arm, self.obj
        if self.mode == "jacobi":
            arm.write_inputs()
            obj.write_inputs()
            arm.do_step(h)
            obj.do_step(h)
            self._push_arm_to_object()
            self._push_object_to_arm(True, h)
        elif self.order[0] == "arm":
            arm.write_inputs()
            arm.do_step(h)
            self._push_arm_to_object()
            obj.write_inputs()
            obj.do_step(h)
            self._push_object_to_arm(True, h)
        else:
            obj.write_inputs()
            obj.do_step(h)
            self._push_object_to_arm(True, h)
            arm.write_inputs()
            arm.do_step(h)
            self._push_arm_to_object()

    def reset_arm(self, start_values: dict) -> None:
        """Re-initialise the arm (e.g. at a new base position) at the current time.

        Parameters
        ----------
        start_values : dict
            The arm FMU's start values by variable name (parameters and initial states, e.g.
            ``base.x`` or ``q[1]``); see :meth:`octocosim.fmu.instance.FMUInstance.reset`.
        """
        self.arm.reset(start_values, self.t)
        self._push_arm_to_object()
        self.obj.write_inputs()
