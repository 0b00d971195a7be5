/* octocosim FMU core: model evaluation, variable access, FMU state and the
 * embedded Dormand-Prince 5(4) integrator shared by the FMI 2.0 and FMI 3.0
 * wrappers.
 *
 * The wrappers are single translation units: they include ocs_config.h
 * (sizes, value references and start values written by octocosim), the
 * CasADi-generated ocs_functions.c (with every symbol made static, so two
 * FMUs loaded into one process cannot interpose each other's functions) and
 * this file.  With OCS_FUNCTIONS_LINKED defined, ocs_functions.c is not
 * included but linked, compiled on its own with hidden visibility (the same
 * protection): octocosim compiles a model's functions once for all its FMUs,
 * which differ only in FMI version, interface and start values.
 *
 * Value reference layout (see ocs_config.h):
 *   0                  time (independent)
 *   OCS_VR_X ..        continuous states x
 *   OCS_VR_DX ..       state derivatives der(x)
 *   OCS_VR_U ..        inputs u
 *   OCS_VR_P ..        parameters p
 *   OCS_VR_Y ..        outputs y = out(x, u, p)
 *   OCS_VR_S ..        integrator settings: rtol, atol, max_step, method
 *   OCS_VR_I ..        integer constants (Integer/Int32 variables)
 */
#ifndef OCS_CORE_H
#define OCS_CORE_H

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef OCS_FUNCTIONS_LINKED
#define casadi_real double
#define casadi_int long long int
#if defined(__GNUC__)
#define OCS_FUNCTION(f) __attribute__((visibility("hidden"))) \
    int f(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem);
#else
#define OCS_FUNCTION(f) int f(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem);
#endif
OCS_FUNCTION(ocs_rhs)
OCS_FUNCTION(ocs_out)
OCS_FUNCTION(ocs_jac)
OCS_FUNCTION(ocs_nominal)
#undef OCS_FUNCTION
#endif

#define OCS_OK 0
#define OCS_WARNING 1
#define OCS_DISCARD 2
#define OCS_ERROR 3
#define OCS_FATAL 4

/* array sizes that are never zero (C forbids empty arrays) */
#define OCS_A(n) ((n) > 0 ? (n) : 1)

typedef enum {
    OCS_MODE_INSTANTIATED,
    OCS_MODE_INIT,
    OCS_MODE_EVENT,
    OCS_MODE_CONTINUOUS, /* ME continuous-time mode or CS step mode */
    OCS_MODE_TERMINATED,
    OCS_MODE_ERROR
} ocs_mode;

/* Everything a rollback must restore; copied verbatim by get/set FMU state,
 * so a restored instance repeats a step bit for bit. */
typedef struct {
    double time;
    double x[OCS_A(OCS_NX)];
    double dx[OCS_A(OCS_NX)];
    double u[OCS_A(OCS_NU)];
    double p[OCS_A(OCS_NP)];
    double y[OCS_A(OCS_NY)];
    double solver[4]; /* rtol, atol, max_step (0: no limit), method (0 Dormand-Prince, 1 Rosenbrock-W) */
    double h_next;    /* step size the integrator proposes next */
    int dx_valid;
    int y_valid;
    int mode;
    int pad;
    double n_steps, n_rejected, n_rhs; /* counters, kept as doubles for a flat layout */
} ocs_data;

struct ocs_inst;
typedef void (*ocs_logger)(struct ocs_inst *c, int status, const char *category, const char *message);

typedef struct ocs_inst {
    ocs_data d;
    char name[128];
    int logging_on;
    int is_cs;
    ocs_logger log;
    void *env;      /* wrapper's environment pointer */
    void *callback; /* FMI 2.0: the callback functions struct */
    void (*callback_fn)(void); /* FMI 3.0: the log message callback */
    const casadi_real *arg[OCS_SZ_ARG];
    casadi_real *res[OCS_SZ_RES];
    casadi_int iw[OCS_A(OCS_SZ_IW)];
    casadi_real w[OCS_A(OCS_SZ_W)];
    double k[7][OCS_A(OCS_NX)];
    double jac[OCS_A(OCS_NX * OCS_NS)]; /* d(xdot)/d(x[stiff]) column-major, NX x NS */
    double lu[OCS_A(OCS_NS * OCS_NS)];
    int piv[OCS_A(OCS_NS)];
    double xs[OCS_A(OCS_NX)];
    double xn[OCS_A(OCS_NX)];
    double nominal[OCS_A(OCS_NX)]; /* ocs_nominal(p): the absolute tolerance of state i is atol * nominal[i] */
    double f0[OCS_A(OCS_NX)];      /* Rosenbrock-W: f at the accepted state, kept across a rejected step */
} ocs_inst;

