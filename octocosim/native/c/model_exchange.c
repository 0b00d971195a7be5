/* octocosim's compiled model-exchange integrator: two model-exchange FMUs as one ODE, in C.
 *
 * octocosim.cosim.model_exchange.ModelExchangeSimulation integrates the
 * joint state of the arm and object FMUs with one adaptive Dormand-Prince
 * 5(4) solver; every right-hand side is a dozen FMI calls, which from
 * Python cost more than the models.  me_step() is that step, with the same
 * floating-point operations in the same order (compiled with
 * -ffp-contract=off, libm pow, numpy's pairwise summation for the error
 * norm), so it gives the Python code's result bit for bit.
 *
 * me_rw_step() is the alternative for stiff contact: the linearly implicit
 * Rosenbrock-W method the co-simulation FMUs embed (ocs_core.h), on the
 * joint state, with the Jacobian's columns at the models' declared stiff
 * states (the arm's joint rates and the object's velocities, which
 * regularised friction at a link couples stiffly) by forward differences
 * every few communication intervals (jac_every).  A W-method keeps its
 * order with any matrix in place of the Jacobian, so a slightly stale one
 * costs step size, not accuracy: the error control is the same.  It is
 * not refreshed at rejected steps: the command steps at every interval,
 * so there is about one per interval.  It has no Python twin.
 */
#include <string.h>

#include "fmu_calls.h"

typedef int (*fmi_set_time)(void *c, double t);
typedef int (*fmi_states)(void *c, double *x, size_t n); /* set (const) or get: same shape */

enum { ERR_STATUS_TIME = 7, ERR_STATUS_STATES = 8, ERR_STATUS_DERIV = 9, ERR_DERIV_NONFINITE = 10,
       ERR_UNDERFLOW = 11, ERR_SINGULAR = 12 };

typedef struct {
    seg_fmu arm, obj;
    void *set_time[2], *set_states[2], *get_derivatives[2];
    long long na, no, n_ao, n_oa;
    const long long *a_out, *o_in, *o_out, *a_in;
    double *x;           /* na + no, the joint state */
    double *xb[2], *db[2]; /* each FMU's state and derivative buffers */
    double *k;           /* 7 x (na + no) stage derivatives */
    double *xi, *x_new, *ev, *sq; /* work */
    double t, h, dt, rtol;
    long long n_rhs;
    seg_error err;
    /* Rosenbrock-W (me_rw_step): the stiff states' indices in x, and work */
    long long ns;
    const long long *stiff;
    double *jac;         /* N x ns, column-major: d(xdot)/d(x[stiff]) by forward differences */
    double *lu;          /* ns x ns */
    long long *piv;      /* ns */
    double *gs;          /* ns */
    long long n_steps, n_rejected;
    long long jac_every; /* refresh the Jacobian every this many intervals */
    long long jac_age;   /* intervals since the last refresh; < 0: none yet */
    const double *atol_vec; /* N: each state's absolute tolerance, atol times its FMU's nominal value */
} me_state;

static const double me_a[7][6] = {{0},
                                  {1.0 / 5},
                                  {3.0 / 40, 9.0 / 40},
                                  {44.0 / 45, -56.0 / 15, 32.0 / 9},
                                  {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729},
                                  {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656},
                                  {35.0 / 384, 0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84}};
static const double me_c[7] = {0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1, 1};
static const double me_e[7] = {71.0 / 57600, 0, -71.0 / 16695, 71.0 / 1920, -17253.0 / 339200, 22.0 / 525,
                               -1.0 / 40};

/* numpy's pairwise summation of a contiguous float64 array */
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

static int fail(me_state *s, long long kind, int which, int status, double t) {
    s->err.kind = kind;
    s->err.fmu = which;
    s->err.status = status;
    s->err.t = t;
    return 1;
}

