/* octocosim's compiled segment loop: the control period of octocosim.run.loop, in C.
 *
 * Between two Octograsp events nothing in the control loop needs Python: the
 * references of a sweep, settle or move are known profiles and detection is
 * a threshold test.  seg_run() runs such periods -- sense, detector signal,
 * sequence, controller, co-simulation step of the two FMUs through their own
 * FMI C functions, recording -- until the period in which the current move
 * would end or an event would happen, and returns to Python there.  Python
 * then runs that period itself (octocosim.run.loop.ControlLoop.period), so
 * every transition of the sequence stays in one place.
 *
 * Every floating-point operation is the one the Python loop does, in the
 * same order (compiled with -ffp-contract=off), and the CasADi functions
 * (controller, reference model, momentum terms) are the same compiled
 * functions, called through their octo_call_* entry points: a run with this
 * loop is bit for bit the run without it.
 */
#include <string.h>
#include <time.h>

#include "fmu_calls.h"

enum { SEG_BOUNDARY = 0, SEG_MEASURED = 1, SEG_TIME_LIMIT = 2, SEG_BUFFER_FULL = 3, SEG_ERROR = 4 };
enum { MOVE_SWEEP = 1, MOVE_SETTLE = 2, MOVE_MINJERK = 3 };

typedef struct {
    octo_call fn;
    const void *mem;
} seg_fn;

typedef struct seg_ec seg_ec; /* the error-controlled coupling's state: error_control.h */

typedef struct {
    /* sizes and settings */
    long long n, mode, n_cmd, impulse, nl;
    double h, t;
    /* FMUs and couplings */
    seg_fmu arm, obj;
    long long n_ao, n_oa;
    const long long *a_out, *o_in, *o_out, *a_in;
    const long long *imp, *f_in, *p_in, *p_out;
    double *last, *delta;
    /* arm output layout: q, qd, tau offsets; chain points offset */
    long long q_at, qd_at, tau_at, pts_at;
    /* controller */
    seg_fn ctrl;
    double *c_q, *c_qd, *c_tm, *c_qr, *c_qdr, *c_qddr, *c_state;
    const double *c_cmd, *c_state_out;
    /* detector signal: 0 model reference, 1 momentum observer */
    long long signal;
    seg_fn ref;
    double *r_x, *r_refs, *r_st; /* r_x's first n entries are the model's angles */
    const double *r_x_out, *r_st_out;
    long long *has_model;
    seg_fn mom;
    double *m_q, *m_qd;
    const double *m_mom, *m_beta;
    double *o_r, *o_p0, *o_int, *o_prev, *o_base, *o_work;
    long long *o_started;
    double o_dt, o_gain;
    /* the current move of the sequence */
    long long kind, joint, hold_steps;
    double t0, duration, direction;
    const double *q_from, *q_to;
    double s_sign, s_dist, s_speed, s_ramp, s_T;
    double *q_ref, *qd_ref, *qdd_ref;
    const double *thresholds;
    long long *count;
    double *level;
    double *errors;
    /* recorders */
    double t_max;
    long long traj_on, traj_every, *traj_count, traj_fill, traj_cap, traj_width;
    double *traj;
    long long tr_q, tr_qd, tr_tau, tr_cmd, tr_qref, tr_pose, tr_contact, tr_signal; /* column offsets */
    long long pose_at, contact_at, fc_at, pc_at; /* object output layout */
    long long truth_on, truth_fill, truth_cap;
    double *truth_t;
    short *truth_marks;
    unsigned char *truth_flags;
    const double *loaded_torque;
    long long worst_on;
    double *worst;
    long long *reached;
    /* what stopped the segment */
    seg_error err;
    long long periods, have_errors;
    /* profiling (when timing is non-zero): seconds spent in each part, accumulated */
    long long timing;
    double t_arm, t_obj, t_coupling, t_ctrl, t_signal, t_record;
    /* with the model reference: a momentum observer beside it, to localise contacts (o_* fields) */
    long long localise;
    double *o_scratch;
    /* the error-controlled coupling (NULL: fixed steps) */
    seg_ec *ec;
} seg_state;