static const double ocs_start_x[OCS_A(OCS_NX)] = OCS_START_X;
static const double ocs_start_u[OCS_A(OCS_NU)] = OCS_START_U;
static const double ocs_start_p[OCS_A(OCS_NP)] = OCS_START_P;
static const int ocs_int_constants[OCS_A(OCS_NI)] = OCS_INT_VALUES;
static const char *const ocs_names[OCS_VR_END] = OCS_NAMES;

static void ocs_logf(ocs_inst *c, int status, const char *category, const char *fmt, ...) {
    char msg[512];
    va_list ap;
    if (!c || !c->log) return;
    /* errors are always reported; anything else only with debug logging on */
    if (status < OCS_ERROR && !c->logging_on) return;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    c->log(c, status, category, msg);
}

static const char *ocs_var_name(unsigned int vr) {
    return vr < OCS_VR_END ? ocs_names[vr] : "?";
}

static void ocs_reset(ocs_inst *c) {
    memset(&c->d, 0, sizeof c->d);
    memcpy(c->d.x, ocs_start_x, sizeof c->d.x);
    memcpy(c->d.u, ocs_start_u, sizeof c->d.u);
    memcpy(c->d.p, ocs_start_p, sizeof c->d.p);
    c->d.solver[0] = OCS_DEFAULT_RTOL;
    c->d.solver[1] = OCS_DEFAULT_ATOL;
    c->d.solver[2] = OCS_DEFAULT_MAX_STEP;
    c->d.solver[3] = OCS_DEFAULT_METHOD;
    c->d.mode = OCS_MODE_INSTANTIATED;
}

static ocs_inst *ocs_new(const char *name, int is_cs, void *(*alloc)(size_t, size_t)) {
    ocs_inst *c = alloc ? (ocs_inst *)alloc(1, sizeof(ocs_inst)) : (ocs_inst *)calloc(1, sizeof(ocs_inst));
    if (!c) return NULL;
    memset(c, 0, sizeof *c);
    snprintf(c->name, sizeof c->name, "%s", name ? name : "");
    c->is_cs = is_cs;
    ocs_reset(c);
    return c;
}

static int ocs_all_finite(const double *v, int n, int *bad) {
    int i;
    for (i = 0; i < n; i++) {
        if (!isfinite(v[i])) {
            if (bad) *bad = i;
            return 0;
        }
    }
    return 1;
}

/* xdot = rhs(x, u, p) at state `x`; non-zero if CasADi fails or xdot is not finite */
static int ocs_rhs_at(ocs_inst *c, const double *x, double *xdot) {
    int bad = 0;
    c->arg[0] = x;
    c->arg[1] = c->d.u;
    c->arg[2] = c->d.p;
    c->res[0] = xdot;
    if (ocs_rhs(c->arg, c->res, c->iw, c->w, 0)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "evaluating the right-hand side failed at t=%g", c->d.time);
        return 1;
    }
    c->d.n_rhs += 1;
    if (!ocs_all_finite(xdot, OCS_NX, &bad)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "der(%s) = %g at t=%g is not finite",
                 ocs_var_name(OCS_VR_X + bad), xdot[bad], c->d.time);
        return 1;
    }
    return 0;
}

/* the states' nominal values at the current parameters (they may depend on them, e.g. on the
 * object's radius of gyration); non-zero unless every one is finite and positive */
static int ocs_update_nominal(ocs_inst *c) {
    int i;
    c->arg[0] = c->d.p;
    c->res[0] = c->nominal;
    if (ocs_nominal(c->arg, c->res, c->iw, c->w, 0)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "evaluating the states' nominal values failed at t=%g", c->d.time);
        return 1;
    }
    for (i = 0; i < OCS_NX; i++)
        if (!(c->nominal[i] > 0) || !isfinite(c->nominal[i])) {
            ocs_logf(c, OCS_ERROR, "logStatusError", "the nominal value of %s is %g at t=%g; it must be finite and > 0",
                     ocs_var_name(OCS_VR_X + i), c->nominal[i], c->d.time);
            return 1;
        }
    return 0;
}

static int ocs_update_dx(ocs_inst *c) {
    if (c->d.dx_valid) return OCS_OK;
    if (ocs_rhs_at(c, c->d.x, c->d.dx)) return OCS_ERROR;
    c->d.dx_valid = 1;
    return OCS_OK;
}

