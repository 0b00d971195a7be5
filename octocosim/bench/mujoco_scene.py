"""MuJoCo baseline for ``octocosim bench run`` (issue 15): the same arm, controller and sweeps.

The arm of an arm file and a box of the object's size and mass on a table,
stepped from Python at the control period under octocosim's own control law
(:class:`octocosim.controller.impedance.JointImpedanceController`) and Octograsp sequence
(:class:`octocosim.grasp.sequence.OctograspSequence`): a cost per step to set beside
the FMU co-simulation's, measured in one process.  MuJoCo is a benchmark
extra (``pip install octocosim[bench]``), imported inside the functions.

Modelling choices, where MuJoCo's physics is not octocosim's:

* The arm's plane is horizontal: z hinges at the box's mid-height, gravity
  along -z, which puts no torque on a z hinge and holds the box on the table.
* Joint friction: ``damping`` = viscous (integrated implicitly) and
  ``frictionloss`` = coulomb.  MuJoCo's frictionloss is its own Coulomb
  model, a soft constraint with true stiction, where octocosim regularises
  ``coulomb * tanh(qd / coulomb_velocity)``.
* Joint limits are MuJoCo's soft limit constraints, not octocosim's
  one-sided penalty spring.  The motor is a first-order filter actuator
  (``filterexact``, the motor time constant) on the command clamped to
  ``+-torque_limit``, as in the arm FMU.
* The object is a 3-D rigid body on a free joint resting on a table plane:
  a box for a square or rectangle (its footprint), a cylinder for a
  circle, an extruded convex mesh per convex piece otherwise; rounding is
  dropped.  Its height is the file's ``height`` or :data:`DEFAULT_HEIGHT`.
  Table friction acts at MuJoCo's contact points (a box's four corners),
  not over the lamina as in the object FMU; contacts are MuJoCo's soft
  constraints with pyramidal friction cones (default ``solref``,
  ``solimp``), not Hunt-Crossley with regularised Coulomb friction.  The
  planar inertia about z is the object file's.
* Links touch the object only (contype/conaffinity), never each other or
  the table; geom priority makes link-object contacts use the object's
  contact mu and object-table contacts the table mu.
* Detection: the baseline counts MuJoCo's link-object contacts on the
  links the moving joint carries (an oracle) instead of running the
  reference model or momentum observer.
* The torque sensor reads the motor torque (the filter's state) less
  octocosim's friction law at MuJoCo's joint rate, as the arm FMU's sensor
  does (``run_mujoco(sensor=...)`` offers MuJoCo's own friction force).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["CASES", "DEFAULT_HEIGHT", "MujocoRun", "baseline_rows", "mujoco_scene_xml", "run", "run_case",
           "run_mujoco"]

#: Height of an object whose file gives none, m (the arm's plane lies at half of it).
DEFAULT_HEIGHT = 0.05

_ROOT = Path(__file__).resolve().parents[2]
#: Benchmark cases: link count -> scenario file (arm, object, object pose, controller, sequence).
CASES = {4: _ROOT / "scenarios" / "square_4link.yaml", 30: _ROOT / "scenarios" / "cuboid_30link.yaml"}


def _f(v) -> str:
    return repr(float(v))


def _quat_z(heading: float) -> str:
    return f"{_f(math.cos(heading / 2))} 0 0 {_f(math.sin(heading / 2))}"


def _object_geoms(spec, height: float) -> tuple[list[str], list[str], tuple[float, float]]:
    """Asset and geom elements of the object, and its (x, y) half extents."""
    kind = spec.shape.kind
    common = 'contype="2" conaffinity="1" condim="3"'
    hz = height / 2
    if spec.is_circle:
        r = spec.core_radius
        return [], [f'<geom name="object" type="cylinder" size="{_f(r)} {_f(hz)}" {common}/>'], (r, r)
    v = spec.vertices
    lo, hi = v.min(axis=0), v.max(axis=0)
    half = (hi - lo) / 2
    if kind in ("square", "rectangle"):
        c = (hi + lo) / 2
        geom = (f'<geom name="object" type="box" pos="{_f(c[0])} {_f(c[1])} 0" '
                f'size="{_f(half[0])} {_f(half[1])} {_f(hz)}" {common}/>')
        return [], [geom], (float(half[0]), float(half[1]))
    assets, geoms = [], []
    for k, piece in enumerate(spec.pieces):
        pts = " ".join(f"{_f(x)} {_f(y)} {_f(z)}" for x, y in piece for z in (-hz, hz))
        assets.append(f'<mesh name="object{k}" vertex="{pts}"/>')
        geoms.append(f'<geom name="object{k}" type="mesh" mesh="object{k}" {common}/>')
    return assets, geoms, (float(half[0]), float(half[1]))


def mujoco_scene_xml(arm_spec, object_spec, object_pose, base_pose=(0.0, 0.0, 0.0), *, dt: float = 1e-3,
                     height: float | None = None, integrator: str = "implicitfast") -> str:
    """MJCF of the planar arm and the object on a table (see the module docstring for the choices).

    Parameters
    ----------
    arm_spec : octocosim.files.arm_file.ArmSpec
        Links become bodies ``link1..n`` with hinges ``q1..qn`` about z, capsule geoms of the link
        radius and motors ``motor1..n``.
    object_spec : octocosim.files.object_file.ObjectSpec
        Mass, planar inertia, footprint, table mu and contact mu.
    object_pose, base_pose : (x, y, heading)
        Initial object centroid pose and arm base pose, world frame, m and rad.
    dt : float
        MuJoCo's time step, s.
    height : float, optional
        Object height, m; default the file's ``height`` or :data:`DEFAULT_HEIGHT`.
    integrator : str
        MuJoCo's integrator.

    Returns
    -------
    str
        The MJCF document; the arm's dofs come first (``qpos[:n]``), then the object's free joint.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> from octocosim.files.object_file import ObjectSpec
    >>> obj = ObjectSpec.from_dict({"name": "sq", "mass": 0.2, "shape": {"kind": "square", "side": 0.1}})
    >>> xml = mujoco_scene_xml(example_arm(2).spec, obj, (0.2, 0.1, 0.0))
    >>> xml.count("<joint "), xml.count("<general ")
    (2, 2)
    """
    if height is None:
        height = getattr(object_spec.shape, "height", None) or DEFAULT_HEIGHT
    z0 = height / 2
    g = object_spec.table.gravity
    bx, by, bh = (float(v) for v in base_pose)
    ox, oy, oh = (float(v) for v in object_pose)
    mu_c = object_spec.contact.mu
    lines = []
    for i, lk in enumerate(arm_spec.links, start=1):
        pos = f"{_f(bx)} {_f(by)} {_f(z0)}" if i == 1 else f"{_f(arm_spec.links[i - 2].length)} 0 0"
        quat = f' quat="{_quat_z(bh)}"' if i == 1 else ""
        # Only the z inertia acts on a z hinge; equal x and y values keep the tensor physical.
        inertia = _f(lk.inertia)
        lines += [f'<body name="link{i}" pos="{pos}"{quat}>',
                  (f'<joint name="q{i}" type="hinge" axis="0 0 1" damping="{_f(lk.viscous)}" '
                   f'armature="{_f(lk.armature)}" frictionloss="{_f(lk.coulomb)}" limited="true" '
                   f'range="{_f(lk.q_min)} {_f(lk.q_max)}"/>'),
                  (f'<inertial pos="{_f(lk.com)} 0 0" mass="{_f(lk.mass)}" '
                   f'diaginertia="{inertia} {inertia} {inertia}"/>'),
                  (f'<geom name="link{i}" type="capsule" fromto="0 0 0 {_f(lk.length)} 0 0" size="{_f(lk.radius)}" '
                   f'contype="1" conaffinity="0" condim="3" priority="1" friction="{_f(mu_c)} 0.005 0.0001"/>')]
    lines += ["</body>"] * arm_spec.n
    assets, geoms, (hx, hy) = _object_geoms(object_spec, height)
    m = object_spec.mass
    ixx, iyy = m * (4 * hy * hy + height ** 2) / 12, m * (4 * hx * hx + height ** 2) / 12
    motors = [f'<general name="motor{i}" joint="q{i}" dyntype="filterexact" dynprm="{_f(lk.motor_time_constant)}" '
              f'gainprm="1" ctrllimited="true" ctrlrange="{_f(-lk.torque_limit)} {_f(lk.torque_limit)}"/>'
              for i, lk in enumerate(arm_spec.links, start=1)]
    return "\n".join([
        f'<mujoco model="{arm_spec.name}_{object_spec.name}">', '<compiler angle="radian" inertiafromgeom="false"/>',
        f'<option timestep="{_f(dt)}" gravity="0 0 {_f(-g)}" integrator="{integrator}" cone="pyramidal"/>',
        "<asset>", *assets, "</asset>", "<worldbody>",
        (f'<geom name="table" type="plane" size="0 0 1" contype="0" conaffinity="2" condim="3" priority="1" '
         f'friction="{_f(object_spec.table.mu)} 0.005 0.0001"/>'), *lines,
        f'<body name="object" pos="{_f(ox)} {_f(oy)} {_f(z0)}" quat="{_quat_z(oh)}">', '<freejoint name="object"/>',
        f'<inertial pos="0 0 0" mass="{_f(m)}" diaginertia="{_f(ixx)} {_f(iyy)} {_f(object_spec.inertia)}"/>',
        *geoms, "</body>", "</worldbody>", "<actuator>", *motors, "</actuator>", "</mujoco>"])


@dataclass
class MujocoRun:
    """What :func:`run_mujoco` measured; times in seconds, poses (x, y, heading).

    Parameters
    ----------
    n : int
        Number of links.
    steps : int
        Control periods stepped.
    sim_time, wall_time : float
        Simulated and wall-clock time, s.
    split : dict
        Wall time by part, s: ``'mujoco'`` (``mj_step``), ``'controller'``, ``'sequence'``,
        ``'detector'`` (the contact scan) and ``'python'`` (the rest).
    box_start, box_end : ndarray, shape (3,)
        The object's pose at the start and at the end, m and rad.
    contact_steps : int
        Steps with at least one link-object contact.
    first_contact : float
        Simulated time of the first link-object contact, s; nan if none.
    detections : int
        Contacts the Octograsp sequence detected.
    peak_torque_ratio : float
        Largest ``|motor torque| / torque_limit`` over the recorded rows; nan if none were recorded.
    mujoco_version : str
        ``mujoco.__version__``.
    extra : dict
        Further results (see :func:`run_mujoco`).
    """

    n: int
    steps: int
    sim_time: float
    wall_time: float
    split: dict  # seconds: 'mujoco' (mj_step), 'controller', 'sequence', 'detector' (contact scan), 'python'
    box_start: np.ndarray
    box_end: np.ndarray
    contact_steps: int  # steps with at least one link-object contact
    first_contact: float  # simulated time of the first link-object contact, nan if none
    detections: int
    peak_torque_ratio: float  # largest |motor torque| / torque_limit over the recorded rows (nan if none)
    mujoco_version: str = ""
    extra: dict = field(default_factory=dict)

    us_per_step = property(lambda self: 1e6 * self.wall_time / max(self.steps, 1))
    real_time_factor = property(lambda self: self.sim_time / self.wall_time if self.wall_time > 0 else float("inf"))

    def split_us(self) -> dict:
        """The per-step split in microseconds."""
        return {k: 1e6 * v / max(self.steps, 1) for k, v in self.split.items()}

    @property
    def box_displacement(self) -> float:
        """Distance the object's centroid moved, m."""
        return float(np.hypot(*(self.box_end[:2] - self.box_start[:2])))


