"""``octocosim check {impedance,torque}``: the paper's controller experiments, checked.

Each check runs experiments of :mod:`octocosim.controller.torque_chirp` on the arm FMU,
prints a table (target, measured, linear model, error, tolerance), writes
``checks.csv`` with the same rows, CSV files of the records and PNG plots
into the output directory, and returns exit status 1 if any row fails its
tolerance.

impedance (default arm ``models/arm_1link.yaml``, one module of the paper's arm)
    Static tip stiffness from a probe staircase against the closed-loop
    model's (5 %), the admittance's DC gain against ``1 / K`` (1 %), and the
    natural frequency and damping ratio fitted to a tip-force step against
    ``sqrt(K / M)`` and ``B / (2 sqrt(K M))`` (5 %).  Plots
    ``force_displacement.png`` and ``step_response.png``.
torque (default arm ``models/arm_4link.yaml``, joint 1 blocked)
    Two chirps, the measured torque's gain against the discrete linear
    model's ``frequency_response`` (10 %) and the phase lag reported:

    * ``paper``: the paper's 1 N.m, normalised frequency 0 to 0.05 cycles per
      sample at 100 Hz (0 to 5 Hz);
    * ``control-rate``: 0 to 0.05 cycles per control sample (50 Hz at 1 ms),
      with the amplitude cut to what the motor can deliver there
      (:func:`~octocosim.controller.torque_chirp.deliverable_amplitude`; with the default
      torque PI, 1 N.m would need about 6.9 N.m of command against the
      1.5 N.m limit, so about 0.17 N.m is used).

    Plots ``bode.png`` and ``chirp.png``.

With a scenario, its arm, base pose, control step and ``controller`` section
are used; otherwise the default :class:`~octocosim.files.scenario.ControllerConfig`
and a 1 ms step.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..files.atomic import write_csv_atomic

__all__ = ["CheckRow", "check_impedance", "check_torque", "format_table", "check_cli"]

_MODELS = Path(__file__).resolve().parents[2] / "models"

#: Sample rate (Hz) to which the paper's "normalised frequency" of the ``paper`` chirp refers.
PAPER_SAMPLE_RATE = 100.0


@dataclass
class CheckRow:
    """One line of a check's table; ``tolerance`` None means reported, not checked.

    Parameters
    ----------
    name : str
        What is checked.
    target : float
        The value aimed at; the error is ``measured / target - 1`` (nan if `target` is 0).
    measured : float
        The value found on the FMU.
    model : float
        The linear model's value; nan if there is none.
    tolerance : float, optional
        Largest relative error that passes.
    unit : str
        Unit of `target`, `measured` and `model`.
    """

    name: str
    target: float
    measured: float
    model: float = float("nan")
    tolerance: float | None = None
    unit: str = ""

    @property
    def error(self) -> float:
        return self.measured / self.target - 1.0 if self.target else float("nan")

    @property
    def passed(self) -> bool:
        return self.tolerance is None or abs(self.error) <= self.tolerance


def format_table(rows: list[CheckRow]) -> str:
    """The rows as an aligned text table.

    Parameters
    ----------
    rows : list of CheckRow
        The table's lines, in order.

    Examples
    --------
    >>> print(format_table([CheckRow("k", 20.0, 20.2, 20.1, 0.05, "N/m"), CheckRow("lag", 0.0, 3.0)]))
    check  unit  target  measured  model  error %  tol %  result
    k      N/m       20      20.2   20.1     1.00   5.00  pass
    lag               0         3                         info
    """
    head = ["check", "unit", "target", "measured", "model", "error %", "tol %", "result"]
    body = [[r.name, r.unit, f"{r.target:.4g}", f"{r.measured:.4g}", "" if np.isnan(r.model) else f"{r.model:.4g}",
             "" if np.isnan(r.error) else f"{100 * r.error:.2f}", "" if r.tolerance is None else f"{100 * r.tolerance:.2f}",
             ("pass" if r.passed else "FAIL") if r.tolerance is not None else "info"] for r in rows]
    widths = [max(len(x[i]) for x in [head] + body) for i in range(len(head))]
    lines = []
    for row in [head] + body:
        cells = [c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths))]
        cells[-1] = row[-1]
        lines.append("  ".join(cells).rstrip())
    return "\n".join(lines)


def _write_rows(out: Path, rows: list[CheckRow]) -> None:
    write_csv_atomic(out / "checks.csv", ["check", "unit", "target", "measured", "model", "error", "tolerance", "passed"],
               [[r.name, r.unit, r.target, r.measured, r.model, r.error, r.tolerance, r.passed] for r in rows])


def _resolved(c, arm) -> tuple[float, str]:
    """The controller's tip stiffness and damping inertia, ``auto`` derived as a run derives them."""
    from .impedance import derived_tip_stiffness

    long_chain = arm.n > 6   # run.defaults.LONG_CHAIN
    k = derived_tip_stiffness(arm) if c.tip_stiffness == "auto" else float(c.tip_stiffness)
    inertia = ("free" if long_chain else "held") if c.damping_inertia == "auto" else c.damping_inertia
    return k, inertia