static int ocs_update_y(ocs_inst *c) {
    int bad = 0;
    if (c->d.y_valid) return OCS_OK;
    c->arg[0] = c->d.x;
    c->arg[1] = c->d.u;
    c->arg[2] = c->d.p;
    c->res[0] = c->d.y;
    if (ocs_out(c->arg, c->res, c->iw, c->w, 0)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "evaluating the outputs failed at t=%g", c->d.time);
        return OCS_ERROR;
    }
    if (!ocs_all_finite(c->d.y, OCS_NY, &bad)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "output %s = %g at t=%g is not finite",
                 ocs_var_name(OCS_VR_Y + bad), c->d.y[bad], c->d.time);
        return OCS_ERROR;
    }
    c->d.y_valid = 1;
    return OCS_OK;
}

static void ocs_invalidate(ocs_inst *c) {
    c->d.dx_valid = 0;
    c->d.y_valid = 0;
}

static int ocs_get_real(ocs_inst *c, unsigned int vr, double *value) {
    int st;
    if (vr == 0) { *value = c->d.time; return OCS_OK; }
    if (vr >= OCS_VR_X && vr < OCS_VR_X + OCS_NX) { *value = c->d.x[vr - OCS_VR_X]; return OCS_OK; }
    if (vr >= OCS_VR_DX && vr < OCS_VR_DX + OCS_NX) {
        if ((st = ocs_update_dx(c)) != OCS_OK) return st;
        *value = c->d.dx[vr - OCS_VR_DX];
        return OCS_OK;
    }
    if (vr >= OCS_VR_U && vr < OCS_VR_U + OCS_NU) { *value = c->d.u[vr - OCS_VR_U]; return OCS_OK; }
    if (vr >= OCS_VR_P && vr < OCS_VR_P + OCS_NP) { *value = c->d.p[vr - OCS_VR_P]; return OCS_OK; }
    if (vr >= OCS_VR_Y && vr < OCS_VR_Y + OCS_NY) {
        if ((st = ocs_update_y(c)) != OCS_OK) return st;
        *value = c->d.y[vr - OCS_VR_Y];
        return OCS_OK;
    }
    if (vr >= OCS_VR_S && vr < OCS_VR_S + 4) { *value = c->d.solver[vr - OCS_VR_S]; return OCS_OK; }
    ocs_logf(c, OCS_ERROR, "logStatusError", "get: no real variable with value reference %u", vr);
    return OCS_ERROR;
}

static int ocs_set_real(ocs_inst *c, unsigned int vr, double value) {
    int before_run = c->d.mode == OCS_MODE_INSTANTIATED || c->d.mode == OCS_MODE_INIT;
    if (!isfinite(value)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "set %s = %g: value is not finite", ocs_var_name(vr), value);
        return OCS_ERROR;
    }
    if (vr >= OCS_VR_U && vr < OCS_VR_U + OCS_NU) {
        c->d.u[vr - OCS_VR_U] = value;
        ocs_invalidate(c);
        return OCS_OK;
    }
    if (vr >= OCS_VR_X && vr < OCS_VR_X + OCS_NX) {
        if (!before_run) {
            ocs_logf(c, OCS_ERROR, "logStatusError",
                     "set %s: states are set through start values before initialization ends", ocs_var_name(vr));
            return OCS_ERROR;
        }
        c->d.x[vr - OCS_VR_X] = value;
        ocs_invalidate(c);
        return OCS_OK;
    }
    if ((vr >= OCS_VR_P && vr < OCS_VR_P + OCS_NP) || (vr >= OCS_VR_S && vr < OCS_VR_S + 4)) {
        if (!before_run) {
            ocs_logf(c, OCS_ERROR, "logStatusError", "set %s: fixed parameter cannot change after initialization",
                     ocs_var_name(vr));
            return OCS_ERROR;
        }
        if (vr == OCS_VR_S + 3 && !(value == 0 || (value == 1 && OCS_NS > 0))) {
            ocs_logf(c, OCS_ERROR, "logStatusError", "set solver.method = %g: 0 (Dormand-Prince 5(4))%s",
                     value, OCS_NS > 0 ? " or 1 (Rosenbrock-W)" : " (this model declares no stiff states)");
            return OCS_ERROR;
        }
        if (vr >= OCS_VR_S) {
            if ((vr - OCS_VR_S < 2 && value <= 0) || value < 0) {
                ocs_logf(c, OCS_ERROR, "logStatusError", "set %s = %g: must be > 0 (max_step: >= 0)",
                         ocs_var_name(vr), value);
                return OCS_ERROR;
            }
            c->d.solver[vr - OCS_VR_S] = value;
        } else {
            c->d.p[vr - OCS_VR_P] = value;
        }
        ocs_invalidate(c);
        return OCS_OK;
    }
    ocs_logf(c, OCS_ERROR, "logStatusError", "set: value reference %u (%s) is not settable", vr, ocs_var_name(vr));
    return OCS_ERROR;
}

