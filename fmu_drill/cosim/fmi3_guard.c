/* FMI 3.0 co-simulation status guard around pythonfmu3's export library (docs/fmi.md,
 * "FMI 3.0"). The FMI 3.0 twin of fmi2_guard.c, without its fast path.
 *
 * pythonfmu3 0.3.4's C++ layer returns fmi3OK from every call but fmi3DoStep unless Python
 * raises; a Python exception becomes fmi3Fatal and releases the slave's Python objects while
 * keeping the dangling pointers (the next call is a use after free); 34 functions (the types
 * Float32, Int8, Int16, UInt8, UInt16, UInt32, Binary, clocks, intervals, shifts, variable
 * dependencies, model partitions, and fmi3InstantiateScheduledExecution) throw a C++ exception
 * out of an extern "C" function: std::terminate, the host process aborts. This library is the
 * FMU's binary; pythonfmu3's library sits beside it as <modelIdentifier>_pythonfmu3.so and:
 *
 * 1. forwards the functions a co-simulation FMU of this package implements; the status of a
 *    call is at least the worst status the slave logged during it (the slave refuses a wrong
 *    call by logging it with status error: the call returns fmi3Error). The host's logger gets
 *    every message (pythonfmu3 calls it for every message, whatever loggingOn says), and a
 *    NULL logger is allowed (pythonfmu3 would call it);
 * 2. refuses every other function with fmi3Error and a logged message, without calling the
 *    core: the types above, Model Exchange and Scheduled Execution, event mode, directional
 *    and adjoint derivatives, output derivatives. Those functions are defined with the
 *    instance as their only parameter: under the x86-64 System V calling convention (the only
 *    platform this guard is built for) the caller's further arguments are ignored;
 * 3. if the core ever returns fmi3Fatal, the instance is broken: every later call returns
 *    fmi3Error without touching the core, fmi3FreeInstance frees only this wrapper;
 * 4. resets pythonfmu3's Python state at exit before the library's static destructors run
 *    (the same teardown order problem as pythonfmu 0.7's; see fmi2_guard.c).
 *
 * Plain C, no Python API, no dependency but libdl.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi3Instance;
typedef void* fmi3InstanceEnvironment;
typedef void* fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef double fmi3Float64;
typedef int32_t fmi3Int32;
typedef int64_t fmi3Int64;
typedef uint64_t fmi3UInt64;
typedef bool fmi3Boolean;
typedef const char* fmi3String;
typedef uint8_t fmi3Byte;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String,
                                       fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean*, fmi3Float64*);

#define EXPORT __attribute__((visibility("default")))

typedef struct {
    void* core;                       /* pythonfmu3's instance */
    fmi3InstanceEnvironment env;      /* the host's */
    fmi3LogMessageCallback log;       /* the host's (may be NULL) */
    int broken;                       /* the core returned fmi3Fatal: never call it again */
} Guard;

/* worst status logged during the current call on this thread */
static __thread int worst;

