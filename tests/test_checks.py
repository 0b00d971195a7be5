"""Simulated controller experiments on the arm FMU (octocosim.controller.torque_chirp) and `octocosim check`."""

from __future__ import annotations

import argparse

import control
import numpy as np
import pytest

from octocosim.controller.impedance import JointImpedanceController, impedance_gains
from octocosim.controller.rig import TorqueDrive
from octocosim.controller.tip_stiffness import impedance_step, static_stiffness
from octocosim.controller.torque_chirp import chirp_response, chirp_signal, deliverable_amplitude, torque_chirp

#: The torque PI gains that were the defaults before: too slow for the 20 ms motor to realise the impedance.
SLOW = dict(torque_kp=2.0, torque_ki=40.0)


@pytest.mark.parametrize("k", [10.0, 20.0, 40.0])
def test_static_stiffness_within_5_percent(arm1, k):
    """Default controller: the probe's force against tip displacement has the target slope."""
    r = static_stiffness(arm1, impedance_gains(arm1, k), span=0.01, levels=5)
    assert r.target == pytest.approx(k, rel=1e-9)
    print(f"k={k}: fitted {r.fitted:.3f} N/m ({100 * r.error:+.2f} %), hysteresis {r.hysteresis * 1e3:.2f} mN")
    assert abs(r.error) < 0.05
    assert np.all(np.diff(r.force[r.rising]) > 0)


def test_torque_loop_removes_friction_dead_band(arm1):
    """Without the torque PID, Coulomb friction leaves a rising/falling force gap (mN); the default loop's
    integral settles within each hold, so the gap closes; the old slow PI left a trace of it."""
    with_loop = static_stiffness(arm1, impedance_gains(arm1, 10.0), levels=5)
    slow = static_stiffness(arm1, impedance_gains(arm1, 10.0, **SLOW), levels=5)
    without = static_stiffness(arm1, impedance_gains(arm1, 10.0, torque_kp=0.0, torque_ki=0.0), levels=5)
    print(f"hysteresis: no loop {without.hysteresis * 1e3:.3f} mN, slow PI {slow.hysteresis * 1e3:.3f} mN, "
          f"default {with_loop.hysteresis * 1e3:.2e} mN")
    assert without.hysteresis > 1e-3
    assert without.hysteresis > 4 * slow.hysteresis > 0
    assert abs(with_loop.hysteresis) < 1e-3 * without.hysteresis
    assert abs(without.error) > abs(slow.error) > abs(with_loop.error)


@pytest.mark.parametrize("zeta", [1.0, 0.5])
def test_step_response_natural_frequency_and_damping(arm1, zeta):
    s = impedance_step(arm1, impedance_gains(arm1, 20.0, zeta), duration=1.2)
    assert s.wn_target == pytest.approx(np.sqrt(0.2 / (4e-4 + 0.418 * 0.04 ** 2)))
    assert s.zeta_target == pytest.approx(zeta)
    print(f"zeta={zeta}: wn {s.wn:.3f} ({100 * s.wn_error:+.2f} %), zeta {s.zeta:.3f} ({100 * s.zeta_error:+.2f} %)")
    assert abs(s.wn_error) < 0.05 and abs(s.zeta_error) < 0.05


def test_old_torque_gains_are_too_slow_for_the_target(arm1):
    """With the former default PI (2, 40) the measured natural frequency falls well short, as the linear model
    says; with the defaults (10, 1000) both meet it."""
    from octocosim.controller.tip_stiffness import fit_second_order

    for gains, slow in ((SLOW, True), ({}, False)):
        s = impedance_step(arm1, impedance_gains(arm1, 20.0, **gains), duration=1.2)
        _, wn_model, _ = fit_second_order(s.t, s.model_displacement)
        wn_model_error = wn_model / s.wn_target - 1
        print(f"{gains or 'defaults'}: wn {100 * s.wn_error:+.1f} % (model {100 * wn_model_error:+.1f} %)")
        if slow:
            assert s.wn_error < -0.1 and wn_model < 0.95 * s.wn_target
        else:
            assert abs(s.wn_error) < 0.05 and abs(wn_model_error) < 0.05