static double now(const seg_state *s) {
    struct timespec ts;
    if (!s->timing) return 0.0;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* ---- coupling ---------------------------------------------------------------------------- */
static void push_arm_to_object(seg_state *s) {
    long long k;
    for (k = 0; k < s->n_ao; k++) s->obj.in[s->o_in[k]] = s->arm.out[s->a_out[k]];
}

/* the object's outputs to the arm; the impulse coupling's force is the mean over the last step, of h */
static void push_object_to_arm_h(seg_state *s, double h) {
    long long k, i, nl = s->nl;
    for (k = 0; k < s->n_oa; k++) s->arm.in[s->a_in[k]] = s->obj.out[s->o_out[k]];
    if (!s->impulse) return;
    {
        double *delta = s->delta;
        const double inv_h = 1.0 / h;
        int touched = 0;
        for (k = 0; k < 5 * nl; k++) {
            double now = s->obj.out[s->imp[k]];
            delta[k] = now - s->last[k];
            s->last[k] = now;
        }
        for (k = 0; k < 2 * nl; k++) s->arm.in[s->f_in[k]] = delta[k] * inv_h;
        for (i = 0; i < nl; i++) touched |= delta[4 * nl + i] > 1e-12;
        if (touched) {
            for (i = 0; i < nl; i++) {
                double w = delta[4 * nl + i];
                double den = w > 1e-300 ? w : 1e-300;
                if (w > 1e-12) {
                    s->arm.in[s->p_in[2 * i]] = delta[2 * nl + 2 * i] / den;
                    s->arm.in[s->p_in[2 * i + 1]] = delta[2 * nl + 2 * i + 1] / den;
                } else {
                    s->arm.in[s->p_in[2 * i]] = s->obj.out[s->p_out[2 * i]];
                    s->arm.in[s->p_in[2 * i + 1]] = s->obj.out[s->p_out[2 * i + 1]];
                }
            }
        } else {
            for (k = 0; k < 2 * nl; k++) s->arm.in[s->p_in[k]] = s->obj.out[s->p_out[k]];
        }
    }
}

static void push_object_to_arm(seg_state *s) { push_object_to_arm_h(s, s->h); }

/* one FMU's part of a step: inputs, doStep, outputs (timed into *acc when profiling) */
static int fmu_advance(seg_state *s, seg_fmu *f, int which, double *acc) {
    const double t0 = now(s);
    int bad = fmu_write(&s->err, f, which) || fmu_step(&s->err, f, which, s->h);
    if (s->timing) *acc += now(s) - t0;
    return bad;
}

static void couple(seg_state *s, int to_object) {
    const double t0 = now(s);
    if (to_object) push_arm_to_object(s); else push_object_to_arm(s);
    if (s->timing) s->t_coupling += now(s) - t0;
}

#include "error_control.h"

static int cosim_step(seg_state *s, const double *cmd) {
    long long i;
    for (i = 0; i < s->n_cmd; i++) s->arm.in[i] = cmd[i];
    if (s->ec) return ec_period(s);
    if (s->mode == 2) { /* Jacobi */
        if (fmu_write(&s->err, &s->arm, 0) || fmu_write(&s->err, &s->obj, 1)) return 1;
        {
            const double t0 = now(s);
            if (fmu_step(&s->err, &s->arm, 0, s->h)) return 1;
            if (s->timing) s->t_arm += now(s) - t0;
        }
        {
            const double t0 = now(s);
            if (fmu_step(&s->err, &s->obj, 1, s->h)) return 1;
            if (s->timing) s->t_obj += now(s) - t0;
        }
        couple(s, 1);
        couple(s, 0);
    } else if (s->mode == 0) { /* Gauss-Seidel, arm first */
        if (fmu_advance(s, &s->arm, 0, &s->t_arm)) return 1;
        couple(s, 1);
        if (fmu_advance(s, &s->obj, 1, &s->t_obj)) return 1;
        couple(s, 0);
    } else { /* Gauss-Seidel, object first */
        if (fmu_advance(s, &s->obj, 1, &s->t_obj)) return 1;
        couple(s, 0);
        if (fmu_advance(s, &s->arm, 0, &s->t_arm)) return 1;
        couple(s, 1);
    }
    s->t += s->h;
    return 0;
}

/* ---- the detector signal --------------------------------------------------------------- */
static int call(seg_state *s, seg_fn f) {
    if (f.fn(f.mem)) {
        s->err.kind = ERR_CASADI; s->err.t = s->t;
        return 1;
    }
    return 0;
}

/* ObserverSignal.measure: base - MomentumObserver.update(q, qd, tau) */
static int observer_measure(seg_state *s, const double *q, const double *qd, const double *tau, double *err) {
    long long i, n = s->n;
    double *drive = s->o_work;
    memcpy(s->m_q, q, n * sizeof(double));
    memcpy(s->m_qd, qd, n * sizeof(double));
    if (call(s, s->mom)) return 1;
    for (i = 0; i < n; i++) drive[i] = tau[i] - s->m_beta[i];
    if (!*s->o_started) { /* reset, assuming no contact */
        memcpy(s->o_p0, s->m_mom, n * sizeof(double));
        memcpy(s->o_prev, drive, n * sizeof(double));
        for (i = 0; i < n; i++) { s->o_int[i] = 0.0; s->o_r[i] = 0.0; }
        *s->o_started = 1;
    } else {
        const double half_dt = 0.5 * s->o_dt;
        for (i = 0; i < n; i++) {
            s->o_int[i] = s->o_int[i] + (half_dt * (s->o_prev[i] + drive[i]) + s->o_dt * s->o_r[i]);
            s->o_prev[i] = drive[i];
        }
        for (i = 0; i < n; i++) s->o_r[i] = s->o_gain * ((s->m_mom[i] - s->o_p0[i]) - s->o_int[i]);
    }
    for (i = 0; i < n; i++) err[i] = s->o_base[i] - s->o_r[i];
    return 0;
}

/* ---- references -------------------------------------------------------------------------- */
static void ramp_up(const seg_state *s, double t, double *p, double *v, double *a) {
    const double speed = s->s_speed, ramp = s->s_ramp, tau = t / ramp;
    *p = speed * ramp * (pow(tau, 3.0) - 0.5 * pow(tau, 4.0));
    *v = speed * (3 * pow(tau, 2.0) - 2 * pow(tau, 3.0));
    *a = speed / ramp * (6 * tau - 6 * pow(tau, 2.0));
}

/* controller.profiles.SweepProfile.__call__ */
static void sweep_profile(const seg_state *s, double t, double *p, double *v, double *a) {
    const double speed = s->s_speed, ramp = s->s_ramp, T = s->s_T;
    if (t < 0.0) t = 0.0;
    if (T < t) t = T;
    if (t < ramp) {
        ramp_up(s, t, p, v, a);
    } else if (t > T - ramp) {
        ramp_up(s, T - t, p, v, a);
        *p = s->s_dist - *p;
        *a = -*a;
    } else {
        *p = speed * ramp / 2 + speed * (t - ramp);
        *v = speed;
        *a = 0.0;
    }
    *p = s->s_sign * *p;
    *v = s->s_sign * *v;
    *a = s->s_sign * *a;
}

/* controller.profiles.min_jerk, into q_ref, qd_ref, qdd_ref */
static void min_jerk(seg_state *s, double t) {
    long long i, n = s->n;
    const double duration = s->duration;
    double tau = t / duration, ss, ds, dds;
    if (tau < 0.0) tau = 0.0;
    if (1.0 < tau) tau = 1.0;
    ss = pow(tau, 3.0) * (10 - 15 * tau + 6 * pow(tau, 2.0));
    ds = 30 * pow(tau, 2.0) * pow(1 - tau, 2.0) / duration;
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau) / pow(duration, 2.0);
    if (t >= duration) ds = dds = 0.0;
    for (i = 0; i < n; i++) {
        const double d = s->q_to[i] - s->q_from[i];
        s->q_ref[i] = s->q_from[i] + ss * d;
        s->qd_ref[i] = ds * d;
        s->qdd_ref[i] = dds * d;
    }
}

