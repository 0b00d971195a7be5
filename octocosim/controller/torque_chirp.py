"""The torque-chirp check (paper Section 5, Figure 10), on the arm FMU, against its linear model.

The tested joint is **blocked**: held at its angle by its own joint-limit
stop with ``q_min = q_max``, made 100 times stiffer than the arm's (see
:class:`~octocosim.controller.rig.ArmRig`), so its torque sensor reads the
torque delivered against the obstacle.  A free link would be flung to its
limits by 1 N.m at low frequency.  Its desired torque is the chirp (the
impedance law bypassed, :class:`~octocosim.controller.rig.TorqueDrive`); the
other joints keep their impedance.  On the arm's own, compliant stop the
joint moves a little and the regularised Coulomb friction shows
(``stop_factor=1``).  Gain and phase against frequency come from
least-squares sinusoid fits over windows of a few chirp cycles
(:func:`chirp_response`) and are compared with
:mod:`octocosim.controller.linear_models`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .impedance import impedance_gains
from .rig import ArmRig, TorqueDrive

__all__ = ["chirp_signal", "chirp_response", "normalised_to_hz", "ChirpResult", "torque_chirp",
           "deliverable_amplitude"]


def normalised_to_hz(normalised: float, sample_rate: float) -> float:
    """Frequency in Hz of a normalised frequency in cycles per sample.

    Parameters
    ----------
    normalised : float
        Frequency, cycles per sample.
    sample_rate : float
        Samples per second, Hz.

    Examples
    --------
    >>> normalised_to_hz(0.05, 1000.0)
    50.0
    """
    return float(normalised) * float(sample_rate)


def chirp_signal(t, amplitude: float, f_top: float, duration: float):
    """Linear chirp ``A sin(phi(t))`` from 0 Hz to `f_top` over `duration`; returns (signal, phase, frequency).

    Parameters
    ----------
    t : array_like
        Times, s.
    amplitude : float
        A, in the signal's unit (N.m for a torque).
    f_top : float
        Instantaneous frequency at `duration`, Hz.
    duration : float
        Length of the sweep, s.

    Examples
    --------
    >>> u, phi, f = chirp_signal(np.array([0.0, 1.0, 2.0]), 1.0, 4.0, 2.0)
    >>> f.tolist(), round(float(phi[-1] / (2 * np.pi)), 9)
    ([0.0, 2.0, 4.0], 4.0)
    """
    t = np.asarray(t, dtype=float)
    phase = np.pi * f_top * t ** 2 / duration
    return amplitude * np.sin(phase), phase, f_top * t / duration


def chirp_response(phase, u, y, cycles: float = 4.0):
    """Gain and phase of `y` against `u` from a chirp of known `phase` (rad).

    Each window of `cycles` chirp cycles is fitted by least squares with
    ``a sin(phase) + b cos(phase) + c`` for both signals; the ratio of the
    phasors ``a + j b`` is the frequency response at the window's mean
    instantaneous frequency (returned as its index range midpoint).

    Parameters
    ----------
    phase : array_like
        The chirp's phase at each sample, rad, rising.
    u, y : array_like
        Input and output at each sample.
    cycles : float
        Chirp cycles per window; a last, shorter window is dropped.

    Returns
    -------
    mid : ndarray of int
        Sample index at each window's centre (look up the frequency there).
    response : ndarray of complex
        ``Y / U`` per window.

    Examples
    --------
    >>> t = np.arange(0, 4, 1e-3)
    >>> u, phi, f = chirp_signal(t, 1.0, 10.0, 4.0)
    >>> y = 0.5 * np.sin(phi - 0.3)
    >>> mid, r = chirp_response(phi, u, y)
    >>> bool(np.allclose(np.abs(r), 0.5) and np.allclose(np.angle(r), -0.3))
    True
    """
    phase, u, y = (np.asarray(a, dtype=float) for a in (phase, u, y))
    edges = np.searchsorted(phase, np.arange(0.0, phase[-1], 2 * np.pi * cycles))
    edges = np.append(edges, len(phase))
    mids, out = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        if b - a < 8 or (phase[b - 1] - phase[a]) < 2 * np.pi * cycles * 0.99:
            continue
        X = np.column_stack([np.sin(phase[a:b]), np.cos(phase[a:b]), np.ones(b - a)])
        cu, cy = (np.linalg.lstsq(X, s[a:b], rcond=None)[0] for s in (u, y))
        out.append(complex(cy[0], cy[1]) / complex(cu[0], cu[1]))
        mids.append((a + b) // 2)
    return np.array(mids, dtype=int), np.array(out)


@dataclass
class ChirpResult:
    """A torque chirp: the record, the measured and modelled response, and the check.

    Parameters
    ----------
    joint : int
        Joint under test, 0-based.
    amplitude : float
        Chirp amplitude, N.m.
    f_top : float
        Frequency at the end of the sweep, Hz.
    t : ndarray
        Time of each control period, s.
    tau_des, tau_meas, tau_cmd : ndarray
        The joint's desired torque (the chirp), measured torque and motor command, N.m.
    freq : ndarray
        Frequency at each analysis window, Hz.
    measured : ndarray of complex
        Measured over desired torque at `freq`.
    model : ndarray of complex
        The same from the linear model (python-control ``frequency_response``).
    cmd_peak_model : float
        Largest command the linear model asks for over the sweep, N.m.
    torque_limit : float
        The joint's motor limit, N.m.
    """

    joint: int
    amplitude: float
    f_top: float
    t: np.ndarray
    tau_des: np.ndarray
    tau_meas: np.ndarray
    tau_cmd: np.ndarray
    freq: np.ndarray  # Hz, at the analysis windows
    measured: np.ndarray  # complex
    model: np.ndarray  # complex, python-control frequency_response
    cmd_peak_model: float  # N.m, largest command the linear model asks for over the sweep
    torque_limit: float

    @property
    def gain_error(self) -> np.ndarray:
        """Relative error of the measured gain against the model's, per window."""
        return np.abs(self.measured) / np.abs(self.model) - 1.0

    @property
    def phase_lag_deg(self) -> float:
        """Measured phase lag at the top of the sweep (last window), degrees."""
        return float(-np.degrees(np.angle(self.measured[-1])))

    @property
    def model_phase_lag_deg(self) -> float:
        return float(-np.degrees(np.angle(self.model[-1])))