/* ModelExchangeSimulation._eval: derivatives of the coupled ODE at (t, x) into out */
static int me_eval(me_state *s, double t, const double *x, double *out) {
    seg_fmu *f[2] = {&s->arm, &s->obj};
    const long long n[2] = {s->na, s->no}, off[2] = {0, s->na};
    long long i, k;
    int w, st;
    s->n_rhs++;
    for (w = 0; w < 2; w++) {
        memcpy(s->xb[w], x + off[w], n[w] * sizeof(double));
        f[w]->t = t;
        if ((st = ((fmi_set_time)s->set_time[w])(f[w]->comp, t)) > 1) return fail(s, ERR_STATUS_TIME, w, st, t);
        if ((st = ((fmi_states)s->set_states[w])(f[w]->comp, s->xb[w], (size_t)n[w])) > 1)
            return fail(s, ERR_STATUS_STATES, w, st, t);
    }
    /* the arm's outputs do not depend on its inputs, so it goes first */
    if (fmu_read(&s->err, &s->arm, 0)) return 1;
    for (k = 0; k < s->n_ao; k++) s->obj.in[s->o_in[k]] = s->arm.out[s->a_out[k]];
    if (fmu_write(&s->err, &s->obj, 1) || fmu_read(&s->err, &s->obj, 1)) return 1;
    for (k = 0; k < s->n_oa; k++) s->arm.in[s->a_in[k]] = s->obj.out[s->o_out[k]];
    if (fmu_write(&s->err, &s->arm, 0)) return 1;
    for (w = 0; w < 2; w++) {
        if ((st = ((fmi_states)s->get_derivatives[w])(f[w]->comp, s->db[w], (size_t)n[w])) > 1)
            return fail(s, ERR_STATUS_DERIV, w, st, t);
        memcpy(out + off[w], s->db[w], n[w] * sizeof(double));
    }
    for (i = 0; i < s->na + s->no; i++)
        if (!isfinite(out[i])) return fail(s, ERR_DERIV_NONFINITE, -1, 0, t);
    return 0;
}

/* ModelExchangeSimulation.step: one communication interval with the motor command held */
long long me_step(me_state *s) {
    const long long N = s->na + s->no;
    const double t_end = s->t + s->h;
    double t = s->t, *x = s->x, *k = s->k;
    long long i, j, st;
    s->err.kind = ERR_NONE;
    if (me_eval(s, t, x, k)) return 1;
    while (t < t_end - 1e-15) {
        const double dt = s->dt < t_end - t ? s->dt : t_end - t;
        double err, factor, lim;
        for (st = 1; st < 7; st++) {
            for (i = 0; i < N; i++) {
                double acc = 0;
                for (j = 0; j < st; j++) acc += me_a[st][j] * k[j * N + i];
                s->xi[i] = x[i] + dt * acc;
            }
            if (me_eval(s, t + me_c[st] * dt, s->xi, k + st * N)) return 1;
        }
        for (i = 0; i < N; i++) {
            double acc = 0, e = 0, ax, an, sc;
            for (j = 0; j < 6; j++) acc += me_a[6][j] * k[j * N + i];
            s->x_new[i] = x[i] + dt * acc;
            for (j = 0; j < 7; j++) e += me_e[j] * k[j * N + i];
            s->ev[i] = dt * e;
            ax = fabs(x[i]);
            an = fabs(s->x_new[i]);
            sc = s->atol_vec[i] + s->rtol * (ax > an ? ax : an);
            s->sq[i] = (s->ev[i] / sc) * (s->ev[i] / sc);
        }
        err = sqrt(pairwise_sum(s->sq, N) / (double)N);
        if (err <= 1.0) {
            t = t + dt;
            memcpy(x, s->x_new, N * sizeof(double));
            memcpy(k, k + 6 * N, N * sizeof(double));
        }
        factor = err > 0 ? 0.9 * pow(err, -0.2) : 5.0;
        lim = 0.2 < factor ? factor : 0.2;
        lim = lim < 5.0 ? lim : 5.0;
        s->dt = dt * lim;
        if (s->dt < 1e-12) return fail(s, ERR_UNDERFLOW, -1, 0, t);
    }
    s->t = t_end;
    return me_eval(s, t_end, x, k);
}