static int ocs_get_int(ocs_inst *c, unsigned int vr, int *value) {
    if (vr >= OCS_VR_I && vr < OCS_VR_I + OCS_NI) { *value = ocs_int_constants[vr - OCS_VR_I]; return OCS_OK; }
    ocs_logf(c, OCS_ERROR, "logStatusError", "get: no integer variable with value reference %u", vr);
    return OCS_ERROR;
}

static int ocs_set_continuous_states(ocs_inst *c, const double *x, size_t n) {
    int bad = 0;
    if (n != OCS_NX) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "set states: got %d values, the model has %d", (int)n, OCS_NX);
        return OCS_ERROR;
    }
    if (!ocs_all_finite(x, OCS_NX, &bad)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "set states: %s = %g is not finite", ocs_var_name(OCS_VR_X + bad), x[bad]);
        return OCS_ERROR;
    }
    memcpy(c->d.x, x, OCS_NX * sizeof(double));
    ocs_invalidate(c);
    return OCS_OK;
}

/* A time argument (start or stop time, communication point, SetTime) must be
 * finite: a NaN or infinite time would become the instance's time. */
static int ocs_check_time(ocs_inst *c, const char *fn, const char *what, double t) {
    if (isfinite(t)) return OCS_OK;
    ocs_logf(c, OCS_ERROR, "logStatusError", "%s: %s = %g is not finite", fn, what, t);
    return OCS_ERROR;
}

/* fmi2SetupExperiment / fmi3EnterInitializationMode: the tolerance and the
 * stop time are checked where they are declared defined (they are not used:
 * the integrator has its own tolerances and never steps past a communication
 * point), the start time always; on success the instance's time is the start. */
static int ocs_setup_experiment(ocs_inst *c, const char *fn, int tolerance_defined, double tolerance,
                                double start_time, int stop_time_defined, double stop_time) {
    if (ocs_check_time(c, fn, "startTime", start_time) != OCS_OK) return OCS_ERROR;
    if (stop_time_defined && ocs_check_time(c, fn, "stopTime", stop_time) != OCS_OK) return OCS_ERROR;
    if (tolerance_defined && !isfinite(tolerance)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "%s: tolerance = %g is not finite", fn, tolerance);
        return OCS_ERROR;
    }
    c->d.time = start_time;
    return OCS_OK;
}

/* Checked when initialization ends: catches non-finite start values that
 * were never passed through a setter, and evaluates the model once so a
 * model that cannot be evaluated fails here, not in the first step. */
static int ocs_check_ready(ocs_inst *c) {
    int bad = 0;
    if (!ocs_all_finite(c->d.p, OCS_NP, &bad)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "parameter %s = %g is not finite", ocs_var_name(OCS_VR_P + bad), c->d.p[bad]);
        return OCS_ERROR;
    }
    ocs_invalidate(c);
    if (ocs_update_dx(c) != OCS_OK || ocs_update_y(c) != OCS_OK) return OCS_ERROR;
    return OCS_OK;
}

/* ---- embedded integrator: Dormand-Prince 5(4), FSAL, adaptive ----
 * Error per step: RMS over states of e_i / (atol + rtol * max(|x_i|, |xnew_i|)),
 * accepted if <= 1; step size factor 0.9 * err^(-1/5) limited to [0.2, 5].
 * Inputs are held constant over a communication step; the last step is
 * shortened so the integrator lands exactly on the communication point. */
static const double ocs_dp_c[7] = {0.0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1.0, 1.0};
static const double ocs_dp_a[7][6] = {
    {0},
    {1.0 / 5},
    {3.0 / 40, 9.0 / 40},
    {44.0 / 45, -56.0 / 15, 32.0 / 9},
    {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729},
    {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656},
    {35.0 / 384, 0.0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84}};
/* error coefficients b5 - b4 */
static const double ocs_dp_e[7] = {71.0 / 57600, 0.0, -71.0 / 16695, 71.0 / 1920, -17253.0 / 339200, 22.0 / 525,
                                   -1.0 / 40};

/* An equilibrium: f(x) = 0 at every component, and the inputs are held over the communication
 * step, so every stage of either method would be zero, every step accepted with a zero error, and
 * the state would stay where it is.  Only the step-size control is run (error 0: the largest
 * growth, 5), so that the next step starts with the step size the full method would have left.
 * Returns 1 if it advanced the instance to t0 + H, 0 if f is not zero (or the step count ran out:
 * the full method then reports it). */