def _torque_model(arm, gains, joint: int, h: float, friction: str):
    from .linear_models import closed_loop

    stiff, damp = gains.stiffness.copy(), gains.damping.copy()
    stiff[joint] = damp[joint] = 0.0
    loop = closed_loop(arm, replace(gains, stiffness=stiff, damping=damp), dt=h, friction=friction,
                       blocked=(joint,), feed_forward=False)
    ins = [f"tau_ff[{joint + 1}]"]
    return loop[[f"torque[{joint + 1}]"], ins], loop[[f"tau_cmd[{joint + 1}]"], ins]


def deliverable_amplitude(arm, gains, joint: int, f_top: float, h: float = 0.001, margin: float = 0.8,
                          friction: str = "viscous") -> float:
    """Largest chirp amplitude (N.m) up to `f_top` whose modelled command stays under `margin` x the limit.

    The torque PID asks for more than the desired torque as the frequency
    rises (it makes up the motor's lag); beyond the motor's limit the loop
    saturates and no linear model applies.

    Parameters
    ----------
    arm : octocosim.physics.arm.Arm
    gains : octocosim.controller.impedance.ImpedanceGains
    joint : int
        Joint under test, 0-based, blocked.
    f_top : float
        Top of the sweep, Hz.
    h : float
        Control period, s.
    margin : float
        Fraction of the torque limit the modelled command may reach.
    friction : {'viscous', 'tangent'}
        As :func:`~octocosim.controller.linear_models.linearise_plant`.

    Examples
    --------
    >>> from octocosim.physics.arm import example_arm
    >>> arm = example_arm(1)
    >>> round(deliverable_amplitude(arm, impedance_gains(arm), 0, 5.0), 2)
    1.33
    """
    _, cmd = _torque_model(arm, gains, joint, h, friction)
    w = 2 * np.pi * np.linspace(0.0, f_top, 200)
    peak = float(np.abs(np.asarray(cmd.frequency_response(w).complex)).max())
    return margin * float(gains.torque_limit[joint]) / peak


