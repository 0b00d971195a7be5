/* The error-controlled coupling of octocosim.cosim.error_control.ErrorControlledCoSimulation, in C.
 *
 * Included by segment_loop.c (it works on its seg_state).  A free period is one Gauss-Seidel step
 * after a snapshot of both FMUs (get FMU state into the states Python allocated); a period that
 * exchanges an impulse is set back and redone by step doubling in the extrapolated impulse coupling,
 * with twice the steps until the estimated error is within tolerance.  Every floating-point operation
 * is the Python class's, in the same order (the norms are sums in order), so a run with the compiled
 * loop is the Python loop's run bit for bit.
 */
#ifndef OCTO_ERROR_CONTROL_H
#define OCTO_ERROR_CONTROL_H

typedef int (*fmi_get_state)(void *c, void **state); /* fmi2GetFMUstate and fmi3GetFMUState alike */
typedef int (*fmi_set_state)(void *c, void *state);

/* ErrorControlledCoSimulation's state (mirrored by _Ec in run/compiled_loop.py; every field 8 bytes);
 * segment_loop.c declares the type and holds a pointer to it */
struct seg_ec {
    long long on;                            /* 1: the error-controlled coupling */
    void *get_state[2], *set_state[2], *state[2]; /* arm, object */
    double saved_t[2];
    long long n_min, n_max, check, mode, steps, steps_start, known, settled_for;
    long long rejected, refined, settled, substeps;
    double tol, floor, scale, h_prev, saved_h_prev, smallest, error_sum, impulse_sum;
    const long long *f_out;                  /* where the object's contact forces lie in its outputs (2 nl) */
    double *prev, *saved_prev, *y0;          /* the arm's outputs a coupling step ago, at the snapshot, now */
    double *kept_arm_in, *kept_obj_in, *kept_last;
    double *history, *links;                 /* the last two periods' impulses (2 x 2 nl); touching links (nl) */
    double *before, *coarse_i, *coarse_f, *imp, *force, *run_links; /* work: 5 nl, 2 nl each, nl */
};

enum { EC_FREE = 0, EC_REFINING = 1, EC_SETTLED = 2 };

static double ec_norm(const double *x, long long n) {
    double acc = 0.0;
    long long k;
    for (k = 0; k < n; k++) acc += x[k] * x[k];
    return sqrt(acc);
}

static double ec_max(double a, double b) { return b > a ? b : a; } /* Python's max(a, b) */
static double ec_fraction(double err, double size) { return size > 0.0 ? err / size : (err == 0.0 ? 0.0 : INFINITY); }

static int ec_state_call(seg_state *s, int set) {
    seg_fmu *f[2] = {&s->arm, &s->obj};
    int w;
    for (w = 0; w < 2; w++) {
        const int st = set ? ((fmi_set_state)s->ec->set_state[w])(f[w]->comp, s->ec->state[w])
                           : ((fmi_get_state)s->ec->get_state[w])(f[w]->comp, &s->ec->state[w]);
        if (st > 1) {
            s->err.kind = set ? ERR_STATUS_SET_STATE : ERR_STATUS_GET_STATE;
            s->err.fmu = w; s->err.status = st; s->err.t = f[w]->t;
            return 1;
        }
        if (set) {
            f[w]->t = s->ec->saved_t[w];
            if (fmu_read(&s->err, f[w], w)) return 1;
        } else {
            s->ec->saved_t[w] = f[w]->t;
        }
    }
    return 0;
}

/* ErrorControlledCoSimulation._save and _restore */
static int ec_save(seg_state *s) {
    seg_ec *e = s->ec;
    if (ec_state_call(s, 0)) return 1;
    memcpy(e->kept_arm_in, s->arm.in, s->arm.n_in * sizeof(double));
    memcpy(e->kept_obj_in, s->obj.in, s->obj.n_in * sizeof(double));
    memcpy(e->kept_last, s->last, 5 * s->nl * sizeof(double));
    memcpy(e->saved_prev, e->prev, s->n_ao * sizeof(double));
    e->saved_h_prev = e->h_prev;
    return 0;
}

static int ec_restore(seg_state *s) {
    seg_ec *e = s->ec;
    if (ec_state_call(s, 1)) return 1;
    memcpy(s->arm.in, e->kept_arm_in, s->arm.n_in * sizeof(double));
    memcpy(s->obj.in, e->kept_obj_in, s->obj.n_in * sizeof(double));
    memcpy(s->last, e->kept_last, 5 * s->nl * sizeof(double));
    memcpy(e->prev, e->saved_prev, s->n_ao * sizeof(double));
    e->h_prev = e->saved_h_prev;
    return 0;
}