static int ocs_rest_step(ocs_inst *c, const double *f, double t0, double H) {
    const double hmax = c->d.solver[2], t_end = t0 + H;
    double t = t0, h = c->d.h_next > 0 ? c->d.h_next : H, hs;
    int i, last, n = 0;
    for (i = 0; i < OCS_NX; i++)
        if (f[i] != 0.0) return 0;
    while (t < t_end) {
        if (++n > OCS_MAX_STEPS) return 0;
        if (hmax > 0 && h > hmax) h = hmax;
        last = t + h >= t_end - 1e-13 * fabs(t_end) - 1e-300;
        hs = last ? t_end - t : h;
        t = last ? t_end : t + hs;
        c->d.n_steps += 1;
        h = (last && hs < h) ? fmax(h, hs * 5.0) : hs * 5.0;
    }
    c->d.h_next = h;
    c->d.time = t_end;
    ocs_invalidate(c);
    return 1;
}

/* one communication step of Dormand-Prince 5(4) */
static int ocs_dopri5(ocs_inst *c, double t0, double H) {
    const double rtol = c->d.solver[0], atol = c->d.solver[1], hmax = c->d.solver[2];
    const double t_end = t0 + H;
    double t = t0, h, err, fac;
    int i, s, j, last, n = 0;
    if (ocs_update_nominal(c) || ocs_rhs_at(c, c->d.x, c->k[0])) return OCS_ERROR;
    if (ocs_rest_step(c, c->k[0], t0, H)) return OCS_OK;
    h = c->d.h_next > 0 ? c->d.h_next : H;
    while (t < t_end) {
        if (++n > OCS_MAX_STEPS) {
            ocs_logf(c, OCS_ERROR, "logStatusError", "doStep: more than %d integrator steps in [%g, %g]",
                     OCS_MAX_STEPS, t0, t_end);
            return OCS_ERROR;
        }
        if (hmax > 0 && h > hmax) h = hmax;
        last = t + h >= t_end - 1e-13 * fabs(t_end) - 1e-300;
        {
            double hs = last ? t_end - t : h;
            for (s = 1; s < 7; s++) {
                for (i = 0; i < OCS_NX; i++) {
                    double acc = 0;
                    for (j = 0; j < s; j++) acc += ocs_dp_a[s][j] * c->k[j][i];
                    c->xs[i] = c->d.x[i] + hs * acc;
                }
                if (s == 6) memcpy(c->xn, c->xs, OCS_NX * sizeof(double));
                if (ocs_rhs_at(c, c->xs, c->k[s])) return OCS_ERROR;
            }
            err = 0;
            for (i = 0; i < OCS_NX; i++) {
                double e = 0, sc;
                for (j = 0; j < 7; j++) e += ocs_dp_e[j] * c->k[j][i];
                e *= hs;
                sc = atol * c->nominal[i] + rtol * fmax(fabs(c->d.x[i]), fabs(c->xn[i]));
                err += (e / sc) * (e / sc);
            }
            err = sqrt(err / OCS_NX);
            if (!isfinite(err)) err = 1e10;
            fac = err > 0 ? 0.9 * pow(err, -0.2) : 5.0;
            if (fac > 5.0) fac = 5.0;
            if (fac < 0.2) fac = 0.2;
            if (err <= 1.0) {
                memcpy(c->d.x, c->xn, OCS_NX * sizeof(double));
                memcpy(c->k[0], c->k[6], OCS_NX * sizeof(double)); /* first same as last */
                t = last ? t_end : t + hs;
                c->d.n_steps += 1;
                /* a step shortened to hit the communication point says little about
                 * the next one: keep the larger proposal */
                h = (last && hs < h) ? fmax(h, hs * fac) : hs * fac;
            } else {
                c->d.n_rejected += 1;
                h = hs * (fac < 1.0 ? fac : 1.0);
                if (h < 1e-14 * fmax(1.0, fabs(t))) {
                    ocs_logf(c, OCS_ERROR, "logStatusError", "doStep: step size %g too small at t=%g", h, t);
                    return OCS_ERROR;
                }
            }
        }
    }
    c->d.h_next = h;
    c->d.time = t_end;
    ocs_invalidate(c);
    return OCS_OK;
}

