"""Scenario files: what to simulate, validated before anything runs.

A scenario names an arm and an object model file (paths relative to the
scenario file), places them, and sets the co-simulation, controller,
Octograsp sequence and inverse-convex-hull options.  Unknown keys are
rejected; every problem is reported at once, one line each, naming the
file, the field, the value and what is allowed.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Annotated, Literal, Optional, Union

from pydantic import (
    Field,
    NonNegativeFloat,
    NonNegativeInt,
    PositiveFloat,
    PositiveInt,
    PrivateAttr,
    ValidationInfo,
    confloat,
    field_validator,
    model_validator,
)

from ..errors import ScenarioError
from .grasp_config import GraspConfig
from .validation import StrictModel as _Strict
from .validation import load_yaml_model

__all__ = [
    "Scenario",
    "SequenceConfig",
    "ControllerConfig",
    "DetectionConfig",
    "HullConfig",
    "GraspConfig",
    "SimulationConfig",
    "load_scenario",
    "scenario_schema",
    "schema_cli",
]

#: Largest distance of a base or object position from the origin, m, and largest heading, rad.
POSITION_BOUND, HEADING_BOUND = 100.0, 100.0
_Coordinate = Annotated[float, Field(ge=-POSITION_BOUND, le=POSITION_BOUND)]
_Heading = Annotated[float, Field(ge=-HEADING_BOUND, le=HEADING_BOUND)]
Pose = tuple[_Coordinate, _Coordinate, _Heading]
_Offset = Annotated[float, Field(ge=-1.0, le=1.0)]
_TurnError = Annotated[float, Field(ge=-math.pi, le=math.pi)]


class IntegratorConfig(_Strict):
    """The embedded integrator of one co-simulation FMU (its ``solver.*`` parameters)."""

    method: Literal["dopri5", "rosenbrock"] = Field(
        "dopri5", description="explicit Dormand-Prince 5(4), or the linearly implicit Rosenbrock-W RA34PW2 on the "
                              "model's stiff states (the object's velocities under regularised friction)")
    rtol: PositiveFloat = Field(1e-6, ge=1e-14, lt=1e-2, description="relative tolerance")
    atol: PositiveFloat = Field(1e-8, ge=1e-14, lt=1e-2, description="absolute tolerance")

    def start_values(self) -> dict:
        """The FMU parameters these settings set."""
        return {"solver.method": 1.0 if self.method == "rosenbrock" else 0.0, "solver.rtol": self.rtol,
                "solver.atol": self.atol}


class IntegratorsConfig(_Strict):
    """The arm's and the object's embedded integrators (co-simulation modes)."""

    arm: IntegratorConfig = IntegratorConfig()
    object: IntegratorConfig = IntegratorConfig(method="rosenbrock")


class SimulationConfig(_Strict):
    """How the arm and object FMUs are coupled and stepped."""

    mode: Literal["gauss-seidel", "jacobi", "error-controlled", "model-exchange", "direct"] = Field(
        "gauss-seidel", description="coupling: co-simulation Gauss-Seidel or Jacobi at the fixed step, "
                                    "Gauss-Seidel refined inside the step where its coupling error exceeds "
                                    "coupling_tolerance ('error-controlled'), one ODE of ME FMUs, "
                                    "or 'direct' (no FMUs: the CasADi models integrated in-process)")
    order: tuple[Literal["arm", "object"], Literal["arm", "object"]] = Field(
        ("arm", "object"), description="Gauss-Seidel order of the two FMUs")
    fmi_version: Literal[2, 3] = Field(2, description="FMI version of the FMUs built")
    step: PositiveFloat = Field(0.001, ge=1e-4, le=0.01, description="communication and control step, s (0.1 to "
                                "10 ms: the controller and the sequence are sampled at it)")
    max_time: Union[Annotated[float, Field(gt=0.0, le=1e5)], Literal["auto"]] = Field(
        "auto", description="simulated time after which the run is stopped, s (auto: 300 s plus 10 s per joint "
                            "sweep of the budget, positions x attempts x links)")
    record_every: PositiveInt = Field(10, le=100000, description="trajectory.csv keeps every this many steps")
    me_rtol: PositiveFloat = Field(1e-6, ge=1e-12, lt=1e-2, description="model-exchange mode: solver relative "
                                                                     "tolerance")
    me_method: Literal["dopri5", "rosenbrock"] = Field(
        "dopri5", description="model-exchange mode: explicit Dormand-Prince 5(4), or Rosenbrock-W on the models' "
                              "stiff states (the joint rates and the object's velocities) for stiff contact")
    coupling_tolerance: PositiveFloat = Field(
        0.005, lt=1.0, description="error-controlled mode: largest estimated coupling error of a period in "
                                  "contact, relative to the impulse it exchanges (step doubling)")
    min_step: Optional[Annotated[float, Field(gt=0.0, le=0.01)]] = Field(
        None, description="error-controlled mode: smallest coupling step in contact, s (default step / 64); "
                          "step / min_step must be a power of two")
    max_step: Optional[Annotated[float, Field(gt=0.0, le=0.01)]] = Field(
        None, description="error-controlled mode: largest coupling step in contact, s (default step); "
                          "step / max_step must be a power of two")
    loop: Literal["compiled", "python"] = Field(
        "compiled", description="run the control periods between the sequence's events in C ('compiled', "
                                "co-simulation modes; bit for bit the same run) or all in Python")
    integrators: IntegratorsConfig = IntegratorsConfig()

    @model_validator(mode="after")
    def _order_distinct(self):
        if self.order[0] == self.order[1]:
            raise ValueError(f"order must name arm and object once each, got {list(self.order)}")
        for name in ("min_step", "max_step"):
            value = getattr(self, name)
            if value is not None:
                ratio = self.step / value
                if ratio < 1.0 - 1e-9 or abs(2.0 ** round(math.log2(ratio)) - ratio) > 1e-9 * ratio:
                    raise ValueError(f"{name} = {value} must be step / 2**k (step = {self.step})")
        low, high = self.coupling_steps
        if low > high:
            raise ValueError(f"min_step = {low} is above max_step = {high}")
        return self

    @property
    def coupling_steps(self) -> tuple[float, float]:
        """The error-controlled mode's smallest and largest coupling step in contact, s."""
        h = self.step
        low = h / 64 if self.min_step is None else h / 2.0 ** round(math.log2(h / self.min_step))
        high = h if self.max_step is None else h / 2.0 ** round(math.log2(h / self.max_step))
        return low, high