def _box_pose(qpos: np.ndarray, n: int) -> np.ndarray:
    x, y, _, w, _, _, z = qpos[n:n + 7]
    return np.array([x, y, 2.0 * math.atan2(z, w)])


def run_mujoco(arm, object_spec, object_pose, seconds: float, dt: float = 1e-3, *, controller=None,
               sequence=None, q0=None, stop_on_contact: bool = True, record_every: int = 0,
               substeps: int = 1, integrator: str = "implicitfast", sensor: str = "model") -> MujocoRun:
    """Step the MuJoCo scene for `seconds` under octocosim's controller and Octograsp sequence.

    Every period: read ``qpos``, ``qvel`` and the torque sensor, find the link-object contacts,
    step the sequence (straighten, then each joint sweeps from the base out until a contact on the
    links it carries; then unwind and the next attempt, at one base position), run the control
    law, set ``ctrl`` and call ``mj_step`` once.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        Its spec and base pose build the scene; the controller uses its dynamics.
    object_spec : octocosim.files.object_file.ObjectSpec
    object_pose : (x, y, heading)
    seconds : float
        Simulated time, s (the arm holds its last references if the sequence ends sooner).
    dt : float
        Control period and MuJoCo step, s.
    controller, sequence : octocosim.files.scenario.ControllerConfig, SequenceConfig, optional
        Gains; speeds, ramps and attempts (one base position is run).  Default: the schema defaults.
    q0 : array, optional
        Initial joint angles (default straight).
    stop_on_contact : bool
        False: sweeps ignore contacts and run to their limits, pushing the object.
    record_every : int
        If positive, every this many steps a row ``[t, q (n), q_ref (n), motor torque (n), box pose (3)]``
        goes into ``extra['trace']`` (an array; timed as Python).
    substeps, integrator : int, str
        MuJoCo steps per control period (the benchmark: 1) and MuJoCo's integrator.
    sensor : {'model', 'solver'}
        The torque sensor the controller reads: the motor torque less octocosim's friction law
        (``viscous qd + coulomb tanh(qd / coulomb_velocity)``) at MuJoCo's joint rate (default), or
        less MuJoCo's damping and the frictionloss force its solver applied in the step before (the
        true link-side torque, one step late: with one 1 ms step per period the torque loop then
        goes unstable on the 30-link arm once its joints stick; two substeps are stable).

    Returns
    -------
    MujocoRun
        Its ``extra`` holds ``trace``, ``warnings`` (MuJoCo's warning count), ``phase_end``, ``nv``.
    """
    import mujoco

    from ..controller.impedance import JointImpedanceController, impedance_gains, joint_levers
    from ..controller.profiles import move_time
    from ..files.scenario import ControllerConfig, SequenceConfig
    from ..grasp.detection import ContactDetector
    from ..grasp.sequence import OctograspSequence
    from ..physics.arm import arm_parameter

    c = controller or ControllerConfig()
    s = (sequence or SequenceConfig()).model_copy(update={"positions": 1})
    n = arm.n
    xml = mujoco_scene_xml(arm.spec, object_spec, object_pose, arm.base_pose, dt=dt / substeps, integrator=integrator)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    data.qpos[:n] = q0 = np.zeros(n) if q0 is None else np.asarray(q0, float)
    mujoco.mj_forward(model, data)
    gains = impedance_gains(arm, c.tip_stiffness, c.damping_ratio, c.torque_kp, c.torque_ki, c.torque_kd,
                            c.damping_inertia)
    ctrl = JointImpedanceController(arm, gains, dt, feed_forward=c.feed_forward)
    speed = np.full(n, s.joint_speed)
    if s.tip_speed != "none":
        speed = np.minimum(speed, s.tip_speed / joint_levers(arm))
    limits = arm_parameter(arm, "q_max") - 0.05
    if s.sweep_limit is not None:
        limits = np.minimum(limits, s.sweep_limit)
    detector = ContactDetector(np.full(n, 0.5 if stop_on_contact else np.inf), hold_steps=1)
    seq = OctograspSequence(n, s, detector, limits, lambda a, b: move_time(arm, a, b, s.torque_budget), speed)
    seq.start_position(0.0, q0, 0)

    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(model.ngeom)]
    geom_link = [int(name[4:]) - 1 if name.startswith("link") else -1 for name in names]
    geom_obj = [name.startswith("object") for name in names]
    visc, coul, cv = arm_parameter(arm, "viscous"), arm_parameter(arm, "coulomb"), arm.spec.coulomb_velocity
    limit = arm_parameter(arm, "torque_limit")
    friction_dof = int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)
    qpos, qvel, act, dctrl = data.qpos, data.qvel, data.act, data.ctrl
    if sensor not in ("model", "solver"):
        raise ValueError(f"sensor={sensor!r}: expected 'model' or 'solver'")

    def sensed(qd):
        if sensor == "model":  # octocosim's sensor law on MuJoCo's state
            return act[:n] - visc * qd - coul * np.tanh(qd / cv)
        # The frictionloss force the solver applied in the step before (its efc rows have type FRICTION_DOF).
        nf, fl = data.nefc, np.zeros(n)
        types, ids = data.efc_type[:nf], data.efc_id[:nf]
        mask = (types == friction_dof) & (ids < n)
        fl[ids[mask]] = data.efc_force[:nf][mask]
        return act[:n] - visc * qd + fl

    box_start, steps, trace, counts = _box_pose(qpos, n), round(seconds / dt), [], np.zeros(n)
    torque_peak = 0.0
    t_mj = t_ctrl = t_seq = t_det = 0.0
    contact_steps, first_contact, last_reach = 0, float("nan"), -1
    step, clock = mujoco.mj_step, time.perf_counter
    t_start = clock()
    for k in range(steps):
        t = k * dt
        q, qd = qpos[:n].copy(), qvel[:n].copy()
        tau = sensed(qd)
        t0 = clock()
        # Detector: a link-object contact on link k (0-based) reads 1 at joints 0..k, where > 0.5 is contact.
        reach = -1
        for g1, g2 in data.contact.geom.tolist() if data.ncon else ():
            if geom_obj[g1] or geom_obj[g2]:
                reach = max(reach, geom_link[g1], geom_link[g2])
        if reach >= 0:
            contact_steps += 1
            first_contact = t if math.isnan(first_contact) else first_contact
        if reach != last_reach:
            counts[:] = 0.0
            counts[:reach + 1] = 1.0
            last_reach = reach
        t1 = clock()
        q_ref, qd_ref, qdd_ref = seq.step(t, q, errors=counts)
        t2 = clock()
        dctrl[:] = ctrl(q, qd, tau, q_ref, qd_ref, qdd_ref)
        t3 = clock()
        step(model, data, substeps)
        t4 = clock()
        t_det, t_seq, t_ctrl, t_mj = t_det + t1 - t0, t_seq + t2 - t1, t_ctrl + t3 - t2, t_mj + t4 - t3
        if record_every and k % record_every == 0:
            trace.append(np.concatenate(([t], q, q_ref, act[:n], _box_pose(qpos, n))))
            torque_peak = max(torque_peak, float(np.max(np.abs(act[:n]) / limit)))
    wall = clock() - t_start
    split = {"mujoco": t_mj, "controller": t_ctrl, "sequence": t_seq, "detector": t_det,
             "python": max(wall - t_mj - t_ctrl - t_seq - t_det, 0.0)}
    trace = np.array(trace)  # columns: t, q (n), q_ref (n), actuator force (n), box pose (3)
    peak = torque_peak if len(trace) else float("nan")
    return MujocoRun(n, steps, steps * dt, wall, split, box_start, _box_pose(qpos, n), contact_steps, first_contact,
                     len(seq.detections), peak, mujoco.__version__,
                     {"phase_end": seq.phase, "nv": int(model.nv), "trace": trace,
                      "warnings": int(sum(w.number for w in data.warning))})


