/* octocosim FMI 3.0 wrapper (model exchange and co-simulation).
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
#include "fmi3Functions.h"

#define C ((ocs_inst *)instance)

static void ocs_fmi3_log(ocs_inst *c, int status, const char *category, const char *message) {
    fmi3LogMessageCallback f = (fmi3LogMessageCallback)c->callback_fn;
    if (f) f(c->env, (fmi3Status)status, category, message);
}

static fmi3Status ocs_status(ocs_inst *c, int st) {
    if (st >= OCS_ERROR) c->d.mode = OCS_MODE_ERROR;
    return (fmi3Status)st;
}

static int ocs_usable(ocs_inst *c, const char *fn) {
    if (!c) return 0;
    if (c->d.mode == OCS_MODE_ERROR) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "%s: the instance is in the error state", fn);
        return 0;
    }
    return 1;
}

static fmi3Status ocs_unsupported(fmi3Instance instance, const char *fn) {
    if (!instance) return fmi3Error;
    ocs_logf(C, OCS_ERROR, "logStatusError", "%s is not supported by this FMU", fn);
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)nCategories;
    (void)categories;
    if (!instance) return fmi3Error;
    C->logging_on = loggingOn != 0;
    return fmi3OK;
}

static fmi3Instance ocs_instantiate(fmi3String instanceName, fmi3String token, fmi3Boolean loggingOn,
                                    fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage, int is_cs) {
    ocs_inst *c = ocs_new(instanceName, is_cs, NULL);
    if (!c) return NULL;
    c->log = ocs_fmi3_log;
    c->callback_fn = (void (*)(void))logMessage;
    c->env = env;
    c->logging_on = loggingOn != 0;
    if (!token || strcmp(token, OCS_TOKEN) != 0) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "instantiate: instantiation token %s does not match this binary (%s)",
                 token ? token : "(null)", OCS_TOKEN);
        free(c);
        return NULL;
    }
    if (is_cs != (OCS_IS_CS != 0)) {
        ocs_logf(c, OCS_ERROR, "logStatusError", "instantiate: this FMU supports %s only",
                 OCS_IS_CS ? "co-simulation" : "model exchange");
        free(c);
        return NULL;
    }
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    return ocs_instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage, 0);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath;
    (void)visible;
    (void)eventModeUsed;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    return ocs_instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage, 1);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "scheduled execution is not supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (instance) free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    if (!ocs_usable(C, "fmi3EnterInitializationMode")) return fmi3Error;
    if (ocs_setup_experiment(C, "fmi3EnterInitializationMode", toleranceDefined, tolerance, startTime,
                             stopTimeDefined, stopTime) != OCS_OK)
        return ocs_status(C, OCS_ERROR);
    C->d.mode = OCS_MODE_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    if (!ocs_usable(C, "fmi3ExitInitializationMode")) return fmi3Error;
    if (ocs_check_ready(C) != OCS_OK) return ocs_status(C, OCS_ERROR);
    C->d.mode = C->is_cs ? OCS_MODE_CONTINUOUS : OCS_MODE_EVENT;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    if (!ocs_usable(C, "fmi3EnterEventMode")) return fmi3Error;
    C->d.mode = OCS_MODE_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    if (!instance) return fmi3Error;
    C->d.mode = OCS_MODE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    if (!instance) return fmi3Error;
    ocs_reset(C);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    size_t i;
    int st;
    if (!ocs_usable(C, "fmi3GetFloat64")) return fmi3Error;
    if (nValues < nValueReferences) return ocs_unsupported(instance, "fmi3GetFloat64 with nValues < nValueReferences");
    for (i = 0; i < nValueReferences; i++)
        if ((st = ocs_get_real(C, valueReferences[i], &values[i])) != OCS_OK) return ocs_status(C, st);
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    size_t i;
    int st;
    if (!ocs_usable(C, "fmi3SetFloat64")) return fmi3Error;
    if (nValues < nValueReferences) return ocs_unsupported(instance, "fmi3SetFloat64 with nValues < nValueReferences");
    for (i = 0; i < nValueReferences; i++)
        if ((st = ocs_set_real(C, valueReferences[i], values[i])) != OCS_OK) return ocs_status(C, st);
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues) {
    size_t i;
    int st, v;
    if (!ocs_usable(C, "fmi3GetInt32")) return fmi3Error;
    if (nValues < nValueReferences) return ocs_unsupported(instance, "fmi3GetInt32 with nValues < nValueReferences");
    for (i = 0; i < nValueReferences; i++) {
        if ((st = ocs_get_int(C, valueReferences[i], &v)) != OCS_OK) return ocs_status(C, st);
        values[i] = v;
    }
    return fmi3OK;
}

/* The model has only Float64 and Int32 variables: every other getter or
 * setter is valid only for an empty list. */