class DetectionConfig(_Strict):
    """Contact detection (paper Section 2.1).

    ``method: reference_model`` (the paper's) compares the measured angles
    with a free-running reference model of the controlled arm; errors and
    thresholds are in rad.  ``method: momentum_observer`` estimates the
    external joint torques from the measured state and the joint torque
    sensors (:mod:`octocosim.controller.momentum_observer`); errors and thresholds are in N.m.
    Either way a contact is declared when a moving joint's error exceeds
    ``threshold``.  With ``threshold: auto`` it is ``margin`` times the
    largest error seen in a free-motion calibration sweep, plus ``floor``.
    """

    method: Literal["reference_model", "momentum_observer", "auto"] = Field(
        "auto", description="what the errors compare: angles against a free model (rad) or estimated external "
                            "joint torques (N.m) (auto: the model reference up to 6 links, the observer beyond, "
                            "where a free-running copy of a long chain drifts)")
    threshold: Union[Literal["auto"], PositiveFloat] = Field("auto", description="rad or N.m (see method), or 'auto'")
    margin: float = Field(3.0, ge=1.0, le=1e6, description="multiple of the free-motion error (auto threshold)")
    floor: NonNegativeFloat = Field(0.0001, le=10.0, description="added to the auto threshold, rad or N.m (see method)")
    hold_steps: PositiveInt = Field(2, le=10000, description="consecutive steps over threshold before a contact counts")
    observer_gain: PositiveFloat = Field(100.0, le=1e5, description="momentum observer bandwidth, 1/s")
    calibration_time: PositiveFloat = Field(
        600.0, le=1e5, description="longest free-motion calibration (auto threshold), s of simulated time; joints "
                                   "whose sweep it does not reach keep the floor alone (summary: calibrated_joints)")

    @property
    def unit(self) -> str:
        """The errors' and thresholds' unit (once ``method`` is resolved)."""
        return "rad" if self.method == "reference_model" else "N.m"