def run_case(n: int, seconds: float, dt: float = 1e-3, **options) -> MujocoRun:
    """One benchmark case of :data:`CASES`: its scenario's arm, object, pose, gains and sequence.

    The initial joint angles are the scenario's first (seeded) draw, as ``octocosim run`` makes;
    `options` go to :func:`run_mujoco` (e.g. ``object_pose``, ``q0``, ``record_every``).

    Parameters
    ----------
    n : int
        Number of links, a key of :data:`CASES` (4 or 30).
    seconds : float
        Simulated time, s.
    dt : float
        Control period and MuJoCo step, s.
    **options
        Keywords for :func:`run_mujoco`; ``object_pose`` replaces the scenario's.
    """
    from ..files.object_file import load_object
    from ..files.scenario import load_scenario
    from ..physics.arm import load_arm
    from ..run.defaults import resolve_defaults

    sc = load_scenario(CASES[n])
    arm = load_arm(sc.resolve("arm"), base_pose=tuple(sc.base_pose))
    sc, _ = resolve_defaults(sc, arm)
    obj = load_object(sc.resolve("object"))
    rng = np.random.default_rng(sc.sequence.seed)
    q0 = -sc.sequence.initial_amplitude * rng.random(arm.n)
    kw = {"controller": sc.controller, "sequence": sc.sequence, "q0": q0, **options}
    pose = kw.pop("object_pose", tuple(sc.object_pose))
    return run_mujoco(arm, obj, pose, seconds, dt, **kw)