/* ---- recorders --------------------------------------------------------------------------- */
/* numpy's pairwise summation (for the few terms here), so the sum is numpy's to the bit */
static double pairwise_sum(const double *a, long long n) {
    long long i;
    if (n < 8) {
        double res = 0.;
        for (i = 0; i < n; i++) res += a[i];
        return res;
    } else if (n <= 128) {
        double r[8], res;
        for (i = 0; i < 8; i++) r[i] = a[i];
        for (i = 8; i < n - (n % 8); i += 8) {
            long long j;
            for (j = 0; j < 8; j++) r[j] += a[i + j];
        }
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++) res += a[i];
        return res;
    } else {
        long long n2 = n / 2;
        n2 -= n2 % 8;
        return pairwise_sum(a, n2) + pairwise_sum(a + n2, n - n2);
    }
}

/* GroundTruthRecorder.loaded */
static int loaded(seg_state *s, long long j) {
    double terms[256], px, py;
    long long k, m = 0;
    if (j < 0) return 0;
    px = s->arm.out[s->pts_at + 2 * j];
    py = s->arm.out[s->pts_at + 2 * j + 1];
    for (k = j; k < s->n && m < 256; k++, m++) {
        const double fx = s->obj.out[s->fc_at + 2 * k], fy = s->obj.out[s->fc_at + 2 * k + 1];
        const double rx = s->obj.out[s->pc_at + 2 * k] - px, ry = s->obj.out[s->pc_at + 2 * k + 1] - py;
        terms[m] = rx * fy - ry * fx;
    }
    return fabs(pairwise_sum(terms, m)) >= s->loaded_torque[j];
}