#define OCS_NO_VARS(fn, T, CONST)                                                                              \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                  CONST T values[], size_t nValues) {                                                         \
        (void)valueReferences;                                                                                \
        (void)values;                                                                                         \
        (void)nValues;                                                                                        \
        if (!instance) return fmi3Error;                                                                      \
        if (nValueReferences == 0) return fmi3OK;                                                             \
        return ocs_unsupported(instance, #fn);                                                                \
    }

OCS_NO_VARS(fmi3GetFloat32, fmi3Float32, )
OCS_NO_VARS(fmi3GetInt8, fmi3Int8, )
OCS_NO_VARS(fmi3GetUInt8, fmi3UInt8, )
OCS_NO_VARS(fmi3GetInt16, fmi3Int16, )
OCS_NO_VARS(fmi3GetUInt16, fmi3UInt16, )
OCS_NO_VARS(fmi3GetUInt32, fmi3UInt32, )
OCS_NO_VARS(fmi3GetInt64, fmi3Int64, )
OCS_NO_VARS(fmi3GetUInt64, fmi3UInt64, )
OCS_NO_VARS(fmi3GetBoolean, fmi3Boolean, )
OCS_NO_VARS(fmi3GetString, fmi3String, )
OCS_NO_VARS(fmi3SetFloat32, fmi3Float32, const)
OCS_NO_VARS(fmi3SetInt8, fmi3Int8, const)
OCS_NO_VARS(fmi3SetUInt8, fmi3UInt8, const)
OCS_NO_VARS(fmi3SetInt16, fmi3Int16, const)
OCS_NO_VARS(fmi3SetUInt16, fmi3UInt16, const)
OCS_NO_VARS(fmi3SetInt32, fmi3Int32, const)
OCS_NO_VARS(fmi3SetUInt32, fmi3UInt32, const)
OCS_NO_VARS(fmi3SetInt64, fmi3Int64, const)
OCS_NO_VARS(fmi3SetUInt64, fmi3UInt64, const)
OCS_NO_VARS(fmi3SetBoolean, fmi3Boolean, const)
OCS_NO_VARS(fmi3SetString, fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    if (!instance) return fmi3Error;
    return nValueReferences == 0 ? fmi3OK : ocs_unsupported(instance, "fmi3GetBinary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    if (!instance) return fmi3Error;
    return nValueReferences == 0 ? fmi3OK : ocs_unsupported(instance, "fmi3SetBinary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    (void)valueReferences;
    (void)values;
    if (!instance) return fmi3Error;
    return nValueReferences == 0 ? fmi3OK : ocs_unsupported(instance, "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    (void)valueReferences;
    (void)values;
    if (!instance) return fmi3Error;
    return nValueReferences == 0 ? fmi3OK : ocs_unsupported(instance, "fmi3SetClock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    return ocs_unsupported(instance, "fmi3GetNumberOfVariableDependencies (see modelDescription.xml)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return ocs_unsupported(instance, "fmi3GetVariableDependencies (see modelDescription.xml)");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    ocs_snapshot *s;
    if (!instance || !FMUState) return fmi3Error;
    s = ocs_snapshot_take(C, (ocs_snapshot *)*FMUState);
    if (!s) return ocs_unsupported(instance, "fmi3GetFMUState (out of memory)");
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    if (!instance) return fmi3Error;
    return (fmi3Status)ocs_snapshot_restore(C, (const ocs_snapshot *)FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    (void)instance;
    if (FMUState && *FMUState) {
        free(*FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    (void)instance;
    (void)FMUState;
    *size = sizeof(ocs_snapshot);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    if (!instance || !FMUState) return fmi3Error;
    if (size < sizeof(ocs_snapshot)) return ocs_unsupported(instance, "fmi3SerializeFMUState into a short buffer");
    memcpy(serializedState, FMUState, sizeof(ocs_snapshot));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    ocs_snapshot *s;
    if (!instance || !FMUState) return fmi3Error;
    s = (ocs_snapshot *)calloc(1, sizeof(ocs_snapshot));
    if (!s) return fmi3Error;
    if (size == sizeof(ocs_snapshot)) memcpy(s, serializedState, sizeof(ocs_snapshot));
    if (size != sizeof(ocs_snapshot) || !ocs_snapshot_ok(s)) {
        free(s);
        return ocs_unsupported(instance, "fmi3DeserializeFMUState of data not from this FMU");
    }
    if (*FMUState) {
        memcpy(*FMUState, s, sizeof(ocs_snapshot));
        free(s);
    } else {
        *FMUState = s;
    }
    return fmi3OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return ocs_unsupported(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return ocs_unsupported(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return ocs_unsupported(instance, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return ocs_unsupported(instance, "fmi3ExitConfigurationMode");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    (void)qualifiers;
    return ocs_unsupported(instance, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return ocs_unsupported(instance, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return ocs_unsupported(instance, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return ocs_unsupported(instance, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    return ocs_unsupported(instance, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return ocs_unsupported(instance, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return ocs_unsupported(instance, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return ocs_unsupported(instance, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    if (!ocs_usable(C, "fmi3EvaluateDiscreteStates")) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    if (!ocs_usable(C, "fmi3UpdateDiscreteStates")) return fmi3Error;
    /* the model has no discrete states and no events */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0;
    return fmi3OK;
}

/* ---- model exchange ---- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    if (!ocs_usable(C, "fmi3EnterContinuousTimeMode")) return fmi3Error;
    C->d.mode = OCS_MODE_CONTINUOUS;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!ocs_usable(C, "fmi3CompletedIntegratorStep")) return fmi3Error;
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    if (!ocs_usable(C, "fmi3SetTime")) return fmi3Error;
    if (ocs_check_time(C, "fmi3SetTime", "time", time) != OCS_OK) return ocs_status(C, OCS_ERROR);
    C->d.time = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    if (!ocs_usable(C, "fmi3SetContinuousStates")) return fmi3Error;
    return ocs_status(C, ocs_set_continuous_states(C, continuousStates, nContinuousStates));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    int st;
    if (!ocs_usable(C, "fmi3GetContinuousStateDerivatives")) return fmi3Error;
    if (nContinuousStates != OCS_NX) return ocs_status(C, ocs_unsupported(instance, "derivatives of a wrong count"));
    if ((st = ocs_update_dx(C)) != OCS_OK) return ocs_status(C, st);
    memcpy(derivatives, C->d.dx, nContinuousStates * sizeof(double));
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators;
    if (!instance) return fmi3Error;
    return nEventIndicators == 0 ? fmi3OK : ocs_unsupported(instance, "event indicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    if (!ocs_usable(C, "fmi3GetContinuousStates")) return fmi3Error;
    if (nContinuousStates != OCS_NX) return ocs_status(C, ocs_unsupported(instance, "states of a wrong count"));
    memcpy(continuousStates, C->d.x, nContinuousStates * sizeof(double));
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    size_t i;
    if (!ocs_usable(C, "fmi3GetNominalsOfContinuousStates")) return fmi3Error;
    if (ocs_update_nominal(C)) return fmi3Error;
    for (i = 0; i < nContinuousStates && i < (size_t)OCS_NX; i++) nominals[i] = C->nominal[i];
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    if (!instance) return fmi3Error;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    if (!instance) return fmi3Error;
    *nContinuousStates = OCS_NX;
    return fmi3OK;
}

/* ---- co-simulation ---- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    if (!ocs_usable(C, "fmi3EnterStepMode")) return fmi3Error;
    C->d.mode = OCS_MODE_CONTINUOUS;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)valueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    if (!instance) return fmi3Error;
    return nValueReferences == 0 ? fmi3OK : ocs_unsupported(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    int st;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!ocs_usable(C, "fmi3DoStep")) return fmi3Error;
    if (C->d.mode != OCS_MODE_CONTINUOUS) {
        ocs_logf(C, OCS_ERROR, "logStatusError", "fmi3DoStep: called outside step mode");
        return fmi3Error;
    }
    st = ocs_do_step(C, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = C->d.time;
    return ocs_status(C, st);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return ocs_unsupported(instance, "fmi3ActivateModelPartition");
}