def torque_chirp(arm, gains=None, joint: int = 0, amplitude: float = 1.0, f_top: float = 5.0,
                 duration: float = 20.0, h: float = 0.001, cycles: float = 4.0, friction: str = "viscous",
                 f_min: float | None = None, stop_factor: float = 100.0, fmi_version: int = 2,
                 parameters=None) -> ChirpResult:
    """Closed-loop torque tracking of a chirp by one blocked joint (the paper's Figure 10).

    Parameters
    ----------
    arm : octocosim.Arm
    gains : ImpedanceGains, optional
        Default :func:`~octocosim.controller.impedance.impedance_gains` of `arm`.
    joint : int
        Joint under test, 0-based; it is blocked at 0 rad (see
        :class:`ArmRig`, `stop_factor`), the others hold 0 with their impedance.
    amplitude : float
        N.m.
    f_top : float
        Hz at the end of the linear sweep from 0 Hz (see
        :func:`normalised_to_hz` for normalised frequencies).
    duration : float
        s.
    h : float
        Communication step and control period, s.
    cycles : float
        Chirp cycles per analysis window.
    friction : {'viscous', 'tangent'}
        Friction of the linear model (see :func:`~octocosim.controller.linear_models.linearise_plant`).
    f_min : float, optional
        Windows below this frequency (Hz) are dropped (default ``f_top / 20``).
    stop_factor : float
        Stiffening of the blocking stop (1: the arm's own, compliant stop,
        which lets the joint move a little, so friction shows).
    fmi_version : {2, 3}
        FMI version of the arm FMU.
    parameters : dict, optional
        Parameter values set on the arm FMU, by name (see :class:`ArmRig`).
    """
    gains = impedance_gains(arm) if gains is None else gains
    n = arm.n
    steps = int(round(duration / h))
    t = np.arange(steps) * h
    u, phase, freq = chirp_signal(t, amplitude, f_top, duration)
    ctl = TorqueDrive(arm, gains, h, feed_forward=True)
    zero = np.zeros(n)
    override = np.full(n, np.nan)
    rec = np.zeros((steps, 3))
    with ArmRig(arm, h, blocked=(joint,), stop_factor=stop_factor, fmi_version=fmi_version,
                parameters=parameters) as rig:
        for k in range(steps):
            override[joint] = u[k]
            tau_meas = rig.torque
            cmd = ctl(rig.q, rig.qd, tau_meas, zero, zero, zero, tau_override=override)
            rec[k] = tau_meas[joint], cmd[joint], ctl.tau_des[joint]
            rig.step(cmd)
    mid, resp = chirp_response(phase, u, rec[:, 0], cycles)
    f = freq[mid]
    keep = f >= (f_top / 20.0 if f_min is None else f_min)
    resp, f = resp[keep], f[keep]
    torque, cmd = _torque_model(arm, gains, joint, h, friction)
    w = 2 * np.pi * f
    model = np.asarray(torque.frequency_response(w).complex).ravel()
    wd = 2 * np.pi * np.linspace(0.0, f_top, 200)
    cmd_peak = float(amplitude * np.abs(np.asarray(cmd.frequency_response(wd).complex)).max())
    return ChirpResult(joint, amplitude, f_top, t, rec[:, 2], rec[:, 0], rec[:, 1], f, resp, model,
                       cmd_peak, float(gains.torque_limit[joint]))


# ---- target impedance (Figure 11) --------------------------------------------------------------