/* ---- the core library ---------------------------------------------------------------- */
#define CORE_FUNCTIONS(X) \
    X(const char*, fmi3GetVersion, (void)) \
    X(fmi3Instance, fmi3InstantiateCoSimulation, (fmi3String, fmi3String, fmi3String, \
      fmi3Boolean, fmi3Boolean, fmi3Boolean, fmi3Boolean, const fmi3ValueReference*, size_t, \
      fmi3InstanceEnvironment, fmi3LogMessageCallback, fmi3IntermediateUpdateCallback)) \
    X(void, fmi3FreeInstance, (fmi3Instance)) \
    X(fmi3Status, fmi3SetDebugLogging, (fmi3Instance, fmi3Boolean, size_t, const fmi3String*)) \
    X(fmi3Status, fmi3EnterInitializationMode, (fmi3Instance, fmi3Boolean, fmi3Float64, \
      fmi3Float64, fmi3Boolean, fmi3Float64)) \
    X(fmi3Status, fmi3ExitInitializationMode, (fmi3Instance)) \
    X(fmi3Status, fmi3EnterConfigurationMode, (fmi3Instance)) \
    X(fmi3Status, fmi3ExitConfigurationMode, (fmi3Instance)) \
    X(fmi3Status, fmi3EnterStepMode, (fmi3Instance)) \
    X(fmi3Status, fmi3Terminate, (fmi3Instance)) \
    X(fmi3Status, fmi3Reset, (fmi3Instance)) \
    X(fmi3Status, fmi3GetFloat64, (fmi3Instance, const fmi3ValueReference*, size_t, \
      fmi3Float64*, size_t)) \
    X(fmi3Status, fmi3GetInt32, (fmi3Instance, const fmi3ValueReference*, size_t, \
      fmi3Int32*, size_t)) \
    X(fmi3Status, fmi3GetInt64, (fmi3Instance, const fmi3ValueReference*, size_t, \
      fmi3Int64*, size_t)) \
    X(fmi3Status, fmi3GetUInt64, (fmi3Instance, const fmi3ValueReference*, size_t, \
      fmi3UInt64*, size_t)) \
    X(fmi3Status, fmi3GetBoolean, (fmi3Instance, const fmi3ValueReference*, size_t, \
      fmi3Boolean*, size_t)) \
    X(fmi3Status, fmi3GetString, (fmi3Instance, const fmi3ValueReference*, size_t, \
      fmi3String*, size_t)) \
    X(fmi3Status, fmi3SetFloat64, (fmi3Instance, const fmi3ValueReference*, size_t, \
      const fmi3Float64*, size_t)) \
    X(fmi3Status, fmi3SetInt32, (fmi3Instance, const fmi3ValueReference*, size_t, \
      const fmi3Int32*, size_t)) \
    X(fmi3Status, fmi3SetInt64, (fmi3Instance, const fmi3ValueReference*, size_t, \
      const fmi3Int64*, size_t)) \
    X(fmi3Status, fmi3SetUInt64, (fmi3Instance, const fmi3ValueReference*, size_t, \
      const fmi3UInt64*, size_t)) \
    X(fmi3Status, fmi3SetBoolean, (fmi3Instance, const fmi3ValueReference*, size_t, \
      const fmi3Boolean*, size_t)) \
    X(fmi3Status, fmi3SetString, (fmi3Instance, const fmi3ValueReference*, size_t, \
      const fmi3String*, size_t)) \
    X(fmi3Status, fmi3GetFMUState, (fmi3Instance, fmi3FMUState*)) \
    X(fmi3Status, fmi3SetFMUState, (fmi3Instance, fmi3FMUState)) \
    X(fmi3Status, fmi3FreeFMUState, (fmi3Instance, fmi3FMUState*)) \
    X(fmi3Status, fmi3SerializedFMUStateSize, (fmi3Instance, fmi3FMUState, size_t*)) \
    X(fmi3Status, fmi3SerializeFMUState, (fmi3Instance, fmi3FMUState, fmi3Byte*, size_t)) \
    X(fmi3Status, fmi3DeserializeFMUState, (fmi3Instance, const fmi3Byte*, size_t, \
      fmi3FMUState*)) \
    X(fmi3Status, fmi3DoStep, (fmi3Instance, fmi3Float64, fmi3Float64, fmi3Boolean, \
      fmi3Boolean*, fmi3Boolean*, fmi3Boolean*, fmi3Float64*))

#define DECLARE(ret, name, args) static ret(*core_##name) args;
CORE_FUNCTIONS(DECLARE)

static pthread_once_t core_once = PTHREAD_ONCE_INIT;
static void* core_handle;
static char core_error[8192];
static void (*core_finalize)(void);

static void release_core_state(void)
{
    void (*f)(void) = core_finalize;
    core_finalize = NULL;
    if (f) f();
}

static void load_core(void)
{
    Dl_info info;
    if (!dladdr((void*)&load_core, &info) || !info.dli_fname) {
        snprintf(core_error, sizeof core_error, "fmi3 guard: cannot locate its own library");
        return;
    }
    char path[4096];
    size_t n = strlen(info.dli_fname);
    if (n < 3 || n + 16 > sizeof path || strcmp(info.dli_fname + n - 3, ".so") != 0) {
        snprintf(core_error, sizeof core_error, "fmi3 guard: unexpected name %s",
                 info.dli_fname);
        return;
    }
    memcpy(path, info.dli_fname, n - 3);
    strcpy(path + n - 3, "_pythonfmu3.so");
    core_handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!core_handle) {
        snprintf(core_error, sizeof core_error, "fmi3 guard: cannot load %s: %s", path,
                 dlerror());
        return;
    }
#define LOAD(ret, name, args) \
    core_##name = (ret(*) args)dlsym(core_handle, #name); \
    if (!core_##name) { \
        snprintf(core_error, sizeof core_error, "fmi3 guard: %s has no %s", path, #name); \
        dlclose(core_handle); \
        core_handle = NULL; \
        return; \
    }
    CORE_FUNCTIONS(LOAD)
    core_finalize = (void (*)(void))dlsym(core_handle, "finalizePythonInterpreter");
    if (core_finalize) atexit(release_core_state);
}

__attribute__((destructor)) static void unload_core(void)
{
    release_core_state();
    if (core_handle) dlclose(core_handle);
}

/* ---- logging ------------------------------------------------------------------------- */
static void say(const Guard* g, fmi3Status s, const char* msg)
{
    if (g && g->log) g->log(g->env, s, s >= fmi3Error ? "logStatusError" : "logAll", msg);
}