class ControllerConfig(_Strict):
    """Feed-forward RNE, joint-based impedance and torque PID (paper Sections 2, 5)."""

    tip_stiffness: Union[Annotated[float, Field(gt=0.0, le=1e5)], Literal["auto"]] = Field(
        "auto", description="equivalent stiffness at the arm tip, N/m (auto: the base joint of the straight arm "
                            "at a natural frequency of 12 rad/s)")
    damping_ratio: PositiveFloat = Field(1.0, le=100.0, description="impedance damping ratio")
    torque_kp: NonNegativeFloat = Field(10.0, le=1e4, description="torque PID proportional gain, 1")
    torque_ki: NonNegativeFloat = Field(1000.0, le=1e7, description="torque PID integral gain, 1/s")
    torque_kd: NonNegativeFloat = Field(0.0, le=100.0, description="torque PID derivative gain, s")
    feed_forward: bool = Field(True, description="add the RNE computed torque of the reference")
    damping_inertia: Literal["held", "free", "auto"] = Field(
        "auto", description="inertia the damping is sized for: others held (diagonal of M) or free (1/(M^-1)_jj) "
                            "(auto: held up to 6 links, free beyond)")


class SequenceConfig(_Strict):
    """The Octograsp sequence: attempts, back amount, base positions (paper Section 2.1)."""

    positions: PositiveInt = Field(2, le=16, description="number of base positions")
    position_angle: float = Field(math.pi, ge=-10.0, le=10.0,
                                  description="rotation between base positions about the object estimate, rad")
    attempts_per_position: PositiveInt = Field(4, le=20)
    back_amount: NonNegativeFloat = Field(0.1, le=3.0, description="base-joint restriction per attempt, rad")
    joint_speed: PositiveFloat = Field(0.3, le=3.0, description="sweep speed of the moving joint, rad/s")
    tip_speed: Union[Annotated[float, Field(gt=0.0, le=10.0)], Literal["auto", "none"]] = Field(
        "auto", description="largest speed of the straight arm's tip in a sweep, m/s: slows the proximal joints, "
                            "whose sweeps swing the whole arm into the object ('none': joint_speed for every "
                            "joint; auto: half a link radius per base-joint time constant, r w_1 / 2)")
    ramp_time: Union[Annotated[float, Field(gt=0.0, le=100.0)], Literal["auto"]] = Field(
        "auto", description="time to reach joint_speed, s (auto: three base-joint time constants, 3 / w_1)")
    settle_time: NonNegativeFloat = Field(0.2, le=100.0, description="hold after each joint stops, s")
    approach_ratio: Optional[float] = Field(
        None, gt=0.0, le=1.0, description="after a contact stop and its settle, the joint sweeps again at this "
                                          "fraction of its sweep speed to touch the object gently (default: no "
                                          "second approach)")
    hold_preload: Union[confloat(ge=0.0, le=1.0), Literal["auto"]] = Field(
        "auto", description="after a contact stop and its settle, the held joints are re-referenced keeping "
                            "this fraction of their spring deflection: 1 keeps the references (the paper's stop), "
                            "0 holds them where they settled (auto: 1 up to 6 links; 0.3 beyond, where the "
                            "springs of a long held chain go on pushing the object)")
    unwind: Literal["together", "reverse", "auto"] = Field(
        "auto", description="after an attempt, all joints straighten at once ('together') or one at a "
                            "time from the tip back ('reverse', retracing the sweeps so a wrapped arm does "
                            "not drag the object) (auto: together up to 6 links, reverse beyond)")
    unwind_speed: Optional[PositiveFloat] = Field(None, le=3.0, description="peak speed of the unwind "
                                                                          "moves, rad/s (default joint_speed)")
    torque_budget: float = Field(0.5, gt=0.0, le=1.0,
                                 description="fraction of each motor's torque limit a straighten or unwind move "
                                             "may ask for (its duration is stretched to fit)")
    initial_amplitude: Union[confloat(ge=0.0, le=1.5), Literal["auto"]] = Field(
        "auto", description="random initial joint angles in [-a, 0], rad (auto: 0.3, at most 3 rad over the "
                            "whole chain: min(0.3, 3 / n))")
    sweep_limit: Optional[float] = Field(None, ge=-10.0, le=10.0,
                                         description="largest angle a joint sweeps to, rad (default: q_max)")
    base_clearance: NonNegativeFloat = Field(
        0.04, le=10.0, description="least gap between the straight arm at a new base position and the object's "
                                   "current model, m")
    base_position_error: tuple[_Offset, _Offset, _TurnError] = Field(
        (0.0, 0.0, 0.0), description="injected error of each repositioning (x m, y m, heading rad)")
    planner: Literal["fixed", "planned"] = Field(
        "planned", description="how each next base pose is chosen: the paper's rotation by position_angle about the "
                               "estimate ('fixed'), or from the current model, aiming the predicted contacts at its "
                               "least evidenced boundary ('planned'; needs the touch evidence)")
    converge: NonNegativeFloat = Field(
        0.01, le=1.0, description="planned: stop once a base position changes the model by less than this fraction "
                                  "of its area (0: use the whole budget)")
    replans: NonNegativeInt = Field(
        3, le=20, description="planned: base positions whose first attempt touches nothing are re-planned, not "
                              "counted against the budget, this many times at most")
    seed: int = Field(1, ge=0, le=2**63 - 1, description="random seed of the initial configurations")