static void record(seg_state *s, double t, long long joint, const double *cmd) {
    long long n = s->n, i;
    if (s->traj_on) {
        if (*s->traj_count % s->traj_every == 0) {
            double *row = s->traj + s->traj_fill * s->traj_width;
            row[0] = t;
            for (i = 0; i < n; i++) {
                row[s->tr_q + i] = s->arm.out[s->q_at + i];
                row[s->tr_qd + i] = s->arm.out[s->qd_at + i];
                row[s->tr_tau + i] = s->arm.out[s->tau_at + i];
                row[s->tr_cmd + i] = cmd[i];
                row[s->tr_qref + i] = s->q_ref[i];
            }
            for (i = 0; i < 3; i++) row[s->tr_pose + i] = s->obj.out[s->pose_at + i];
            for (i = 0; i < n; i++) row[s->tr_contact + i] = s->obj.out[s->contact_at + i];
            for (i = 0; i < n; i++) /* the signal's recorded columns, before it advances */
                row[s->tr_signal + i] = s->signal == 1 ? s->o_r[i]
                                        : (*s->has_model ? s->r_x[i] : s->arm.out[s->q_at + i]);
            s->traj_fill++;
        }
        (*s->traj_count)++;
    }
    if (s->truth_on) {
        s->truth_t[s->truth_fill] = t;
        s->truth_marks[2 * s->truth_fill] = (short)joint;
        s->truth_marks[2 * s->truth_fill + 1] = (short)loaded(s, joint);
        for (i = 0; i < n; i++) s->truth_flags[s->truth_fill * n + i] = s->obj.out[s->contact_at + i] != 0.0;
        s->truth_fill++;
    }
}