@pytest.mark.parametrize("sweep", ["paper", "control-rate"])
def test_torque_chirp_gain_within_10_percent_of_model(arm4, sweep):
    g = impedance_gains(arm4)
    if sweep == "paper":
        amp, f_top, dur = 1.0, 5.0, 8.0
    else:
        f_top, dur = 50.0, 4.0
        amp = deliverable_amplitude(arm4, g, 0, f_top)
        # continuous hand model of the command: (s(1+kp) + ki)(T s + 1) / (T s^2 + (1+kp) s + ki); the
        # discrete loop's hold and delay ask a little more
        T = arm4.spec.links[0].motor_time_constant
        cmd = control.tf(np.polymul([1 + g.torque_kp, g.torque_ki], [T, 1]), [T, 1 + g.torque_kp, g.torque_ki])
        peak = np.abs(cmd.frequency_response(2 * np.pi * np.linspace(0, f_top, 200)).complex).max()
        hand = 0.8 * g.torque_limit[0] / peak
        assert 0.85 * hand < amp < hand
    r = torque_chirp(arm4, g, 0, amp, f_top, dur)
    assert r.cmd_peak_model < r.torque_limit
    assert r.freq[-1] > 0.9 * f_top
    err = np.abs(r.gain_error)
    print(f"{sweep}: worst gain error {100 * err.max():.2f} % at {r.freq[err.argmax()]:.1f} Hz; phase lag at "
          f"{r.freq[-1]:.1f} Hz {r.phase_lag_deg:.2f} deg (model {r.model_phase_lag_deg:.2f} deg)")
    assert err.max() < 0.10
    assert r.phase_lag_deg > 0 and abs(r.phase_lag_deg - r.model_phase_lag_deg) < 6.0


def test_compliant_stop_shows_friction(arm4):
    """On the arm's own stop the blocked joint moves a little and Coulomb friction lowers the measured torque
    (without Coulomb friction the compliant stop tracks the model)."""
    g = impedance_gains(arm4)
    amp = deliverable_amplitude(arm4, g, 0, 50.0)
    rigid = torque_chirp(arm4, g, 0, amp, 50.0, 3.0)
    soft = torque_chirp(arm4, g, 0, amp, 50.0, 3.0, stop_factor=1.0)
    smooth = torque_chirp(arm4, g, 0, amp, 50.0, 3.0, stop_factor=1.0, parameters={"coulomb[1]": 0.0})
    print(f"gain error at the top: rigid stop {100 * rigid.gain_error[-1]:+.2f} %, compliant stop "
          f"{100 * soft.gain_error[-1]:+.2f} %, compliant without Coulomb {100 * smooth.gain_error[-1]:+.2f} %")
    assert soft.gain_error[-1] < -0.03
    assert soft.gain_error[-1] < rigid.gain_error[-1] - 0.05
    assert soft.gain_error[-1] < smooth.gain_error[-1] - 0.03 and abs(smooth.gain_error[-1]) < 0.03


def test_chirp_estimator_against_a_known_filter():
    from scipy.signal import cont2discrete, lfilter

    h = 1e-3
    t = np.arange(0, 6, h)
    u, phi, f = chirp_signal(t, 1.0, 20.0, 6.0)
    wc = 2 * np.pi * 8.0
    b, a, _ = cont2discrete(([wc], [1, wc]), h, method="bilinear")
    y = lfilter(b.ravel(), a, u)
    mid, r = chirp_response(phi, u, y)
    z = np.exp(1j * 2 * np.pi * f[mid] * h)
    exact = np.polyval(b.ravel()[::-1], 1 / z) / np.polyval(a[::-1], 1 / z)
    keep = f[mid] > 5.0  # the first windows span a wide band of the sweep
    assert np.allclose(r[keep], exact[keep], atol=0.01)