/* ---- embedded integrator: Rosenbrock-W RA34PW2 (Rang and Angermann 2005), adaptive ----
 * Linearly implicit, L-stable, order 3 with an embedded order-2 solution.  It
 * is a W-method: its order holds for any matrix in place of the Jacobian,
 * so W = I - h gamma J uses only the columns of the model's stiff states
 * (OCS_STIFF, e.g. the object's velocities, whose regularised friction is
 * what makes Dormand-Prince take sub-millisecond steps), evaluated once per
 * step from the CasADi-generated ocs_jac, and the solve costs one NS x NS
 * factorisation:  k_S = (I - h gamma J_SS)^-1 r_S,  k_N = r_N + h gamma J_NS k_S.
 *   (I - h gamma J) k_i = h f(x + sum_j a_ij k_j) + h J sum_j g_ij k_j
 *   x_new = x + sum_i b_i k_i,  error = sum_i (b_i - bhat_i) k_i
 * Step size factor 0.9 * err^(-1/3), limited to [0.2, 5]. */
static const double ocs_rw_gamma = 4.3586652150845900e-01;
static const double ocs_rw_a[4][3] = {{0, 0, 0},
                                      {8.7173304301691801e-01, 0, 0},
                                      {8.4457060015369423e-01, -1.1299064236484185e-01, 0},
                                      {0, 0, 1.0}};
static const double ocs_rw_g[4][3] = {{0, 0, 0},
                                      {-8.7173304301691801e-01, 0, 0},
                                      {-9.0338057013044082e-01, 5.4180672388095326e-02, 0},
                                      {2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01}};
static const double ocs_rw_b[4] = {2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00,
                                   4.3586652150845900e-01};
static const double ocs_rw_bhat[4] = {3.7810903145819369e-01, -9.6042292212423178e-02, 5.0000000000000000e-01,
                                      2.1793326075422950e-01};
static const int ocs_stiff[OCS_A(OCS_NS)] = OCS_STIFF;

/* J = d(xdot)/d(x[stiff]) at x */
static int ocs_jacobian(ocs_inst *c, const double *x) {
    c->arg[0] = x;
    c->arg[1] = c->d.u;
    c->arg[2] = c->d.p;
    c->res[0] = c->jac;
    if (ocs_jac(c->arg, c->res, c->iw, c->w, 0)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "evaluating the Jacobian failed at t=%g", c->d.time);
        return 1;
    }
    if (!ocs_all_finite(c->jac, OCS_NX * OCS_NS, NULL)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "the Jacobian at t=%g is not finite", c->d.time);
        return 1;
    }
    return 0;
}

/* LU with partial pivoting of I - hg J_SS, in place in c->lu; non-zero if singular */
static int ocs_w_factor(ocs_inst *c, double hg) {
    int i, j, k;
    for (j = 0; j < OCS_NS; j++)
        for (i = 0; i < OCS_NS; i++)
            c->lu[i + OCS_NS * j] = (i == j ? 1.0 : 0.0) - hg * c->jac[ocs_stiff[i] + OCS_NX * j];
    for (k = 0; k < OCS_NS; k++) {
        int p = k;
        double best = fabs(c->lu[k + OCS_NS * k]);
        for (i = k + 1; i < OCS_NS; i++)
            if (fabs(c->lu[i + OCS_NS * k]) > best) { best = fabs(c->lu[i + OCS_NS * k]); p = i; }
        if (!(best > 0)) return 1;
        c->piv[k] = p;
        if (p != k)
            for (j = 0; j < OCS_NS; j++) {
                double tmp = c->lu[k + OCS_NS * j];
                c->lu[k + OCS_NS * j] = c->lu[p + OCS_NS * j];
                c->lu[p + OCS_NS * j] = tmp;
            }
        for (i = k + 1; i < OCS_NS; i++) {
            const double f = c->lu[i + OCS_NS * k] / c->lu[k + OCS_NS * k];
            c->lu[i + OCS_NS * k] = f;
            for (j = k + 1; j < OCS_NS; j++) c->lu[i + OCS_NS * j] -= f * c->lu[k + OCS_NS * j];
        }
    }
    return 0;
}