class HullConfig(_Strict):
    """Inverse convex hull of the discretised arm configurations (paper Section 3).

    ``configurations: end`` models the object from each attempt's end
    configuration, the arm the paper's figures draw.  ``contacts`` adds the
    arm as it stood at every detected contact, where the detector stopped a
    joint: the links lie where they touched, before later sweeps pushed them
    off again (see :func:`octocosim.grasp.reconstruction.reconstruct`).
    """

    method: Literal["ich", "evidence"] = Field(
        "evidence", description="object model: the paper's inverse convex hull of the arm's configurations ('ich'), "
                           "or the shape through the localised contacts clear of the swept free space ('evidence')")
    extent: Union[Annotated[float, Field(ge=0.0, le=10.0)], Literal["auto"]] = Field(
        "auto", description="evidence model: how far beyond its contacts' hull the model may reach where no "
                            "contact half-plane or swept free space bounds it, m (auto: the largest link radius)")
    convex: bool = Field(True, description="evidence model: the object is convex (each contact's tangent line "
                                           "bounds it)")
    motion: bool = Field(False, description="estimate the object's pose at each attempt from the touch evidence "
                                            "alone and report it beside the true one (summary.json: motion)")
    torque_noise: Union[Annotated[float, Field(gt=0.0, le=100.0)], Literal["auto"]] = Field(
        "auto", description="evidence model: standard deviation of the external joint torque estimate, N.m "
                            "(auto: the momentum observer's free-motion error from the calibration, at least 1e-4)")
    localise_from: Literal["all", "swept", "auto"] = Field(
        "auto", description="evidence model: which joints' torques place a contact: 'all', or 'swept': where the "
                            "joints from the sweeping one on put it on another link they decide, and where they "
                            "feel nothing it must be on a moving link that predicts as little there (auto: swept "
                            "beyond 6 links, where held contacts load the joints nearer the base, all up to 6)")
    a_exp: Union[Annotated[float, Field(gt=0.0, le=10.0)], Literal["auto"]] = Field(
        0.05, description="distance inversion exponent")
    points_per_link: PositiveInt = Field(100, le=10000)
    configurations: Literal["end", "contacts"] = Field(
        "end", description="arm configurations the model is built from: each attempt's end configuration, "
                           "or those and the configuration at every detected contact")