#: Simulated seconds per case: (quick, full).  4 links touch the square at 3.2 s, 30 the cuboid at 23.6 s.
_SECONDS = {4: (5.0, 20.0), 30: (5.0, 40.0)}


def baseline_rows(quick: bool = False) -> list[dict]:
    """The MuJoCo figures for each case, as dicts (for ``octocosim/benchmarks/run.py`` to tabulate).

    Keys: ``links``, ``sim_s``, ``wall_s``, ``us_per_step``, ``rtf``, ``split_us`` (dict),
    ``box_moved_mm``, ``contact_steps``, ``detections``, ``mujoco``.  Each case is run once
    for 0.2 s first, so code generation and MuJoCo's first-call costs are not timed.

    Parameters
    ----------
    quick : bool
        Simulate 5 s per case instead of 20 s (4 links) and 40 s (30 links).
    """
    rows = []
    for n in CASES:
        run_case(n, 0.2)
        r = run_case(n, _SECONDS[n][0 if quick else 1])
        rows.append({"links": n, "sim_s": r.sim_time, "wall_s": r.wall_time, "us_per_step": r.us_per_step,
                     "rtf": r.real_time_factor, "split_us": r.split_us(), "box_moved_mm": 1e3 * r.box_displacement,
                     "contact_steps": r.contact_steps, "detections": r.detections, "mujoco": r.mujoco_version})
    return rows