/* k := W^-1 r in place (W = I - hg J with J's columns at the stiff states) */
static void ocs_w_solve(ocs_inst *c, double hg, double *k) {
    double ks[OCS_A(OCS_NS)];
    int i, j;
    for (i = 0; i < OCS_NS; i++) ks[i] = k[ocs_stiff[i]];
    for (i = 0; i < OCS_NS; i++) { /* forward, with the row swaps */
        const int p = c->piv[i];
        double tmp = ks[i];
        ks[i] = ks[p];
        ks[p] = tmp;
        for (j = 0; j < i; j++) ks[i] -= c->lu[i + OCS_NS * j] * ks[j];
    }
    for (i = OCS_NS - 1; i >= 0; i--) {
        for (j = i + 1; j < OCS_NS; j++) ks[i] -= c->lu[i + OCS_NS * j] * ks[j];
        ks[i] /= c->lu[i + OCS_NS * i];
    }
    for (i = 0; i < OCS_NX; i++) {
        double acc = 0;
        for (j = 0; j < OCS_NS; j++) acc += c->jac[i + OCS_NX * j] * ks[j];
        k[i] += hg * acc;
    }
    for (j = 0; j < OCS_NS; j++) k[ocs_stiff[j]] = ks[j];
}

static int ocs_rosenbrock_w(ocs_inst *c, double t0, double H) {
    const double rtol = c->d.solver[0], atol = c->d.solver[1], hmax = c->d.solver[2];
    const double t_end = t0 + H;
    double t = t0, h, err, fac, hs;
    double *g = c->xn; /* h J sum_j g_ij k_j, then the new state */
    int i, s, j, last, n = 0, have_f0;
    h = c->d.h_next > 0 ? c->d.h_next : H;
    if (ocs_update_nominal(c)) return OCS_ERROR;
    /* f at the state, as the first stage forms it (x + 0); it is that stage's right-hand side too */
    for (i = 0; i < OCS_NX; i++) c->xs[i] = c->d.x[i] + 0.0;
    if (ocs_rhs_at(c, c->xs, c->f0)) return OCS_ERROR;
    have_f0 = 1;
    if (ocs_rest_step(c, c->f0, t0, H)) return OCS_OK;
    if (ocs_jacobian(c, c->d.x)) return OCS_ERROR;
    while (t < t_end) {
        if (++n > OCS_MAX_STEPS) {
            ocs_logf(c, OCS_ERROR, "logStatusError", "doStep: more than %d integrator steps in [%g, %g]",
                     OCS_MAX_STEPS, t0, t_end);
            return OCS_ERROR;
        }
        if (hmax > 0 && h > hmax) h = hmax;
        last = t + h >= t_end - 1e-13 * fabs(t_end) - 1e-300;
        hs = last ? t_end - t : h;
        if (ocs_w_factor(c, hs * ocs_rw_gamma)) {
            ocs_logf(c, OCS_ERROR, "logStatusError", "doStep: singular iteration matrix at t=%g (step %g)", t, hs);
            return OCS_ERROR;
        }
        for (s = 0; s < 4; s++) {
            for (i = 0; i < OCS_NX; i++) {
                double acc = 0;
                for (j = 0; j < s; j++) acc += ocs_rw_a[s][j] * c->k[j][i];
                c->xs[i] = c->d.x[i] + acc;
            }
            if (s == 0 && have_f0) memcpy(c->k[0], c->f0, OCS_NX * sizeof(double));
            else if (ocs_rhs_at(c, c->xs, c->k[s])) return OCS_ERROR;
            if (s == 0 && !have_f0) { memcpy(c->f0, c->k[0], OCS_NX * sizeof(double)); have_f0 = 1; }
            /* r = h f(x_s) + h J (sum_j g_sj k_j)[stiff] */
            {
                double gs[OCS_A(OCS_NS)];
                int m;
                for (m = 0; m < OCS_NS; m++) {
                    double acc = 0;
                    for (j = 0; j < s; j++) acc += ocs_rw_g[s][j] * c->k[j][ocs_stiff[m]];
                    gs[m] = acc;
                }
                for (i = 0; i < OCS_NX; i++) {
                    double acc = 0;
                    for (m = 0; m < OCS_NS; m++) acc += c->jac[i + OCS_NX * m] * gs[m];
                    g[i] = acc;
                }
            }
            for (i = 0; i < OCS_NX; i++) c->k[s][i] = hs * c->k[s][i] + hs * g[i];
            ocs_w_solve(c, hs * ocs_rw_gamma, c->k[s]);
        }
        err = 0;
        for (i = 0; i < OCS_NX; i++) {
            double xn = c->d.x[i], e = 0, sc;
            for (s = 0; s < 4; s++) {
                xn += ocs_rw_b[s] * c->k[s][i];
                e += (ocs_rw_b[s] - ocs_rw_bhat[s]) * c->k[s][i];
            }
            c->xs[i] = xn;
            sc = atol * c->nominal[i] + rtol * fmax(fabs(c->d.x[i]), fabs(xn));
            err += (e / sc) * (e / sc);
        }
        err = sqrt(err / OCS_NX);
        if (!isfinite(err)) err = 1e10;
        fac = err > 0 ? 0.9 * pow(err, -1.0 / 3.0) : 5.0;
        if (fac > 5.0) fac = 5.0;
        if (fac < 0.2) fac = 0.2;
        if (err <= 1.0) {
            if (!ocs_all_finite(c->xs, OCS_NX, NULL)) {
                ocs_logf(c, OCS_ERROR, "logStatusError", "doStep: the state at t=%g is not finite", t + hs);
                return OCS_ERROR;
            }
            memcpy(c->d.x, c->xs, OCS_NX * sizeof(double));
            have_f0 = 0;
            t = last ? t_end : t + hs;
            c->d.n_steps += 1;
            h = (last && hs < h) ? fmax(h, hs * fac) : hs * fac;
            if (t < t_end && ocs_jacobian(c, c->d.x)) return OCS_ERROR;
        } else {
            c->d.n_rejected += 1;
            h = hs * (fac < 1.0 ? fac : 1.0);
            if (h < 1e-14 * fmax(1.0, fabs(t))) {
                ocs_logf(c, OCS_ERROR, "logStatusError", "doStep: step size %g too small at t=%g", h, t);
                return OCS_ERROR;
            }
        }
    }
    c->d.h_next = h;
    c->d.time = t_end;
    ocs_invalidate(c);
    return OCS_OK;
}