def test_torque_drive_is_the_controller_law(arm4):
    """TorqueDrive without override equals the compiled controller, saturation and anti-windup included;
    its override equals the controller driven through a unit stiffness (an independent route)."""
    rng = np.random.default_rng(3)
    g = impedance_gains(arm4, 20.0, 1.0, 2.0, 40.0, 0.01)
    ref = JointImpedanceController(arm4, g, 0.001, feed_forward=True)
    mine = TorqueDrive(arm4, g, 0.001, feed_forward=True)
    for _ in range(300):
        args = [rng.normal(0, s, 4) for s in (0.3, 1.0, 1.0, 0.3, 1.0, 5.0)]
        assert np.allclose(mine(*args), ref(*args), rtol=1e-10, atol=1e-12)
    assert np.allclose(mine.integral, ref.integral)
    unit = impedance_gains(arm4, 20.0, 1.0, 2.0, 40.0, 0.01)
    stiff, damp = unit.stiffness.copy(), unit.damping.copy()
    stiff[1], damp[1] = 1.0, 0.0
    from dataclasses import replace

    via = JointImpedanceController(arm4, replace(unit, stiffness=stiff, damping=damp), 0.001, feed_forward=False)
    drive = TorqueDrive(arm4, g, 0.001, feed_forward=False)
    zero = np.zeros(4)
    for k in range(200):
        q, qd, tm = (rng.normal(0, 0.2, 4) for _ in range(3))
        tau_d = 1.2 * np.sin(0.05 * k)
        q_ref = zero.copy()
        q_ref[1] = q[1] + tau_d
        over = np.array([np.nan, tau_d, np.nan, np.nan])
        assert np.allclose(drive(q, qd, tm, zero, zero, zero, tau_override=over), via(q, qd, tm, q_ref, zero, zero),
                           atol=1e-9)


def _args(name, scenario, out):
    return argparse.Namespace(name=name, scenario=scenario, output=str(out))


def test_check_cli_torque(tmp_path, capsys, monkeypatch):
    import octocosim.controller.checks as checks

    # shortened sweeps keep the test quick; the command itself runs 20 s and 10 s chirps
    orig = checks.check_torque
    monkeypatch.setattr(checks, "check_torque", lambda *a, **k: orig(*a, **{**k, "duration": 6.0,
                                                                            "wide_duration": 3.0}))
    assert checks.check_cli(_args("torque", None, tmp_path)) == 0
    out = capsys.readouterr().out
    assert "phase lag at top" in out and "FAIL" not in out
    for f in ("checks.csv", "bode.csv", "bode.png", "chirp.png", "chirp_paper.csv"):
        assert (tmp_path / f).stat().st_size > 0


def test_check_cli_impedance_exit_status(tmp_path, models_dir, capsys):
    """Default gains pass every check (exit 0); a scenario with the old slow torque loop fails wn (exit 1)."""
    from octocosim.controller.checks import check_cli

    assert check_cli(_args("impedance", None, tmp_path / "default")) == 0
    assert "FAIL" not in capsys.readouterr().out
    for f in ("checks.csv", "force_displacement.csv", "force_displacement.png", "step_response.png"):
        assert (tmp_path / "default" / f).stat().st_size > 0
    header = (tmp_path / "default" / "force_displacement.csv").read_text().splitlines()[0]
    assert header.startswith("tip_stiffness_N_per_m,displacement_m,force_N")
    sc = tmp_path / "slow.yaml"
    sc.write_text(f"name: slow\narm: {models_dir / 'arm_1link.yaml'}\nobject: {models_dir / 'square_200g.yaml'}\n"
                  "object_pose: [0.3, 0.0, 0.0]\ncontroller: {torque_kp: 2.0, torque_ki: 40.0}\n")
    assert check_cli(_args("impedance", str(sc), tmp_path / "slow")) == 1
    failed = [line for line in capsys.readouterr().out.splitlines() if line.rstrip().endswith("FAIL")]
    assert len(failed) == 1 and failed[0].startswith("natural frequency")