/* ---- the periods of one move --------------------------------------------------------------- */
long long seg_run(seg_state *s) {
    const long long n = s->n;
    s->err.kind = ERR_NONE;
    s->periods = 0;
    for (;;) {
        const double t = s->t, tl = t - s->t0;
        const double *q = s->arm.out + s->q_at, *qd = s->arm.out + s->qd_at, *tau = s->arm.out + s->tau_at;
        long long i, joint = -1, count_next = 0;
        double level = 0.0;
        int sweeping = s->kind == MOVE_SWEEP;
        if (t >= s->t_max) return SEG_TIME_LIMIT;
        if ((s->traj_on && s->traj_fill >= s->traj_cap) || (s->truth_on && s->truth_fill >= s->truth_cap))
            return SEG_BUFFER_FULL;
        /* a move whose time is up ends in this period: Python runs it */
        if (s->kind != MOVE_SWEEP && tl >= s->duration) return SEG_BOUNDARY;
        /* sense: the detector signal's errors (None for the model reference outside a prediction) */
        int have_errors = 1;
        double t_sig = now(s), t_part;
        s->have_errors = 1;
        if (s->signal == 1) {
            if (observer_measure(s, q, qd, tau, s->errors)) return SEG_ERROR;
        } else if (s->localise && observer_measure(s, q, qd, tau, s->o_scratch)) {
            return SEG_ERROR;
        }
        if (s->signal == 1) {
        } else if (*s->has_model) {
            for (i = 0; i < n; i++) s->errors[i] = s->r_x[i] - q[i];
        } else {
            have_errors = 0;
            s->have_errors = 0;
        }
        if (s->timing) s->t_signal += now(s) - t_sig;
        if (sweeping) {
            const long long j = s->joint;
            double p, v, a, e_j, m = 0.0;
            if (!have_errors) { /* OctograspSequence.step: the previous reference, perfect tracking */
                for (i = 0; i < n; i++) s->errors[i] = s->q_ref[i] - q[i];
            }
            joint = j;
            e_j = s->errors[j] * s->direction;
            for (i = j + 1; i < n; i++) {
                const double r = fabs(s->errors[i]) / s->thresholds[i];
                if (r > m) m = r;
            }
            level = e_j / s->thresholds[j];
            if (m > level) level = m;
            count_next = level > 1.0 ? *s->count + 1 : 0;
            if (count_next >= s->hold_steps || tl >= s->duration) return SEG_MEASURED;
            *s->count = count_next;
            *s->level = level;
            sweep_profile(s, tl, &p, &v, &a);
            s->q_ref[j] = s->q_from[j] + p;
            s->qd_ref[j] = v;
            s->qdd_ref[j] = a;
        } else if (s->kind == MOVE_MINJERK) {
            min_jerk(s, tl);
        }
        /* calibration: the largest free-motion error from the sweeping joint on */
        if (s->worst_on && joint >= 0 && have_errors) {
            for (i = joint; i < n; i++) {
                const double e = fabs(s->errors[i]);
                if (e > s->worst[i]) s->worst[i] = e;
            }
            if (joint > *s->reached) *s->reached = joint;
        }
        /* the controller */
        t_part = now(s);
        memcpy(s->c_q, q, n * sizeof(double));
        memcpy(s->c_qd, qd, n * sizeof(double));
        memcpy(s->c_tm, tau, n * sizeof(double));
        memcpy(s->c_qr, s->q_ref, n * sizeof(double));
        memcpy(s->c_qdr, s->qd_ref, n * sizeof(double));
        memcpy(s->c_qddr, s->qdd_ref, n * sizeof(double));
        if (call(s, s->ctrl)) return SEG_ERROR;
        memcpy(s->c_state, s->c_state_out, 2 * n * sizeof(double));
        if (s->timing) { const double t1 = now(s); s->t_ctrl += t1 - t_part; t_part = t1; }
        record(s, t, joint, s->c_cmd);
        if (s->timing) { const double t1 = now(s); s->t_record += t1 - t_part; t_part = t1; }
        /* the signal advances: the model predicts the next period while a joint sweeps */
        if (s->signal == 0) {
            if (sweeping) {
                memcpy(s->r_refs, s->q_ref, n * sizeof(double));
                memcpy(s->r_refs + n, s->qd_ref, n * sizeof(double));
                memcpy(s->r_refs + 2 * n, s->qdd_ref, n * sizeof(double));
                if (call(s, s->ref)) return SEG_ERROR;
                memcpy(s->r_x, s->r_x_out, 3 * n * sizeof(double));
                memcpy(s->r_st, s->r_st_out, 2 * n * sizeof(double));
                *s->has_model = 1;
            } else {
                *s->has_model = 0;
            }
        }
        if (s->timing) s->t_signal += now(s) - t_part;
        s->periods++;
        if (cosim_step(s, s->c_cmd)) return SEG_ERROR;
    }
}