/* One communication step: checks, then the chosen integrator (solver.method) */
static int ocs_do_step(ocs_inst *c, double t0, double H) {
    const double t_end = t0 + H;
    if (ocs_check_time(c, "doStep", "currentCommunicationPoint", t0) != OCS_OK) return OCS_ERROR;
    if (!(H > 0) || !isfinite(H)) {
        if (H == 0) return OCS_OK;
        ocs_logf(c, OCS_ERROR, "logStatusError", "doStep: communication step size %g must be > 0", H);
        return OCS_ERROR;
    }
    if (!isfinite(t_end)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "doStep: the step ends at %g + %g, which is not finite", t0, H);
        return OCS_ERROR;
    }
    c->d.time = t0;
    ocs_invalidate(c);
    if (OCS_NX == 0) { c->d.time = t_end; return OCS_OK; }
    return (OCS_NS > 0 && c->d.solver[3] == 1) ? ocs_rosenbrock_w(c, t0, H) : ocs_dopri5(c, t0, H);
}

/* ---- FMU state: a heap copy of ocs_data; serialized as magic, token, data ---- */
#define OCS_MAGIC 0x3153434fu /* "OCS1" */

typedef struct {
    unsigned int magic;
    char token[40];
    ocs_data d;
} ocs_snapshot;

static ocs_snapshot *ocs_snapshot_take(ocs_inst *c, ocs_snapshot *reuse) {
    ocs_snapshot *s = reuse ? reuse : (ocs_snapshot *)calloc(1, sizeof(ocs_snapshot));
    if (!s) return NULL;
    s->magic = OCS_MAGIC;
    snprintf(s->token, sizeof s->token, "%s", OCS_TOKEN);
    s->d = c->d;
    return s;
}

/* A state this FMU could have taken: its token, a known mode, and finite
 * time, states, inputs, parameters, solver settings and (where marked valid)
 * derivatives and outputs.  Guards restoring from a corrupted or forged
 * serialized state. */
static int ocs_snapshot_ok(const ocs_snapshot *s) {
    const ocs_data *d;
    if (!s || s->magic != OCS_MAGIC || strncmp(s->token, OCS_TOKEN, sizeof s->token - 1) != 0) return 0;
    d = &s->d;
    if (d->mode < OCS_MODE_INSTANTIATED || d->mode > OCS_MODE_ERROR) return 0;
    if (!isfinite(d->time) || !isfinite(d->h_next)) return 0;
    if (!ocs_all_finite(d->x, OCS_NX, NULL) || !ocs_all_finite(d->u, OCS_NU, NULL) ||
        !ocs_all_finite(d->p, OCS_NP, NULL) || !ocs_all_finite(d->solver, 4, NULL))
        return 0;
    if (d->dx_valid && !ocs_all_finite(d->dx, OCS_NX, NULL)) return 0;
    if (d->y_valid && !ocs_all_finite(d->y, OCS_NY, NULL)) return 0;
    return 1;
}

static int ocs_snapshot_restore(ocs_inst *c, const ocs_snapshot *s) {
    if (!ocs_snapshot_ok(s)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "set FMU state: not a state of this FMU");
        return OCS_ERROR;
    }
    c->d = s->d;
    return OCS_OK;
}

#endif
