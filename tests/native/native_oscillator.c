/* A native (C) FMI 2.0 co-simulation FMU for the master's tests: the same coupled
 * mass-spring oscillator as tests/fmus/cranesim_test_oscillator.py, so a system may mix
 * it with PythonFMU units and still have an analytic reference. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "fmi2Functions.h"

enum { VR_MASS, VR_K, VR_KC, VR_X0, VR_V0, VR_X_OTHER, VR_X, VR_V, N_REALS };
enum { VR_STEPS = 0 };

typedef struct {
    double r[N_REALS];
    int steps;
    int initialized;
    fmi2CallbackFunctions cb;
    char name[64];
} Osc;

static void log_error(Osc *o, const char *msg) {
    if (o->cb.logger) o->cb.logger(o->cb.componentEnvironment, o->name, fmi2Error, "logStatusError", "%s", msg);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    if (type != fmi2CoSimulation) return NULL;
    if (strcmp(guid, "{8c4e810f-3df3-4a00-8276-176fa3c9f000}") != 0) return NULL;
    Osc *o = calloc(1, sizeof(Osc));
    o->r[VR_MASS] = 1.0; o->r[VR_K] = 1.0;
    if (cb) o->cb = *cb;
    strncpy(o->name, name ? name : "native", sizeof(o->name) - 1);
    return o;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef,
                               fmi2Real stop) { return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Osc *o = c; o->r[VR_X] = o->r[VR_X0]; o->r[VR_V] = o->r[VR_V0]; o->initialized = 1; return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    Osc *o = c; memset(o->r, 0, sizeof(o->r)); o->r[VR_MASS] = 1.0; o->r[VR_K] = 1.0; o->steps = 0; return fmi2OK;
}
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Osc *o = c;
    for (size_t i = 0; i < n; i++) { if (vr[i] >= N_REALS) { log_error(o, "bad value reference"); return fmi2Error; } v[i] = o->r[vr[i]]; }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Osc *o = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_REALS || vr[i] == VR_X || vr[i] == VR_V) { log_error(o, "cannot set"); return fmi2Error; }
        o->r[vr[i]] = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Osc *o = c;
    for (size_t i = 0; i < n; i++) { if (vr[i] != VR_STEPS) return fmi2Error; v[i] = o->steps; }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) { return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Osc *o = c;
    if (!(h > 0)) { log_error(o, "step size must be positive"); return fmi2Error; }
#ifdef CRANESIM_TEST_HANG_AT_STEP
    /* a native unit that never returns (tests/test_hung_native.py): pause() returns after each
       signal handler, and the loop goes on in C, where no Python handler runs */
    if (o->steps >= CRANESIM_TEST_HANG_AT_STEP) for (;;) pause();
#endif
    double k_eff = o->r[VR_K] + o->r[VR_KC];
    double x_eq = o->r[VR_KC] * o->r[VR_X_OTHER] / k_eff;
    double w = sqrt(k_eff / o->r[VR_MASS]);
    double cw = cos(w * h), sw = sin(w * h), dx = o->r[VR_X] - x_eq, v = o->r[VR_V];
    o->r[VR_X] = x_eq + dx * cw + v / w * sw;
    o->r[VR_V] = -dx * w * sw + v * cw;
    o->steps++;
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) { return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) { return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { return fmi2Discard; }
