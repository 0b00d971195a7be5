/* octocosim's own C that calls FMUs: the FMI 2.0 / 3.0 real-variable and doStep calls, and the
 * checks the Python master makes around them (non-finite inputs and outputs refused, statuses worse
 * than Warning stop), shared by the compiled segment loop and the compiled model-exchange integrator.
 * Errors are recorded in the caller's seg_error and the call returns non-zero. */
#ifndef OCTO_FMU_CALLS_H
#define OCTO_FMU_CALLS_H

#include <math.h>
#include <stdbool.h>
#include <stddef.h>

typedef int (*octo_call)(const void *mem);
/* FMI 2.0 and 3.0 real/float64 access and doStep */
typedef int (*fmi2_set_real)(void *c, const unsigned int *vr, size_t n, const double *v);
typedef int (*fmi2_get_real)(void *c, const unsigned int *vr, size_t n, double *v);
typedef int (*fmi2_do_step)(void *c, double t, double h, int no_prior);
typedef int (*fmi3_set_f64)(void *c, const unsigned int *vr, size_t n, const double *v, size_t nv);
typedef int (*fmi3_get_f64)(void *c, const unsigned int *vr, size_t n, double *v, size_t nv);
typedef int (*fmi3_do_step)(void *c, double t, double h, bool no_set, bool *event, bool *terminate, bool *early,
                            double *last);

/* error kinds (for Python's message) */
enum { ERR_NONE = 0, ERR_INPUT_NONFINITE = 1, ERR_OUTPUT_NONFINITE = 2, ERR_STATUS_SET = 3, ERR_STATUS_STEP = 4,
       ERR_STATUS_GET = 5, ERR_CASADI = 6, ERR_STATUS_GET_STATE = 12, ERR_STATUS_SET_STATE = 13 };

typedef struct {
    void *comp;
    void *set_real, *get_real, *do_step;
    long long fmi, n_in, n_out, check_inputs;
    const unsigned int *in_vr, *out_vr;
    double *in, *out;
    double t;
} seg_fmu;

typedef struct {
    long long kind, fmu, index, status;
    double t;
} seg_error;

static int fmu_write(seg_error *e, seg_fmu *f, int which) {
    long long i;
    int st;
    if (f->n_in == 0) return 0;
    if (f->check_inputs) {
        for (i = 0; i < f->n_in; i++)
            if (!isfinite(f->in[i])) {
                e->kind = ERR_INPUT_NONFINITE; e->fmu = which; e->index = i; e->t = f->t;
                return 1;
            }
    }
    st = f->fmi == 2 ? ((fmi2_set_real)f->set_real)(f->comp, f->in_vr, (size_t)f->n_in, f->in)
                     : ((fmi3_set_f64)f->set_real)(f->comp, f->in_vr, (size_t)f->n_in, f->in, (size_t)f->n_in);
    if (st > 1) {
        e->kind = ERR_STATUS_SET; e->fmu = which; e->status = st; e->t = f->t;
        return 1;
    }
    return 0;
}

static int fmu_read(seg_error *e, seg_fmu *f, int which) {
    long long i;
    int st = f->fmi == 2 ? ((fmi2_get_real)f->get_real)(f->comp, f->out_vr, (size_t)f->n_out, f->out)
                         : ((fmi3_get_f64)f->get_real)(f->comp, f->out_vr, (size_t)f->n_out, f->out, (size_t)f->n_out);
    if (st > 1) {
        e->kind = ERR_STATUS_GET; e->fmu = which; e->status = st; e->t = f->t;
        return 1;
    }
    for (i = 0; i < f->n_out; i++)
        if (!isfinite(f->out[i])) {
            e->kind = ERR_OUTPUT_NONFINITE; e->fmu = which; e->index = i; e->t = f->t;
            return 1;
        }
    return 0;
}

/* doStep; `final` is noSetFMUStatePriorToCurrentPoint (0 when the master may set the state back and redo it) */
static int fmu_step_flag(seg_error *e, seg_fmu *f, int which, double h, int final) {
    int st;
    if (f->fmi == 2) {
        st = ((fmi2_do_step)f->do_step)(f->comp, f->t, h, final ? 1 : 0);
    } else {
        bool ev = false, term = false, early = false;
        double last = 0.0;
        st = ((fmi3_do_step)f->do_step)(f->comp, f->t, h, final ? true : false, &ev, &term, &early, &last);
    }
    if (st > 1) {
        e->kind = ERR_STATUS_STEP; e->fmu = which; e->status = st; e->t = f->t;
        return 1;
    }
    f->t += h;
    return fmu_read(e, f, which);
}

static int fmu_step(seg_error *e, seg_fmu *f, int which, double h) { return fmu_step_flag(e, f, which, h, 1); }

#endif
