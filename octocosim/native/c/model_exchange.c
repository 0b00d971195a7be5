/* octocosim's compiled model-exchange integrator: two model-exchange FMUs as one ODE, in C.
 *
 * octocosim.cosim.model_exchange.ModelExchangeSimulation integrates the
 * joint state of the arm and object FMUs with one adaptive Dormand-Prince
 * 5(4) solver; every right-hand side is a dozen FMI calls, which from
 * Python cost more than the models.  me_step() is that step, with the same
 * floating-point operations in the same order (compiled with
 * -ffp-contract=off, libm pow, numpy's pairwise summation for the error
 * norm), so it gives the Python code's result bit for bit.
 */
#include <string.h>

#include "fmu_calls.h"

typedef int (*fmi_set_time)(void *c, double t);
typedef int (*fmi_states)(void *c, double *x, size_t n); /* set (const) or get: same shape */

enum { ERR_STATUS_TIME = 7, ERR_STATUS_STATES = 8, ERR_STATUS_DERIV = 9, ERR_DERIV_NONFINITE = 10,
       ERR_UNDERFLOW = 11 };

typedef struct {
    seg_fmu arm, obj;
    void *set_time[2], *set_states[2], *get_derivatives[2];
    long long na, no, n_ao, n_oa;
    const long long *a_out, *o_in, *o_out, *a_in;
    double *x;           /* na + no, the joint state */
    double *xb[2], *db[2]; /* each FMU's state and derivative buffers */
    double *k;           /* 7 x (na + no) stage derivatives */
    double *xi, *x_new, *ev, *sq; /* work */
    double t, h, dt, rtol, atol;
    long long n_rhs;
    seg_error err;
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
            sc = s->atol + s->rtol * (ax > an ? ax : an);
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