def check_impedance(arm, controller=None, out_dir=None, h: float = 0.001, stiffnesses=None, levels: int = 9,
                    span: float = 0.01, fmi_version: int = 2) -> list[CheckRow]:
    """Target-impedance checks (paper Figure 11) of `arm` under `controller` (a ControllerConfig).

    `stiffnesses` (N/m, default the controller's ``tip_stiffness``) are each
    probed; the step response uses the controller's own stiffness.  Files go
    to `out_dir` if given.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        The arm to check: the static stiffness is probed at its tip, the admittance and the step
        response are those of its last joint.
    controller : octocosim.files.scenario.ControllerConfig, optional
        Gains; default the schema's defaults.
    out_dir : path-like, optional
        Directory for ``checks.csv``, the CSV records and the plots; nothing is written if None.
    h : float
        Communication step of the FMU, s.
    stiffnesses : sequence of float, optional
        Tip stiffnesses to probe, N/m.
    levels : int
        Probe positions of each staircase (see
        :func:`~octocosim.controller.tip_stiffness.static_stiffness`).
    span : float
        Largest tip displacement of the probe, m.
    fmi_version : {2, 3}
        FMI version of the arm FMU.
    """
    import control

    from ..files.scenario import ControllerConfig
    from .impedance import impedance_gains
    from .linear_models import impedance_parameters, target_admittance
    from .tip_stiffness import fit_second_order, impedance_step, static_stiffness

    c = controller or ControllerConfig()
    k_tip, inertia = _resolved(c, arm)
    stiffnesses = [k_tip] if stiffnesses is None else list(stiffnesses)

    def gains_for(k):
        return impedance_gains(arm, k, c.damping_ratio, c.torque_kp, c.torque_ki, c.torque_kd, inertia)

    rows, curves = [], []
    for k in stiffnesses:
        r = static_stiffness(arm, gains_for(k), span=span, levels=levels, h=h, fmi_version=fmi_version)
        curves.append((k, r))
        rows.append(CheckRow(f"static tip stiffness ({k:g} N/m)", r.target, r.fitted, r.target, 0.05, "N/m"))
        rows.append(CheckRow(f"force hysteresis, rising - falling ({k:g} N/m)", 0.0, 2 * r.hysteresis, unit="N"))
    g = gains_for(k_tip)
    lever = float(np.sum(arm.spec.link_array("length")[-1:]))
    m, b, kt = impedance_parameters(g, arm.n - 1, lever)
    rows.append(CheckRow("admittance DC gain vs 1/K", 1.0 / kt, float(control.dcgain(target_admittance(m, b, kt))),
                         tolerance=0.01, unit="m/N"))
    s = impedance_step(arm, g, h=h, fmi_version=fmi_version)
    _, wn_m, z_m = fit_second_order(s.t, s.model_displacement)
    rows.append(CheckRow("natural frequency sqrt(K/M)", s.wn_target, s.wn, wn_m, 0.05, "rad/s"))
    rows.append(CheckRow("damping ratio B/(2 sqrt(KM))", s.zeta_target, s.zeta, z_m, 0.05, ""))
    if out_dir is not None:
        out = Path(out_dir)
        _write_rows(out, rows)
        write_csv_atomic(out / "force_displacement.csv", ["tip_stiffness_N_per_m", "displacement_m", "force_N", "rising",
                                                    "target_force_N"],
                   [[k, d, f, bool(up), r.target * d] for k, r in curves
                    for d, f, up in zip(r.displacement, r.force, r.rising)])
        write_csv_atomic(out / "step_response.csv", ["t_s", "displacement_m", "fit_m", "model_m"],
                   zip(s.t, s.displacement, _fit_curve(s), s.model_displacement))
        _plot_impedance(out, curves, s)
    return rows


