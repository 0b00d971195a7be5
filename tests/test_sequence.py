"""The Octograsp state machine on its own (octocosim.grasp.sequence), driven by a scripted arm.

The arm here tracks its reference perfectly, except where a test makes it settle elsewhere; a contact
is a detection error over threshold on the sweeping joint at a chosen angle.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from octocosim.files.scenario import SequenceConfig
from octocosim.grasp.detection import ContactDetector
from octocosim.grasp.sequence import (
    Action,
    Ending,
    Event,
    Next,
    OctograspSequence,
    Phase,
    after_move,
    after_sweep,
    base_sweep_limit,
)
from octocosim.run.defaults import chain_defaults

DT = 0.001


def _run(config, n=3, contact_at=None, settle_offset=0.0, sweep_speed=None, until="attempt_done", t_max=200.0):
    """Step the sequence until `until`; joint j meets the object at ``contact_at[j]`` (rad).

    While a joint settles after a contact stop, the scripted arm sits `settle_offset` rad short of
    its reference on every held joint (as a pressed contact would leave it).  Returns the sequence
    and the trace of (t, phase, moving joint, q_ref).
    """
    seq = OctograspSequence(n, config, ContactDetector(np.full(n, 0.01), hold_steps=1), np.full(n, 2.0),
                            sweep_speed=sweep_speed)
    seq.start_position(0.0, np.zeros(n), 0)
    q = np.zeros(n)
    trace = []
    t = 0.0
    while t < t_max:
        j = seq.moving_joint
        errors = np.zeros(n)
        if j >= 0 and contact_at is not None and q[j] >= contact_at[j]:
            errors[j] = 1.0
        q_ref, _, _ = seq.step(t, q.copy(), errors=errors)
        trace.append((t, seq.phase, seq.moving_joint, q_ref.copy()))
        if seq.event == until:
            break
        q = q_ref.copy()
        if seq.phase == "settle" and seq.sweeps and seq.sweeps[-1].ended_by == "contact":
            held = seq.sweeps[-1].joint  # 1-based: joints 0..held-1 are held
            q[:held] -= settle_offset
        t += DT
    return seq, trace


def _config(**changes):
    return SequenceConfig(**{"joint_speed": 0.5, "ramp_time": 0.05, "settle_time": 0.1, **chain_defaults(3),
                             **changes})


@pytest.mark.parametrize("preload, shift", [(1.0, 0.0), (0.0, -0.004), (0.25, -0.003)])
def test_held_joints_are_re_referenced_keeping_part_of_their_preload(preload, shift):
    contact = np.array([0.3, 0.2, 0.4])
    seq, trace = _run(_config(hold_preload=preload), contact_at=contact, settle_offset=0.004)
    stop = [s.q_end for s in seq.sweeps]
    # While joint 3 sweeps, joints 1 and 2 hold where they stopped (preload 1), or nearer where
    # they settled, 4 mrad short: by (1 - preload) x 4 mrad after each of the two settles joint 1
    # went through, after one for joint 2.
    during = [qr for _, phase, j, qr in trace if phase == "sweep" and j == 2]
    assert during
    assert during[-1][0] == pytest.approx(stop[0] + 2 * shift, abs=1e-12)
    assert during[-1][1] == pytest.approx(stop[1] + shift, abs=1e-12)
    assert [s.ended_by for s in seq.sweeps] == ["contact"] * 3


def test_reverse_unwind_undoes_the_sweeps_from_the_tip_back():
    contact = np.array([0.3, 0.2, 0.4])
    seq, trace = _run(_config(unwind="reverse", attempts_per_position=1), contact_at=contact, until="position_done",
                      t_max=60.0)
    q_end = np.array([s.q_end for s in seq.sweeps[:3]])
    unwinding = [qr for _, phase, _, qr in trace if phase == "unwind"]
    assert unwinding
    # the order in which each joint first leaves its end angle
    first_move = [next(k for k, qr in enumerate(unwinding) if abs(qr[j] - q_end[j]) > 1e-9) for j in range(3)]
    assert first_move[2] < first_move[1] < first_move[0]
    # while a joint moves, the others hold still (at their end angle or at zero)
    for qr in unwinding:
        moving = [j for j in range(3) if 1e-9 < abs(qr[j]) and abs(qr[j] - q_end[j]) > 1e-9]
        assert len(moving) <= 1
    assert np.allclose(unwinding[-1], 0.0, atol=1e-6)


def test_together_unwind_moves_every_joint_at_once():
    contact = np.array([0.3, 0.2, 0.4])
    seq, trace = _run(_config(attempts_per_position=1), contact_at=contact, until="position_done", t_max=60.0)
    q_end = np.array([s.q_end for s in seq.sweeps[:3]])
    unwinding = [qr for _, phase, _, qr in trace if phase == "unwind"]
    mid = unwinding[len(unwinding) // 2]
    assert np.all(np.abs(mid - q_end) > 1e-3) and np.all(np.abs(mid) > 1e-3)


def test_per_joint_sweep_speed_sets_each_sweep_duration():
    """A sweep to the 2 rad limit lasts distance / speed + the ramp (smooth_sweep), per joint."""
    speeds = np.array([0.1, 0.25, 0.5])
    seq, _ = _run(_config(), sweep_speed=speeds, t_max=60.0)
    durations = np.array([s.t_end - s.t_start for s in seq.sweeps])
    assert [s.ended_by for s in seq.sweeps] == ["limit"] * 3
    np.testing.assert_allclose(durations, 2.0 / speeds + 0.05, atol=2 * DT)


def test_a_contact_stop_is_followed_by_a_gentle_second_approach_of_the_same_joint():
    contact = np.array([0.3, 0.2, 0.4])
    seq, trace = _run(_config(approach_ratio=0.2), contact_at=contact, settle_offset=0.004)
    assert [(s.joint, s.approach, s.ended_by) for s in seq.sweeps] == \
        [(j, a, "contact") for j in (1, 2, 3) for a in (False, True)]
    # the second approach of joint 1 starts where it settled and runs at a fifth of the speed
    first, second = seq.sweeps[0], seq.sweeps[1]
    assert second.t_start > first.t_end
    q_second = np.array([qr[0] for t, phase, j, qr in trace if phase == "sweep" and j == 0 and t >= second.t_start])
    assert q_second[0] == pytest.approx(first.q_end - 0.004, abs=1e-9)
    # past its ramp, the reference advances at 0.2 x 0.5 rad/s
    assert np.max(np.diff(q_second) / DT) == pytest.approx(0.1, rel=1e-6)


# -- the state machine's rules, on their own -----------------------------------------------------


@pytest.mark.parametrize("attempt, contact, expected", [
    (0, 0.8, 2.0),       # attempt 1 sweeps to the limit
    (1, 0.8, 0.7),       # attempt k stops k x back amount short of attempt 1's base contact
    (3, 0.8, 0.5),
    (2, None, 1.8),      # no base contact at attempt 1: short of the limit instead
    (1, 2.5, 2.0),       # never past the limit
])
def test_attempt_k_stops_the_base_joint_k_back_amounts_short(attempt, contact, expected):
    assert base_sweep_limit(2.0, attempt, contact, 0.1) == pytest.approx(expected)


@pytest.mark.parametrize("joint, ended_by, approach, ratio, expected", [
    (0, Ending.CONTACT, False, None, Next(Action.SWEEP, 1)),       # the next joint sweeps
    (0, Ending.LIMIT, False, 0.2, Next(Action.SWEEP, 1)),          # a limit never asks for a second approach
    (1, Ending.CONTACT, False, 0.2, Next(Action.APPROACH, 1)),     # a contact stop: the same joint, gently
    (1, Ending.CONTACT, True, 0.2, Next(Action.SWEEP, 2)),         # after the second approach: onwards
    (2, Ending.CONTACT, False, None, Next(Action.RECORD)),         # the tip joint: record the configuration
    (2, Ending.CONTACT, True, 0.2, Next(Action.RECORD)),
])
def test_what_follows_a_sweep(joint, ended_by, approach, ratio, expected):
    assert after_sweep(joint, ended_by, approach, 3, ratio) == expected


def test_what_follows_a_move():
    assert after_move(Phase.STRAIGHTEN) == Next(Action.SWEEP, 0)
    assert after_move(Phase.UNWIND) == Next(Action.NEXT_ATTEMPT)


def test_every_phase_and_event_in_order_over_one_position():
    """The whole cycle on a 2-joint arm, two attempts: the phases it passes through, and its events."""
    seq, trace = _run(_config(attempts_per_position=2), n=2, contact_at=np.array([0.3, 0.2]), until="position_done",
                      t_max=60.0)
    phases = [p for _, p, _, _ in trace]
    order = [p for k, p in enumerate(phases) if k == 0 or p != phases[k - 1]]
    assert order == ["straighten", "settle", "sweep", "settle", "sweep", "settle", "unwind", "settle",
                     "sweep", "settle", "sweep", "settle", "unwind", "settle", "done"]
    assert all(isinstance(p, Phase) for p in phases)
    assert seq.event == Event.POSITION_DONE and seq.attempt == 2
    assert [(s.attempt, s.joint, s.ended_by) for s in seq.sweeps] == [(0, 1, Ending.CONTACT), (0, 2, Ending.CONTACT),
                                                                      (1, 1, Ending.LIMIT), (1, 2, Ending.CONTACT)]
    # the second attempt's base sweep ended one back amount short of the first's contact
    assert seq.sweeps[2].q_end == pytest.approx(seq.sweeps[0].q_end - 0.1, abs=1e-9)
    # phases and endings print and serialise as their names
    assert json.dumps([Phase.SWEEP, Ending.CONTACT, Event.ATTEMPT_DONE]) == '["sweep", "contact", "attempt_done"]'
    assert f"{Phase.SETTLE}" == str(Phase.SETTLE) == "settle"


def test_between_sweeps_the_sequence_still_names_the_joint_the_attempt_has_got_to():
    # A run stopped while joint 2 settles after its stop must say joint 2 in summary.json, not "no joint".
    seq = OctograspSequence(3, _config(), ContactDetector(np.full(3, 0.01), hold_steps=1), np.full(3, 2.0))
    seq.start_position(0.0, np.zeros(3), 0)
    q, t, contact = np.zeros(3), 0.0, np.array([0.3, 0.2, 0.4])
    settling = []
    while seq.event != "attempt_done" and t < 200.0:
        j = seq.moving_joint
        errors = np.zeros(3)
        if j >= 0 and q[j] >= contact[j]:
            errors[j] = 1.0
        q = seq.step(t, q.copy(), errors=errors)[0].copy()
        if seq.phase == "sweep":
            assert seq.last_joint == seq.moving_joint
        elif seq.phase == "settle":
            assert seq.moving_joint == -1
            settling.append(seq.last_joint)
        t += DT
    assert seq.event == "attempt_done"
    # Settles: after straightening (no sweep yet), then after each joint's stop.
    assert sorted(set(settling)) == [-1, 0, 1, 2]