static void ec_impulses(const seg_state *s, double *into) {
    long long k;
    for (k = 0; k < 5 * s->nl; k++) into[k] = s->obj.out[s->imp[k]];
}

static int ec_exchanged(const seg_state *s, const double *before) {
    long long i, nl = s->nl;
    for (i = 4 * nl; i < 5 * nl; i++)
        if (s->obj.out[s->imp[i]] - before[i] > 1e-12) return 1;
    return 0;
}

/* one FMU's step that may be redone: inputs, doStep (noSetFMUStatePriorToCurrentPoint false), outputs */
static int ec_advance_fmu(seg_state *s, seg_fmu *f, int which, double h, double *acc) {
    const double t0 = now(s);
    int bad = fmu_write(&s->err, f, which) || fmu_step_flag(&s->err, f, which, h, 0);
    if (s->timing) *acc += now(s) - t0;
    return bad;
}

/* CoSimulation._advance(H), Gauss-Seidel in the declared order */
static int ec_plain_step(seg_state *s) {
    if (s->mode == 0) {
        if (ec_advance_fmu(s, &s->arm, 0, s->h, &s->t_arm)) return 1;
        couple(s, 1);
        if (ec_advance_fmu(s, &s->obj, 1, s->h, &s->t_obj)) return 1;
        couple(s, 0);
    } else {
        if (ec_advance_fmu(s, &s->obj, 1, s->h, &s->t_obj)) return 1;
        couple(s, 0);
        if (ec_advance_fmu(s, &s->arm, 0, s->h, &s->t_arm)) return 1;
        couple(s, 1);
    }
    return 0;
}

/* ErrorControlledCoSimulation._sub */
static int ec_sub(seg_state *s, double h) {
    seg_ec *e = s->ec;
    long long k;
    double c;
    for (k = 0; k < s->n_ao; k++) e->y0[k] = s->arm.out[s->a_out[k]];
    c = 0.5 * h / e->h_prev;
    for (k = 0; k < s->n_ao; k++) s->obj.in[s->o_in[k]] = e->y0[k] + (e->y0[k] - e->prev[k]) * c;
    if (ec_advance_fmu(s, &s->obj, 1, h, &s->t_obj)) return 1;
    {
        const double t0 = now(s);
        push_object_to_arm_h(s, h);
        if (s->timing) s->t_coupling += now(s) - t0;
    }
    if (ec_advance_fmu(s, &s->arm, 0, h, &s->t_arm)) return 1;
    memcpy(e->prev, e->y0, s->n_ao * sizeof(double));
    e->h_prev = h;
    e->substeps++;
    return 0;
}

/* ErrorControlledCoSimulation._run: the period in n steps; impulses into imp, end force (times H) into
 * force, the links that took an impulse into run_links */
static int ec_run(seg_state *s, long long n, double *imp, double *force, int *touching) {
    seg_ec *e = s->ec;
    long long i, k, nl = s->nl;
    const double h = s->h / (double)n;
    int any = 0;
    ec_impulses(s, e->before);
    for (i = 0; i < n; i++)
        if (ec_sub(s, h)) return 1;
    push_arm_to_object(s);
    if (fmu_write(&s->err, &s->obj, 1) || fmu_read(&s->err, &s->obj, 1)) return 1;
    for (i = 0; i < nl; i++) {
        e->run_links[i] = s->obj.out[s->imp[4 * nl + i]] - e->before[4 * nl + i] > 1e-12 ? 1.0 : 0.0;
        any |= e->run_links[i] != 0.0;
    }
    for (k = 0; k < 2 * nl; k++) any |= s->obj.out[e->f_out[k]] != 0.0;
    *touching = any;
    for (k = 0; k < 2 * nl; k++) imp[k] = s->obj.out[s->imp[k]] - e->before[k];
    for (k = 0; k < 2 * nl; k++) force[k] = s->obj.out[e->f_out[k]] * s->h;
    return 0;
}

/* ErrorControlledCoSimulation._remember */
static void ec_remember(seg_state *s, const double *imp) {
    seg_ec *e = s->ec;
    const long long m = 2 * s->nl;
    memcpy(e->history + m, e->history, m * sizeof(double));
    memcpy(e->history, imp, m * sizeof(double));
    memcpy(e->links, e->run_links, s->nl * sizeof(double));
    e->known = e->known + 1 < 2 ? e->known + 1 : 2;
}