def _fit_curve(s):
    from .tip_stiffness import second_order_step

    return second_order_step(s.t, s.gain, s.wn, s.zeta)


def _plot_impedance(out: Path, curves, s) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files.atomic import save_figure

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for k, r in curves:
        x = np.linspace(r.displacement.min(), r.displacement.max(), 2)
        line, = ax.plot(1e3 * x, r.target * x, "-", lw=1, label=f"target {r.target:.3g} N/m")
        ax.plot(1e3 * r.displacement, r.force, "o", color=line.get_color(), mfc="none",
                label=f"simulated, fit {r.fitted:.3g} N/m")
    ax.set(xlabel="tip displacement (mm)", ylabel="probe force (N)", title="Target impedance (Figure 11)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, out / "force_displacement.png")
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(s.t, 1e3 * s.displacement, label="FMU")
    ax.plot(s.t, 1e3 * s.model_displacement, "--", label="linear closed loop")
    ax.plot(s.t, 1e3 * _fit_curve(s), ":", label=f"fit: wn {s.wn:.3g} rad/s, zeta {s.zeta:.3g}")
    ax.set(xlabel="time (s)", ylabel="tip displacement (mm)",
           title=f"Force step (target wn {s.wn_target:.3g} rad/s, zeta {s.zeta_target:.3g})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, out / "step_response.png")


def check_torque(arm, controller=None, out_dir=None, h: float = 0.001, joint: int = 0, duration: float = 20.0,
                 wide_duration: float = 10.0, fmi_version: int = 2) -> list[CheckRow]:
    """Torque-chirp checks (paper Figure 10) of `joint` (0-based, blocked) of `arm`.

    Runs the ``paper`` and ``control-rate`` chirps of the module docstring.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
        The arm to check.
    controller : octocosim.files.scenario.ControllerConfig, optional
        Gains; default the schema's defaults.
    out_dir : path-like, optional
        Directory for ``checks.csv``, the chirp records, ``bode.csv`` and the plots; nothing is
        written if None.
    h : float
        Communication step of the FMU, s (the ``control-rate`` chirp's top frequency is ``0.05 / h`` Hz).
    joint : int
        The joint whose torque loop is checked, 0-based.
    duration : float
        Length of the ``paper`` chirp, s.
    wide_duration : float
        Length of the ``control-rate`` chirp, s.
    fmi_version : {2, 3}
        FMI version of the arm FMU.
    """
    from ..files.scenario import ControllerConfig
    from .impedance import impedance_gains
    from .torque_chirp import deliverable_amplitude, normalised_to_hz, torque_chirp

    c = controller or ControllerConfig()
    k_tip, inertia = _resolved(c, arm)
    g = impedance_gains(arm, k_tip, c.damping_ratio, c.torque_kp, c.torque_ki, c.torque_kd, inertia)
    f_wide = normalised_to_hz(0.05, 1.0 / h)
    sweeps = [("paper", 1.0, normalised_to_hz(0.05, PAPER_SAMPLE_RATE), duration),
              ("control-rate", min(1.0, deliverable_amplitude(arm, g, joint, f_wide, h)), f_wide, wide_duration)]
    rows, results = [], []
    for label, amp, f_top, dur in sweeps:
        r = torque_chirp(arm, g, joint, amp, f_top, dur, h=h, fmi_version=fmi_version)
        results.append((label, r))
        worst = int(np.argmax(np.abs(r.gain_error)))
        tag = f"{label}: {amp:.2g} N.m to {f_top:g} Hz"
        rows.append(CheckRow(f"{tag}, worst gain (at {r.freq[worst]:.3g} Hz)", abs(r.model[worst]),
                             abs(r.measured[worst]), abs(r.model[worst]), 0.10, ""))
        rows.append(CheckRow(f"{tag}, gain at top", abs(r.model[-1]), abs(r.measured[-1]), abs(r.model[-1]), 0.10, ""))
        rows.append(CheckRow(f"{tag}, phase lag at top", r.model_phase_lag_deg, r.phase_lag_deg,
                             r.model_phase_lag_deg, None, "deg"))
        rows.append(CheckRow(f"{tag}, peak command (model) vs limit", r.torque_limit, r.cmd_peak_model, float("nan"), None,
                             "N.m"))
    if out_dir is not None:
        out = Path(out_dir)
        _write_rows(out, rows)
        for label, r in results:
            write_csv_atomic(out / f"chirp_{label}.csv", ["t_s", "tau_des_Nm", "tau_meas_Nm", "tau_cmd_Nm"],
                       zip(r.t, r.tau_des, r.tau_meas, r.tau_cmd))
        write_csv_atomic(out / "bode.csv", ["sweep", "f_Hz", "gain_measured", "phase_measured_deg", "gain_model",
                                      "phase_model_deg"],
                   [[label, f, abs(m), np.degrees(np.angle(m)), abs(p), np.degrees(np.angle(p))]
                    for label, r in results for f, m, p in zip(r.freq, r.measured, r.model)])
        _plot_torque(out, results)
    return rows


def _plot_torque(out: Path, results) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..files.atomic import save_figure

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6, 5.5), sharex=True)
    for label, r in results:
        line, = a1.semilogx(r.freq, np.abs(r.measured), "o", ms=3, mfc="none", label=f"{label}: FMU")
        a1.semilogx(r.freq, np.abs(r.model), "-", color=line.get_color(), lw=1, label=f"{label}: linear model")
        a2.semilogx(r.freq, np.degrees(np.angle(r.measured)), "o", ms=3, mfc="none", color=line.get_color())
        a2.semilogx(r.freq, np.degrees(np.angle(r.model)), "-", lw=1, color=line.get_color())
    a1.set(ylabel="gain, measured / desired torque", title="Closed-loop torque control (Figure 10)")
    a2.set(xlabel="frequency (Hz)", ylabel="phase (deg)")
    for a in (a1, a2):
        a.grid(alpha=0.3, which="both")
    a1.legend(fontsize=7)
    save_figure(fig, out / "bode.png")
    fig, axes = plt.subplots(len(results), 1, figsize=(7, 2.6 * len(results)))
    for ax, (label, r) in zip(np.atleast_1d(axes), results):
        ax.plot(r.t, r.tau_des, lw=0.8, label="desired")
        ax.plot(r.t, r.tau_meas, lw=0.8, label="measured")
        ax.set(ylabel="torque (N.m)", title=f"{label}: chirp 0 to {r.f_top:g} Hz")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    np.atleast_1d(axes)[-1].set_xlabel("time (s)")
    save_figure(fig, out / "chirp.png")