static void guard_logger(fmi3InstanceEnvironment env, fmi3Status s, fmi3String category,
                         fmi3String msg)
{
    Guard* g = (Guard*)env;
    if ((int)s > worst && s <= fmi3Fatal) worst = (int)s;
    if (g && g->log && msg) g->log(g->env, s == fmi3Fatal ? fmi3Error : s,
                                   category ? category : "", msg);
}

static fmi3Status refuse(Guard* g, const char* call, const char* why)
{
    char msg[512];
    snprintf(msg, sizeof msg, "%s refused: %s", call, why);
    say(g, fmi3Error, msg);
    return fmi3Error;
}

static fmi3Status finish(Guard* g, fmi3Status r)
{
    if (r == fmi3Fatal) {
        g->broken = 1;
        say(g, fmi3Error, "internal error in the FMU's Python slave: the instance is broken "
            "(every later call returns fmi3Error; free it)");
        return fmi3Error;
    }
    if (worst > (int)r) r = worst >= fmi3Error ? fmi3Error : (fmi3Status)worst;
    return r;
}

#define BROKEN "the instance is broken after an internal error; only fmi3FreeInstance " \
               "is allowed"
/* a forwarded call: refused on a broken instance, else the core's status raised to the worst
 * status logged during it */
#define FORWARD(name, ...) \
    Guard* g = (Guard*)c; \
    if (!g) return fmi3Error; \
    if (g->broken) return refuse(g, #name, BROKEN); \
    worst = fmi3OK; \
    return finish(g, core_##name(g->core, __VA_ARGS__));

/* ---- the functions ------------------------------------------------------------------- */
EXPORT const char* fmi3GetVersion(void) { return "3.0"; }

EXPORT fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference required[], size_t nRequired, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback intermediate)
{
    (void)intermediate;
    pthread_once(&core_once, load_core);
    Guard tmp = {NULL, env, log, 0};
    if (!core_handle) {
        say(&tmp, fmi3Fatal, core_error);
        return NULL;
    }
    if (eventModeUsed) {
        say(&tmp, fmi3Error, "fmi3InstantiateCoSimulation refused: this FMU has no event "
            "mode (hasEventMode is false)");
        return NULL;
    }
    if (nRequired) {
        say(&tmp, fmi3Error, "fmi3InstantiateCoSimulation refused: this FMU provides no "
            "intermediate update (providesIntermediateUpdate is false)");
        return NULL;
    }
    Guard* g = calloc(1, sizeof *g);
    if (!g) return NULL;
    g->env = env;
    g->log = log;
    worst = fmi3OK;
    g->core = core_fmi3InstantiateCoSimulation(name, token, resources, visible, loggingOn,
                                               false, earlyReturnAllowed, required, 0, g,
                                               guard_logger, NULL);
    if (!g->core) {
        free(g);
        return NULL;
    }
    return g;
}

EXPORT void fmi3FreeInstance(fmi3Instance c)
{
    Guard* g = (Guard*)c;
    if (!g) return;
    if (!g->broken) core_fmi3FreeInstance(g->core);
    free(g);
}

EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n,
                                      const fmi3String cats[])
{
    FORWARD(fmi3SetDebugLogging, on, n, cats)
}

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDef,
                                              fmi3Float64 tol, fmi3Float64 start,
                                              fmi3Boolean stopDef, fmi3Float64 stop)
{
    FORWARD(fmi3EnterInitializationMode, tolDef, tol, start, stopDef, stop)
}