def run(quick: bool = False) -> int:
    """Print the MuJoCo baseline table for 4 and 30 links; returns 0 (also when MuJoCo is missing).

    Parameters
    ----------
    quick : bool
        Shorter runs, as :func:`baseline_rows`.
    """
    try:
        import mujoco  # noqa: F401
    except ImportError:
        print("MuJoCo baseline skipped: mujoco is not installed (pip install 'octocosim[bench]')")
        return 0
    rows = baseline_rows(quick)
    print(f"MuJoCo {rows[0]['mujoco']} baseline: same arm, control law and Octograsp sweeps, box on a table, "
          "one mj_step per 1 ms period")
    keys = ("mujoco", "controller", "sequence", "detector", "python")
    print(f"{'links':>5} {'sim s':>6} {'wall s':>7} {'us/step':>8} {'RTF':>6} | us/step in: mj_step controller "
          f"sequence detector python | {'contact steps':>13} {'box moved mm':>12}")
    for r in rows:
        split = " ".join(f"{r['split_us'][k]:>{len(k) if k != 'mujoco' else 7}.1f}" for k in keys)
        print(f"{r['links']:>5} {r['sim_s']:>6.1f} {r['wall_s']:>7.2f} {r['us_per_step']:>8.1f} {r['rtf']:>6.1f} | "
              f"{'':>11}{split} | {r['contact_steps']:>13} {r['box_moved_mm']:>12.2f}", flush=True)
    return 0


if __name__ == "__main__":  # pragma: no cover
    import sys

    raise SystemExit(run(quick="--quick" in sys.argv))