/* ---- Rosenbrock-W RA34PW2 (Rang and Angermann 2005), as in ocs_core.h ---- */
static const double rw_gamma = 4.3586652150845900e-01;
static const double rw_a[4][3] = {{0, 0, 0},
                                  {8.7173304301691801e-01, 0, 0},
                                  {8.4457060015369423e-01, -1.1299064236484185e-01, 0},
                                  {0, 0, 1.0}};
static const double rw_g[4][3] = {{0, 0, 0},
                                  {-8.7173304301691801e-01, 0, 0},
                                  {-9.0338057013044082e-01, 5.4180672388095326e-02, 0},
                                  {2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01}};
static const double rw_b[4] = {2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00,
                               4.3586652150845900e-01};
static const double rw_bhat[4] = {3.7810903145819369e-01, -9.6042292212423178e-02, 5.0000000000000000e-01,
                                  2.1793326075422950e-01};

/* J[:, m] = (f(x + d e_stiff[m]) - f0) / d, with f0 = f(x) already in f0 */
static int rw_jacobian(me_state *s, double t, const double *x, const double *f0) {
    const long long N = s->na + s->no;
    long long i, m;
    memcpy(s->xi, x, N * sizeof(double));
    for (m = 0; m < s->ns; m++) {
        const long long c = s->stiff[m];
        const double d = 1e-7 * (fabs(x[c]) > 1e-2 ? fabs(x[c]) : 1e-2);
        double *col = s->jac + N * m;
        s->xi[c] = x[c] + d;
        if (me_eval(s, t, s->xi, col)) return 1;
        s->xi[c] = x[c];
        for (i = 0; i < N; i++) col[i] = (col[i] - f0[i]) / d;
    }
    return 0;
}

/* LU with partial pivoting of I - hg J_SS; non-zero if singular */
static int rw_factor(me_state *s, double hg) {
    const long long N = s->na + s->no, ns = s->ns;
    long long i, j, k;
    double *lu = s->lu;
    for (j = 0; j < ns; j++)
        for (i = 0; i < ns; i++) lu[i + ns * j] = (i == j ? 1.0 : 0.0) - hg * s->jac[s->stiff[i] + N * j];
    for (k = 0; k < ns; k++) {
        long long p = k;
        double best = fabs(lu[k + ns * k]);
        for (i = k + 1; i < ns; i++)
            if (fabs(lu[i + ns * k]) > best) { best = fabs(lu[i + ns * k]); p = i; }
        if (!(best > 0)) return 1;
        s->piv[k] = p;
        if (p != k)
            for (j = 0; j < ns; j++) {
                const double tmp = lu[k + ns * j];
                lu[k + ns * j] = lu[p + ns * j];
                lu[p + ns * j] = tmp;
            }
        for (i = k + 1; i < ns; i++) {
            const double f = lu[i + ns * k] / lu[k + ns * k];
            lu[i + ns * k] = f;
            for (j = k + 1; j < ns; j++) lu[i + ns * j] -= f * lu[k + ns * j];
        }
    }
    return 0;
}

/* k := W^-1 r in place, W = I - hg J with J's columns at the stiff states */
static void rw_solve(me_state *s, double hg, double *k) {
    const long long N = s->na + s->no, ns = s->ns;
    double *ks = s->gs;
    long long i, j;
    for (i = 0; i < ns; i++) ks[i] = k[s->stiff[i]];
    for (i = 0; i < ns; i++) {
        const long long p = s->piv[i];
        const double tmp = ks[i];
        ks[i] = ks[p];
        ks[p] = tmp;
        for (j = 0; j < i; j++) ks[i] -= s->lu[i + ns * j] * ks[j];
    }
    for (i = ns - 1; i >= 0; i--) {
        for (j = i + 1; j < ns; j++) ks[i] -= s->lu[i + ns * j] * ks[j];
        ks[i] /= s->lu[i + ns * i];
    }
    for (i = 0; i < N; i++) {
        double acc = 0;
        for (j = 0; j < ns; j++) acc += s->jac[i + N * j] * ks[j];
        k[i] += hg * acc;
    }
    for (j = 0; j < ns; j++) k[s->stiff[j]] = ks[j];
}