#define UNARY(name) \
    EXPORT fmi3Status name(fmi3Instance c) \
    { \
        Guard* g = (Guard*)c; \
        if (!g) return fmi3Error; \
        if (g->broken) return refuse(g, #name, BROKEN); \
        worst = fmi3OK; \
        return finish(g, core_##name(g->core)); \
    }
UNARY(fmi3ExitInitializationMode)
UNARY(fmi3EnterConfigurationMode)
UNARY(fmi3ExitConfigurationMode)
UNARY(fmi3EnterStepMode)
UNARY(fmi3Terminate)
UNARY(fmi3Reset)

#define VALUES(T, CT) \
    EXPORT fmi3Status fmi3Get##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                                 CT values[], size_t n) \
    { \
        FORWARD(fmi3Get##T, vr, nvr, values, n) \
    } \
    EXPORT fmi3Status fmi3Set##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                                 const CT values[], size_t n) \
    { \
        FORWARD(fmi3Set##T, vr, nvr, values, n) \
    }
VALUES(Float64, fmi3Float64)
VALUES(Int32, fmi3Int32)
VALUES(Int64, fmi3Int64)
VALUES(UInt64, fmi3UInt64)
VALUES(Boolean, fmi3Boolean)
VALUES(String, fmi3String)

EXPORT fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState* s)
{
    FORWARD(fmi3GetFMUState, s)
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState s)
{
    FORWARD(fmi3SetFMUState, s)
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState* s)
{
    FORWARD(fmi3FreeFMUState, s)
}

EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState s, size_t* n)
{
    FORWARD(fmi3SerializedFMUStateSize, s, n)
}

EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState s, fmi3Byte b[],
                                        size_t n)
{
    FORWARD(fmi3SerializeFMUState, s, b, n)
}

EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte b[], size_t n,
                                          fmi3FMUState* s)
{
    FORWARD(fmi3DeserializeFMUState, b, n, s)
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h,
                             fmi3Boolean noSetPrior, fmi3Boolean* event,
                             fmi3Boolean* terminate, fmi3Boolean* early, fmi3Float64* last)
{
    fmi3Boolean e = false, te = false, er = false;
    fmi3Float64 l = t;
    Guard* g = (Guard*)c;
    if (!g) return fmi3Error;
    if (g->broken) return refuse(g, "fmi3DoStep", BROKEN);
    worst = fmi3OK;
    fmi3Status r = finish(g, core_fmi3DoStep(g->core, t, h, noSetPrior, &e, &te, &er, &l));
    if (event) *event = e;
    if (terminate) *terminate = te;
    if (early) *early = er;
    if (last) *last = l;
    return r;
}

/* ---- refused without calling the core ------------------------------------------------ */
#define NOT_HERE(name, why) \
    EXPORT fmi3Status name(fmi3Instance c) { return refuse((Guard*)c, #name, why); }
#define NO_TYPE(T) \
    NOT_HERE(fmi3Get##T, "this FMU has no " #T " variables") \
    NOT_HERE(fmi3Set##T, "this FMU has no " #T " variables")
NO_TYPE(Float32)
NO_TYPE(Int8)
NO_TYPE(Int16)
NO_TYPE(UInt8)
NO_TYPE(UInt16)
NO_TYPE(UInt32)
NO_TYPE(Binary)
NO_TYPE(Clock)
#define NO_CLOCKS "this FMU has no clocks"
NOT_HERE(fmi3GetIntervalDecimal, NO_CLOCKS)
NOT_HERE(fmi3GetIntervalFraction, NO_CLOCKS)
NOT_HERE(fmi3GetShiftDecimal, NO_CLOCKS)
NOT_HERE(fmi3GetShiftFraction, NO_CLOCKS)
NOT_HERE(fmi3SetIntervalDecimal, NO_CLOCKS)
NOT_HERE(fmi3SetIntervalFraction, NO_CLOCKS)
NOT_HERE(fmi3SetShiftDecimal, NO_CLOCKS)
NOT_HERE(fmi3SetShiftFraction, NO_CLOCKS)
NOT_HERE(fmi3ActivateModelPartition, "this FMU is not a scheduled-execution FMU")
NOT_HERE(fmi3EvaluateDiscreteStates, "this FMU has no event mode")
NOT_HERE(fmi3EnterEventMode, "this FMU has no event mode (hasEventMode is false)")
NOT_HERE(fmi3UpdateDiscreteStates, "this FMU has no event mode (hasEventMode is false)")
NOT_HERE(fmi3GetNumberOfVariableDependencies, "this FMU gives its dependencies in the model "
         "description only")
NOT_HERE(fmi3GetVariableDependencies, "this FMU gives its dependencies in the model "
         "description only")
NOT_HERE(fmi3GetDirectionalDerivative, "this FMU provides no directional derivatives "
         "(DrillBit exports its Jacobian as outputs)")
NOT_HERE(fmi3GetAdjointDerivative, "this FMU provides no adjoint derivatives")
NOT_HERE(fmi3GetOutputDerivatives, "this FMU provides no output derivatives "
         "(maxOutputDerivativeOrder 0)")
#define ME "this is a co-simulation FMU (no Model Exchange)"
NOT_HERE(fmi3EnterContinuousTimeMode, ME)
NOT_HERE(fmi3CompletedIntegratorStep, ME)
NOT_HERE(fmi3SetTime, ME)
NOT_HERE(fmi3SetContinuousStates, ME)
NOT_HERE(fmi3GetContinuousStateDerivatives, ME)
NOT_HERE(fmi3GetEventIndicators, ME)
NOT_HERE(fmi3GetContinuousStates, ME)
NOT_HERE(fmi3GetNominalsOfContinuousStates, ME)
NOT_HERE(fmi3GetNumberOfEventIndicators, ME)
NOT_HERE(fmi3GetNumberOfContinuousStates, ME)

EXPORT fmi3Instance fmi3InstantiateModelExchange(void) { return NULL; }
EXPORT fmi3Instance fmi3InstantiateScheduledExecution(void) { return NULL; }