/* ErrorControlledCoSimulation._smooth, on the run in coarse_i */
static int ec_smooth(seg_state *s) {
    seg_ec *e = s->ec;
    long long k, m = 2 * s->nl;
    double *bend = e->before;
    if (e->settled_for >= e->check || e->known < 2) return 0;
    for (k = 0; k < s->nl; k++)
        if (e->run_links[k] != e->links[k]) return 0;
    for (k = 0; k < m; k++) bend[k] = e->coarse_i[k] - 2.0 * e->history[k] + e->history[m + k];
    return ec_norm(bend, m) <= e->tol * ec_max(ec_norm(e->coarse_i, m), e->floor * e->scale * s->h);
}

/* ErrorControlledCoSimulation._refine; the coarse run is already in coarse_i, coarse_f if have_coarse */
static int ec_refine(seg_state *s, int onset, int have_coarse, int *touching) {
    seg_ec *e = s->ec;
    long long k, n = e->steps, m = 2 * s->nl;
    double err_i, err_f, size_i, ratio, *diff = e->before; /* before is free once a run is over */
    int ignored;
    if (!have_coarse && ec_run(s, n, e->coarse_i, e->coarse_f, &ignored)) return 1;
    for (;;) {
        double size_f, floor;
        if (ec_restore(s) || ec_run(s, 2 * n, e->imp, e->force, touching)) return 1;
        size_i = ec_norm(e->imp, m);
        size_f = ec_norm(e->force, m);
        e->scale = ec_max(e->scale, ec_max(size_i, size_f) / s->h);
        floor = e->floor * e->scale * s->h;
        for (k = 0; k < m; k++) diff[k] = e->coarse_i[k] - e->imp[k];
        err_i = ec_norm(diff, m) / 3.0;
        for (k = 0; k < m; k++) diff[k] = e->coarse_f[k] - e->force[k];
        err_f = ec_norm(diff, m) / 3.0;
        ratio = ec_max(ec_fraction(err_i, ec_max(size_i, floor)), ec_fraction(err_f, ec_max(size_f, floor))) / e->tol;
        if (ratio <= 1.0 || 2 * n >= e->n_max) break;
        e->rejected++;
        memcpy(e->coarse_i, e->imp, m * sizeof(double));
        memcpy(e->coarse_f, e->force, m * sizeof(double));
        n = 2 * n;
    }
    {
        const double h_used = s->h / (double)(2 * n);
        if (h_used < e->smallest) e->smallest = h_used;
    }
    e->error_sum += ec_max(err_i, err_f);
    e->impulse_sum += size_i;
    ec_remember(s, e->imp);
    if (onset) e->steps_start = n;
    if (8.0 * ratio <= 1.0) {
        if (n == e->n_min) {
            e->mode = EC_SETTLED;
            e->settled_for = 0;
        }
        n = n / 2 > e->n_min ? n / 2 : e->n_min;
    }
    e->steps = n;
    return 0;
}

/* ErrorControlledCoSimulation.step, the motor commands already in the arm's inputs */
static int ec_period(seg_state *s) {
    seg_ec *e = s->ec;
    long long k, m = 2 * s->nl;
    int touching, onset, have_coarse = 0;
    if (ec_save(s)) return 1;
    if (e->mode == EC_FREE) {
        double *d = e->coarse_i;
        for (k = 0; k < s->n_ao; k++) e->y0[k] = s->arm.out[s->a_out[k]];
        ec_impulses(s, e->before);
        if (ec_plain_step(s)) return 1;
        if (!ec_exchanged(s, e->before)) {
            memcpy(e->prev, e->y0, s->n_ao * sizeof(double));
            e->h_prev = s->h;
            s->t += s->h;
            return 0;
        }
        for (k = 0; k < m; k++) d[k] = s->obj.out[s->imp[k]] - e->before[k];
        e->scale = ec_norm(d, m) / s->h;
        if (ec_restore(s)) return 1;
        e->steps = e->steps_start;
        e->known = 0;
    } else if (e->mode == EC_SETTLED) {
        if (ec_run(s, e->n_min, e->coarse_i, e->coarse_f, &touching)) return 1;
        if (!touching || ec_smooth(s)) { /* ErrorControlledCoSimulation._settled */
            e->settled++;
            e->settled_for++;
            ec_remember(s, e->coarse_i);
            if (!touching) {
                e->mode = EC_FREE;
                push_arm_to_object(s);
            }
            s->t += s->h;
            return 0;
        }
        if (ec_restore(s)) return 1;
        e->steps = e->n_min;
        have_coarse = 1;
    }
    onset = e->mode == EC_FREE;
    e->mode = EC_REFINING;
    e->refined++;
    if (ec_refine(s, onset, have_coarse, &touching)) return 1;
    if (!touching) {
        e->mode = EC_FREE;
        push_arm_to_object(s);
    }
    s->t += s->h;
    return 0;
}

#endif
