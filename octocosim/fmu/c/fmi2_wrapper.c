/* octocosim FMI 2.0 wrapper (model exchange and co-simulation).
 *
 * One translation unit: configuration, CasADi code and the core are
 * included here, so building needs only this file and the FMI headers in
 * the same directory.  (octocosim's own binaries define OCS_FUNCTIONS_LINKED
 * and link ocs_functions.c compiled once per model instead: see ocs_core.h.) */
#include "ocs_config.h"
#ifndef OCS_FUNCTIONS_LINKED
#define CASADI_SYMBOL_EXPORT static
#include "ocs_functions.c"
#endif
#include "ocs_core.h"
#include "fmi2Functions.h"

#define C ((ocs_inst *)c)

static void ocs_fmi2_log(ocs_inst *c, int status, const char *category, const char *message) {
    const fmi2CallbackFunctions *f = (const fmi2CallbackFunctions *)c->callback;
    char escaped[1024];
    size_t i, j = 0;
    /* the logger takes a printf format: pass the text with '%' doubled and no
     * arguments, so loggers that do not format print it right too */
    for (i = 0; message[i] && j + 2 < sizeof escaped; i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = 0;
    if (f && f->logger) f->logger(f->componentEnvironment, c->name, (fmi2Status)status, category, escaped);
}

static fmi2Status ocs_status(ocs_inst *c, int st) {
    if (st >= OCS_ERROR) c->d.mode = OCS_MODE_ERROR;
    return (fmi2Status)st;
}

static int ocs_usable(ocs_inst *c, const char *fn) {
    if (!c) return 0;
    if (c->d.mode == OCS_MODE_ERROR) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "%s: the instance is in the error state", fn);
        return 0;
    }
    return 1;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    if (!c) return fmi2Error;
    C->logging_on = loggingOn != 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    ocs_inst *c;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->logger) return NULL;
    c = ocs_new(instanceName, fmuType == fmi2CoSimulation, NULL);
    if (!c) return NULL;
    c->log = ocs_fmi2_log;
    c->callback = (void *)functions;
    c->logging_on = loggingOn != 0;
    if (!fmuGUID || strcmp(fmuGUID, OCS_TOKEN) != 0) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "fmi2Instantiate: GUID %s does not match this binary (%s)",
                 fmuGUID ? fmuGUID : "(null)", OCS_TOKEN);
        free(c);
        return NULL;
    }
    if ((fmuType == fmi2CoSimulation) != (OCS_IS_CS != 0)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "fmi2Instantiate: this FMU supports %s only",
                 OCS_IS_CS ? "co-simulation" : "model exchange");
        free(c);
        return NULL;
    }
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c) free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    if (!ocs_usable(C, "fmi2SetupExperiment")) return fmi2Error;
    return ocs_status(C, ocs_setup_experiment(C, "fmi2SetupExperiment", toleranceDefined, tolerance, startTime,
                                              stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (!ocs_usable(C, "fmi2EnterInitializationMode")) return fmi2Error;
    C->d.mode = OCS_MODE_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    if (!ocs_usable(C, "fmi2ExitInitializationMode")) return fmi2Error;
    if (ocs_check_ready(C) != OCS_OK) return ocs_status(C, OCS_ERROR);
    C->d.mode = C->is_cs ? OCS_MODE_CONTINUOUS : OCS_MODE_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if (!c) return fmi2Error;
    C->d.mode = OCS_MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    if (!c) return fmi2Error;
    ocs_reset(C);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t i;
    int st;
    if (!ocs_usable(C, "fmi2GetReal")) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if ((st = ocs_get_real(C, vr[i], &value[i])) != OCS_OK) return ocs_status(C, st);
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    size_t i;
    int st;
    if (!ocs_usable(C, "fmi2GetInteger")) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if ((st = ocs_get_int(C, vr[i], &value[i])) != OCS_OK) return ocs_status(C, st);
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    ocs_logf(C, OCS_ERROR, "logStatusError", "fmi2GetBoolean: the model has no Boolean variables");
    return fmi2Error;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr;
    (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    ocs_logf(C, OCS_ERROR, "logStatusError", "fmi2GetString: the model has no String variables");
    return fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    size_t i;
    int st;
    if (!ocs_usable(C, "fmi2SetReal")) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if ((st = ocs_set_real(C, vr[i], value[i])) != OCS_OK) return ocs_status(C, st);
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr;
    (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    ocs_logf(C, OCS_ERROR, "logStatusError", "fmi2SetInteger: the integer variables are constants");
    return fmi2Error;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    ocs_logf(C, OCS_ERROR, "logStatusError", "fmi2SetBoolean: the model has no Boolean variables");
    return fmi2Error;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr;
    (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    ocs_logf(C, OCS_ERROR, "logStatusError", "fmi2SetString: the model has no String variables");
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ocs_snapshot *s;
    if (!c || !FMUstate) return fmi2Error;
    s = ocs_snapshot_take(C, (ocs_snapshot *)*FMUstate);
    if (!s) {
        ocs_logf(C, OCS_ERROR, "logStatusError", "fmi2GetFMUstate: out of memory");
        return fmi2Error;
    }
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    if (!c) return fmi2Error;
    return (fmi2Status)ocs_snapshot_restore(C, (const ocs_snapshot *)FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    (void)c;
    if (FMUstate && *FMUstate) {
        free(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)c;
    (void)FMUstate;
    *size = sizeof(ocs_snapshot);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    if (!c || !FMUstate) return fmi2Error;
    if (size < sizeof(ocs_snapshot)) {
        ocs_logf(C, OCS_ERROR, "logStatusError", "fmi2SerializeFMUstate: buffer of %d bytes, need %d", (int)size,
                 (int)sizeof(ocs_snapshot));
        return fmi2Error;
    }
    memcpy(serializedState, FMUstate, sizeof(ocs_snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    ocs_snapshot *s;
    if (!c || !FMUstate) return fmi2Error;
    s = (ocs_snapshot *)calloc(1, sizeof(ocs_snapshot));
    if (!s) return fmi2Error;
    if (size == sizeof(ocs_snapshot)) memcpy(s, serializedState, sizeof(ocs_snapshot));
    if (size != sizeof(ocs_snapshot) || !ocs_snapshot_ok(s)) {
        free(s);
        ocs_logf(C, OCS_ERROR, "logStatusError", "fmi2DeSerializeFMUstate: not a serialized state of this FMU");
        return fmi2Error;
    }
    if (*FMUstate) {
        memcpy(*FMUstate, s, sizeof(ocs_snapshot));
        free(s);
    } else {
        *FMUstate = s;
    }
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    if (!c) return fmi2Error;
    ocs_logf(C, OCS_ERROR, "logStatusError", "fmi2GetDirectionalDerivative is not provided");
    return fmi2Error;
}

/* ---- model exchange ---- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    if (!ocs_usable(C, "fmi2EnterEventMode")) return fmi2Error;
    C->d.mode = OCS_MODE_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    if (!ocs_usable(C, "fmi2NewDiscreteStates")) return fmi2Error;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    if (!ocs_usable(C, "fmi2EnterContinuousTimeMode")) return fmi2Error;
    C->d.mode = OCS_MODE_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!ocs_usable(C, "fmi2CompletedIntegratorStep")) return fmi2Error;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    if (!ocs_usable(C, "fmi2SetTime")) return fmi2Error;
    if (ocs_check_time(C, "fmi2SetTime", "time", time) != OCS_OK) return ocs_status(C, OCS_ERROR);
    C->d.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    if (!ocs_usable(C, "fmi2SetContinuousStates")) return fmi2Error;
    return ocs_status(C, ocs_set_continuous_states(C, x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    int st;
    if (!ocs_usable(C, "fmi2GetDerivatives")) return fmi2Error;
    if (nx != OCS_NX) {
        ocs_logf(C, OCS_ERROR, "logStatusError", "fmi2GetDerivatives: nx=%d, the model has %d", (int)nx, OCS_NX);
        return ocs_status(C, OCS_ERROR);
    }
    if ((st = ocs_update_dx(C)) != OCS_OK) return ocs_status(C, st);
    memcpy(derivatives, C->d.dx, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    if (!c) return fmi2Error;
    return ni == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    if (!ocs_usable(C, "fmi2GetContinuousStates")) return fmi2Error;
    if (nx != OCS_NX) return ocs_status(C, OCS_ERROR);
    memcpy(x, C->d.x, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    size_t i;
    if (!ocs_usable(C, "fmi2GetNominalsOfContinuousStates")) return fmi2Error;
    if (ocs_update_nominal(C)) return fmi2Error;
    for (i = 0; i < nx && i < (size_t)OCS_NX; i++) x_nominal[i] = C->nominal[i];
    return fmi2OK;
}

/* ---- co-simulation ---- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    ocs_logf(C, OCS_ERROR, "logStatusError", "fmi2SetRealInputDerivatives: inputs are held constant over a step");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    ocs_logf(C, OCS_ERROR, "logStatusError", "fmi2GetRealOutputDerivatives is not provided");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!ocs_usable(C, "fmi2DoStep")) return fmi2Error;
    if (C->d.mode != OCS_MODE_CONTINUOUS) {
        ocs_logf(C, OCS_ERROR, "logStatusError", "fmi2DoStep: called outside step mode");
        return fmi2Error;
    }
    return ocs_status(C, ocs_do_step(C, currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    (void)c;
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)c;
    (void)s;
    *value = fmi2OK;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (!c) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = C->d.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)c;
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}