/* One communication interval of Rosenbrock-W with the motor command held.  s->k holds 4 stages of
 * N plus f(x) at the step's start (row 4); s->ev the stage's J-correction. */
long long me_rw_step(me_state *s) {
    const long long N = s->na + s->no, ns = s->ns;
    const double t_end = s->t + s->h;
    double t = s->t, *x = s->x, *k = s->k, *f0 = s->k + 4 * N, *g = s->ev;
    long long i, j, m, st;
    s->err.kind = ERR_NONE;
    if (me_eval(s, t, x, f0)) return 1;
    if (s->jac_age < 0 || s->jac_age >= s->jac_every) {
        if (rw_jacobian(s, t, x, f0)) return 1;
        s->jac_age = 0;
    }
    s->jac_age++;
    while (t < t_end - 1e-15) {
        const double dt = s->dt < t_end - t ? s->dt : t_end - t;
        const double hg = dt * rw_gamma;
        double err = 0, fac;
        if (rw_factor(s, hg)) return fail(s, ERR_SINGULAR, -1, 0, t);
        for (st = 0; st < 4; st++) {
            double *kst = k + st * N;
            if (st == 0) {
                memcpy(kst, f0, N * sizeof(double));
            } else {
                for (i = 0; i < N; i++) {
                    double acc = 0;
                    for (j = 0; j < st; j++) acc += rw_a[st][j] * k[j * N + i];
                    s->xi[i] = x[i] + acc;
                }
                if (me_eval(s, t + dt, s->xi, kst)) return 1;  /* autonomous within the interval */
            }
            for (m = 0; m < ns; m++) {
                double acc = 0;
                for (j = 0; j < st; j++) acc += rw_g[st][j] * k[j * N + s->stiff[m]];
                s->gs[m] = acc;
            }
            for (i = 0; i < N; i++) {
                double acc = 0;
                for (m = 0; m < ns; m++) acc += s->jac[i + N * m] * s->gs[m];
                g[i] = acc;
            }
            for (i = 0; i < N; i++) kst[i] = dt * kst[i] + dt * g[i];
            rw_solve(s, hg, kst);
        }
        for (i = 0; i < N; i++) {
            double xn = x[i], e = 0, sc, ax, an;
            for (st = 0; st < 4; st++) {
                xn += rw_b[st] * k[st * N + i];
                e += (rw_b[st] - rw_bhat[st]) * k[st * N + i];
            }
            s->x_new[i] = xn;
            ax = fabs(x[i]);
            an = fabs(xn);
            sc = s->atol_vec[i] + s->rtol * (ax > an ? ax : an);
            err += (e / sc) * (e / sc);
        }
        err = sqrt(err / (double)N);
        if (!isfinite(err)) err = 1e10;
        fac = err > 0 ? 0.9 * pow(err, -1.0 / 3.0) : 5.0;
        fac = fac < 0.2 ? 0.2 : (fac > 5.0 ? 5.0 : fac);
        if (err <= 1.0) {
            t = t + dt;
            memcpy(x, s->x_new, N * sizeof(double));
            s->n_steps++;
            s->dt = dt * fac;
            if (t < t_end - 1e-15 && me_eval(s, t, x, f0)) return 1;
        } else {
            s->n_rejected++;
            s->dt = dt * (fac < 1.0 ? fac : 1.0);
        }
        if (s->dt < 1e-12) return fail(s, ERR_UNDERFLOW, -1, 0, t);
    }
    s->t = t_end;
    return me_eval(s, t_end, x, k);
}