class Scenario(_Strict):
    """A whole experiment.  Load with :func:`load_scenario`."""

    name: str = Field(..., min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = Field("", max_length=10000)
    arm: Path = Field(..., description="arm model file, relative to the scenario file")
    object: Path = Field(..., description="object model file, relative to the scenario file")
    base_pose: Pose = Field((0.0, 0.0, 0.0), description="first base position (x m, y m, heading rad)")
    object_pose: Pose = Field(..., description="object's initial pose (x m, y m, heading rad)")
    simulation: SimulationConfig = SimulationConfig()
    controller: ControllerConfig = ControllerConfig()
    detection: DetectionConfig = DetectionConfig()
    sequence: SequenceConfig = SequenceConfig()
    hull: HullConfig = HullConfig()
    grasp: GraspConfig = GraspConfig()
    _source: Optional[Path] = PrivateAttr(None)

    @field_validator("name")
    @classmethod
    def _not_a_directory_step(cls, v):
        if v in (".", ".."):
            raise ValueError("must be a name, not '.' or '..' (it names the results directory)")
        return v

    @model_validator(mode="after")
    def _files_exist(self, info: ValidationInfo):
        path = (info.context or {}).get("path")
        self._source = Path(path) if path else None
        base = self.base_dir
        for k in ("arm", "object"):
            if not (base / getattr(self, k)).is_file():
                raise ValueError(f"{k} file {str(getattr(self, k))!r} not found (paths are relative to {base})")
        return self

    @property
    def source(self) -> Optional[Path]:
        """The file this scenario was loaded from, if any."""
        return self._source

    @property
    def base_dir(self) -> Path:
        return self._source.parent if self._source else Path(".")

    def resolve(self, field: str) -> Path:
        """Absolute path of the ``arm`` or ``object`` file.

        Parameters
        ----------
        field : {'arm', 'object'}
            The field holding the path, relative to the scenario file's directory.
        """
        return (self.base_dir / getattr(self, field)).resolve()

    def with_changes(self, **overrides) -> "Scenario":
        """A re-validated copy with dotted-key `overrides` applied."""
        data = _merge(self.model_dump(mode="json"), _nest(overrides))
        return _validate(data, self._source)


def _nest(overrides: dict) -> dict:
    nested: dict = {}
    for key, value in overrides.items():
        node = nested
        parts = str(key).split(".")
        for k, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ScenarioError([f"overrides: {key}: {'.'.join(parts[:k + 1])} is also set to a value, "
                                     "so it cannot be a section"])
        if isinstance(node.get(parts[-1]), dict) and not isinstance(value, dict):
            raise ScenarioError([f"overrides: {key}: fields inside it are also set, so it cannot be a value"])
        node[parts[-1]] = value
    return nested


def _merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def _validate(data: dict, source: Optional[Path]) -> Scenario:
    import pydantic

    from .validation import format_validation_errors

    try:
        return Scenario.model_validate(data, context={"path": str(source) if source else None})
    except pydantic.ValidationError as e:
        raise ScenarioError(format_validation_errors(source or "<scenario>", e)) from None


def load_scenario(path, overrides: dict | None = None) -> Scenario:
    """Load and validate a scenario file.

    Parameters
    ----------
    path : path-like
        Scenario YAML file.
    overrides : dict, optional
        Fields replaced before validation; dotted keys reach into sections,
        e.g. ``{"sequence.attempts_per_position": 1}``.

    Raises
    ------
    ScenarioError
        Listing every problem, one line each.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "arm.yaml").write_text("x: 1"); _ = (d / "obj.yaml").write_text("x: 1")
    >>> _ = (d / "s.yaml").write_text("name: s\\narm: arm.yaml\\nobject: obj.yaml\\n"
    ...                               "object_pose: [0.2, 0.1, 0]\\nsequence: {back_amount: -1}\\n")
    >>> try:
    ...     load_scenario(d / "s.yaml")
    ... except ScenarioError as e:
    ...     print(str(e).split(": ", 1)[1])
    sequence.back_amount: got -1: Input should be greater than or equal to 0
    """
    scenario = load_yaml_model(path, Scenario, error=ScenarioError)
    if overrides:
        scenario = scenario.with_changes(**overrides)
    return scenario


def scenario_schema() -> dict:
    """JSON Schema of scenario files, for editors.

    Examples
    --------
    >>> s = scenario_schema()
    >>> s["additionalProperties"], "sequence" in s["properties"]
    (False, True)
    """
    schema = Scenario.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "octocosim scenario"
    return schema


def schema_cli(args) -> int:
    """``octocosim schema``: print or write the JSON Schema.

    Parameters
    ----------
    args : argparse.Namespace
        ``output``: the file to write, or None to print to standard output.
    """
    text = json.dumps(scenario_schema(), indent=2) + "\n"
    if args.output:
        from .atomic import atomic_write

        with atomic_write(args.output) as f:
            f.write(text)
        print(f"wrote {args.output}")
    else:
        sys.stdout.write(text)
    return 0