def check_cli(args) -> int:
    """``octocosim check {impedance,torque} [SCENARIO] -o DIR``; 0 if every check passes, else 1.

    Parameters
    ----------
    args : argparse.Namespace
        ``name`` (``'impedance'`` or ``'torque'``), ``scenario`` (a scenario file, or None for the
        default arm, a 1 ms step and the default controller) and ``output`` (the directory).
    """
    from ..physics.arm import load_arm

    h, fmi, controller = 0.001, 2, None
    if args.scenario:
        from ..files.scenario import load_scenario

        sc = load_scenario(args.scenario)
        arm = load_arm(sc.resolve("arm"), base_pose=tuple(sc.base_pose))
        h, fmi, controller = sc.simulation.step, sc.simulation.fmi_version, sc.controller
    else:
        arm = load_arm(_MODELS / ("arm_1link.yaml" if args.name == "impedance" else "arm_4link.yaml"))
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    if args.name == "impedance":
        rows = check_impedance(arm, controller, out, h=h, fmi_version=fmi)
    else:
        rows = check_torque(arm, controller, out, h=h, fmi_version=fmi)
    print(f"octocosim check {args.name}: arm {arm.spec.name}, step {h:g} s")
    print(format_table(rows))
    failed = [r for r in rows if not r.passed]
    print(f"wrote checks.csv and plots to {out}")
    if failed:
        print(f"{len(failed)} check(s) outside tolerance")
    return 1 if failed else 0
