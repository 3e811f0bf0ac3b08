/* FMI 2.0 co-simulation status guard around pythonfmu's export library (docs/fmi.md, "Errors").
 *
 * pythonfmu 0.7's C++ layer returns fmi2OK from every call unless Python raises; a Python
 * exception becomes fmi2Fatal and the wrapper releases the slave's Python objects but keeps the
 * dangling pointers, so the next call (terminate, freeInstance) is a use after free: the host
 * crashes. fmi2Error is unreachable from Python. This library is the FMU's binary; pythonfmu's
 * library sits beside it as <modelIdentifier>_pythonfmu.so and every FMI call is forwarded to
 * it, with three changes:
 *
 * 1. The status of a call is at least the worst status the slave logged during it: the slave
 *    reports a refused call by logging it with status error (or warning, discard) and the call
 *    returns fmi2Error (fmi2Warning, fmi2Discard). The core is always instantiated with logging
 *    on so that those messages reach this library; they are passed on to the host when the host
 *    asked for logging (categories of fmi2SetDebugLogging honoured), warnings and errors always.
 *    A '%' in a message is escaped: the FMI logger takes a format string.
 * 2. If the core ever returns fmi2Fatal (a Python exception that escaped the slave), the
 *    instance is marked broken: every later call returns fmi2Error without touching the core,
 *    and fmi2FreeInstance frees only this wrapper (the core's objects are already released;
 *    freeing them again is what crashed the host). The fatal call itself returns fmi2Error.
 * 3. Fast path for values (docs/fmi.md, "Where the time goes"): the project's Python slave
 *    keeps every variable's value in one array of doubles and, while pythonfmu's
 *    fmi2Instantiate (or fmi2Reset) creates it, registers that array with this library
 *    (fmu_drill_guard_attach, called through ctypes on this already-loaded library, keyed to
 *    the instance being created on this thread), together with each variable's type and
 *    kind and each input's range, and the slave's FMI state and pending refused inputs,
 *    which it keeps up to date, and a Python function for the steps it accepts (see fmi2DoStep).
 *    fmi2GetReal/GetInteger/GetBoolean of declared, not lazily
 *    computed variables of that type, and fmi2SetReal of inputs in step mode with every
 *    value in range while no refused input is pending, are then served here from the array,
 *    without entering Python. Every other call (an unknown value reference, a wrong type, an
 *    output or a fixed parameter set, a value out of range or NaN, another state, a lazily
 *    computed output) goes to the slave exactly as before, which refuses it with its logged
 *    message or records the refused input for the next doStep: the fast path only serves
 *    calls the slave would accept without a message, with the same result.
 * 4. Nothing else: values, states and step results are the core's.
 *
 * Plain C, no Python API, no dependency but libdl.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated }
    fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef void* (*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void*);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))
#define MAX_CATEGORIES 16

/* the slave's value array (fast path, see 3. above); layout shared with fmu_drill/fmi/slave.py */
enum { K_REAL = 0, K_INTEGER = 1, K_BOOLEAN = 2, K_TYPE = 3, K_INPUT = 4, K_LAZY = 8 };
enum { C_MODE, C_NBAD, C_FAST_GETS, C_FAST_SETS, C_FAST_STEPS, C_SIZE = 8 };
enum { MODE_STEP = 2 };
#define FAST_VERSION 2
#define STEP_FLUSH 16            /* fast doStep: the slave logged messages during the step */
typedef int (*fast_step_fn)(double, double);
typedef struct {
    double* val;                 /* n values (Integer and Boolean as doubles) */
    const int* kind;             /* n codes: K_REAL/K_INTEGER/K_BOOLEAN | K_INPUT | K_LAZY */
    const double* lo;            /* n closed input ranges (finite bounds: NaN and inf fail) */
    const double* hi;
    long long* ctl;              /* C_SIZE words: mode, pending refused inputs, counters */
    size_t n;
    fast_step_fn step;           /* the slave's doStep for the calls it accepts, or NULL */
} Fast;

typedef struct {
    void* core;                  /* pythonfmu's component */
    fmi2CallbackFunctions host;  /* the host's callbacks */
    fmi2CallbackFunctions mine;  /* given to the core: our logger, this struct as environment */
    char* name;
    int logging;                 /* the host's loggingOn / fmi2SetDebugLogging */
    int ncat;
    char* cat[MAX_CATEGORIES];
    fmi2Status worst;            /* worst status logged during the current call */
    int broken;                  /* the core returned fmi2Fatal: never call it again */
    Fast fast;                   /* the slave's values (fast.val NULL: every call to Python) */
    fmi2Real last_ok;            /* fmi2LastSuccessfulTime, as pythonfmu's cppfmu keeps it */
} Guard;

/* the instance whose slave is being created on this thread (fmi2Instantiate, fmi2Reset) */
static __thread Guard* attaching;

/* ---- the core library ---------------------------------------------------------------- */
#define CORE_FUNCTIONS(X) \
    X(fmi2Component, fmi2Instantiate, (fmi2String, fmi2Type, fmi2String, fmi2String, \
      const fmi2CallbackFunctions*, fmi2Boolean, fmi2Boolean)) \
    X(void, fmi2FreeInstance, (fmi2Component)) \
    X(fmi2Status, fmi2SetDebugLogging, (fmi2Component, fmi2Boolean, size_t, const fmi2String*)) \
    X(fmi2Status, fmi2SetupExperiment, (fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, \
      fmi2Boolean, fmi2Real)) \
    X(fmi2Status, fmi2EnterInitializationMode, (fmi2Component)) \
    X(fmi2Status, fmi2ExitInitializationMode, (fmi2Component)) \
    X(fmi2Status, fmi2Terminate, (fmi2Component)) \
    X(fmi2Status, fmi2Reset, (fmi2Component)) \
    X(fmi2Status, fmi2GetReal, (fmi2Component, const fmi2ValueReference*, size_t, fmi2Real*)) \
    X(fmi2Status, fmi2GetInteger, (fmi2Component, const fmi2ValueReference*, size_t, \
      fmi2Integer*)) \
    X(fmi2Status, fmi2GetBoolean, (fmi2Component, const fmi2ValueReference*, size_t, \
      fmi2Boolean*)) \
    X(fmi2Status, fmi2GetString, (fmi2Component, const fmi2ValueReference*, size_t, \
      fmi2String*)) \
    X(fmi2Status, fmi2SetReal, (fmi2Component, const fmi2ValueReference*, size_t, \
      const fmi2Real*)) \
    X(fmi2Status, fmi2SetInteger, (fmi2Component, const fmi2ValueReference*, size_t, \
      const fmi2Integer*)) \
    X(fmi2Status, fmi2SetBoolean, (fmi2Component, const fmi2ValueReference*, size_t, \
      const fmi2Boolean*)) \
    X(fmi2Status, fmi2SetString, (fmi2Component, const fmi2ValueReference*, size_t, \
      const fmi2String*)) \
    X(fmi2Status, fmi2GetFMUstate, (fmi2Component, fmi2FMUstate*)) \
    X(fmi2Status, fmi2SetFMUstate, (fmi2Component, fmi2FMUstate)) \
    X(fmi2Status, fmi2FreeFMUstate, (fmi2Component, fmi2FMUstate*)) \
    X(fmi2Status, fmi2SerializedFMUstateSize, (fmi2Component, fmi2FMUstate, size_t*)) \
    X(fmi2Status, fmi2SerializeFMUstate, (fmi2Component, fmi2FMUstate, fmi2Byte*, size_t)) \
    X(fmi2Status, fmi2DeSerializeFMUstate, (fmi2Component, const fmi2Byte*, size_t, \
      fmi2FMUstate*)) \
    X(fmi2Status, fmi2GetDirectionalDerivative, (fmi2Component, const fmi2ValueReference*, \
      size_t, const fmi2ValueReference*, size_t, const fmi2Real*, fmi2Real*)) \
    X(fmi2Status, fmi2SetRealInputDerivatives, (fmi2Component, const fmi2ValueReference*, \
      size_t, const fmi2Integer*, const fmi2Real*)) \
    X(fmi2Status, fmi2GetRealOutputDerivatives, (fmi2Component, const fmi2ValueReference*, \
      size_t, const fmi2Integer*, fmi2Real*)) \
    X(fmi2Status, fmi2DoStep, (fmi2Component, fmi2Real, fmi2Real, fmi2Boolean)) \
    X(fmi2Status, fmi2CancelStep, (fmi2Component)) \
    X(fmi2Status, fmi2GetStatus, (fmi2Component, const fmi2StatusKind, fmi2Status*)) \
    X(fmi2Status, fmi2GetRealStatus, (fmi2Component, const fmi2StatusKind, fmi2Real*)) \
    X(fmi2Status, fmi2GetIntegerStatus, (fmi2Component, const fmi2StatusKind, fmi2Integer*)) \
    X(fmi2Status, fmi2GetBooleanStatus, (fmi2Component, const fmi2StatusKind, fmi2Boolean*)) \
    X(fmi2Status, fmi2GetStringStatus, (fmi2Component, const fmi2StatusKind, fmi2String*))

#define DECLARE(ret, name, args) static ret(*core_##name) args;
CORE_FUNCTIONS(DECLARE)

static pthread_once_t core_once = PTHREAD_ONCE_INIT;
static void* core_handle;
static char core_error[8192];

/* pythonfmu 0.7's library keeps its Python state in a namespace-scope std::shared_ptr and resets
 * it again in a destructor function (finalizePythonInterpreter, from onLibraryUnload). When the
 * library is unloaded by dlclose the reset runs first and all is well; but when it is still
 * loaded at exit, exit() runs its C++ static destructors first (they were registered when it was
 * loaded) and _dl_fini's reset then decrements a reference count in the freed control block
 * (valgrind: "invalid read ... 8 bytes inside a block of size 128 free'd", allocated in
 * pythonfmu::createInstance): heap corruption, "corrupted double-linked list" at exit in some
 * fresh hosts. So the guard resets that state itself, while everything is alive: in an exit
 * handler registered after the library is loaded (it runs before the library's static
 * destructors) and before it unloads the library. A second reset of an empty pointer is a no-op. */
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
        snprintf(core_error, sizeof core_error, "fmi2 guard: cannot locate its own library");
        return;
    }
    char path[4096];
    size_t n = strlen(info.dli_fname);
    if (n < 3 || n + 16 > sizeof path || strcmp(info.dli_fname + n - 3, ".so") != 0) {
        snprintf(core_error, sizeof core_error, "fmi2 guard: unexpected name %s", info.dli_fname);
        return;
    }
    memcpy(path, info.dli_fname, n - 3);
    strcpy(path + n - 3, "_pythonfmu.so");
    core_handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!core_handle) {
        snprintf(core_error, sizeof core_error, "fmi2 guard: cannot load %s: %s", path, dlerror());
        return;
    }
#define LOAD(ret, name, args) \
    core_##name = (ret(*) args)dlsym(core_handle, #name); \
    if (!core_##name) { \
        snprintf(core_error, sizeof core_error, "fmi2 guard: %s has no %s", path, #name); \
        dlclose(core_handle); \
        core_handle = NULL; \
        return; \
    }
    CORE_FUNCTIONS(LOAD)
    core_finalize = (void (*)(void))dlsym(core_handle, "finalizePythonInterpreter");
    if (core_finalize) atexit(release_core_state); /* this library's own: run at its dlclose too */
}

__attribute__((destructor)) static void unload_core(void)
{
    release_core_state();
    if (core_handle) dlclose(core_handle);
}

/* ---- logging ------------------------------------------------------------------------- */
static int wanted(const Guard* g, fmi2Status s, fmi2String category)
{
    if (s == fmi2Warning || s == fmi2Error || s == fmi2Fatal) return 1;
    if (!g->logging) return 0;
    if (g->ncat == 0) return 1;
    for (int i = 0; i < g->ncat; i++) {
        if (category && strcmp(g->cat[i], category) == 0) return 1;
        if (strcmp(g->cat[i], "logAll") == 0) return 1;
    }
    return 0;
}

static void forward(const Guard* g, fmi2Status s, fmi2String category, fmi2String msg)
{
    if (!g->host.logger || !wanted(g, s, category)) return;
    size_t n = 0, k = 0;
    for (const char* p = msg; *p; p++) n += (*p == '%') ? 2 : 1;
    char* esc = malloc(n + 1);
    if (!esc) return;
    for (const char* p = msg; *p; p++) {
        esc[k++] = *p;
        if (*p == '%') esc[k++] = '%';
    }
    esc[k] = 0;
    g->host.logger(g->host.componentEnvironment, g->name, s, category ? category : "", esc);
    free(esc);
}

/* The core calls this with the message as a format string; pythonfmu passes the slave's text
 * unformatted, so it is used as it is. */
static void guard_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status s,
                         fmi2String category, fmi2String msg, ...)
{
    (void)instance;
    Guard* g = (Guard*)env;
    if (!g || !msg) return;
    if (s > g->worst && s <= fmi2Fatal) g->worst = s;
    forward(g, s == fmi2Fatal ? fmi2Error : s, category, msg); /* the call returns fmi2Error */
}

static fmi2Status refuse(Guard* g, const char* call)
{
    char msg[256];
    snprintf(msg, sizeof msg, "%s refused: the instance is broken after an internal error "
             "(fmi2Fatal from pythonfmu); only fmi2FreeInstance is allowed", call);
    forward(g, fmi2Error, "logStatusError", msg);
    return fmi2Error;
}

static fmi2Status finish(Guard* g, fmi2Status r)
{
    if (r == fmi2Fatal) {
        g->broken = 1;
        forward(g, fmi2Error, "logStatusError", "internal error in the FMU's Python slave: the "
                "instance is broken (every later call returns fmi2Error; free it)");
        return fmi2Error;
    }
    if (r != fmi2Pending && g->worst > r) r = g->worst == fmi2Fatal ? fmi2Error : g->worst;
    return r;
}

/* ---- fast path ----------------------------------------------------------------------- */
/* Called by the slave (ctypes) while its instance is created; 1 if attached. The arrays belong
 * to the slave object, which lives until pythonfmu frees it in fmi2FreeInstance or replaces it
 * in fmi2Reset (detached before), so they outlive every use here. */
EXPORT int fmu_drill_guard_attach(int version, double* val, const int* kind, const double* lo,
                                  const double* hi, long long* ctl, size_t n, void* step)
{
    Guard* g = attaching;
    if (!g || version != FAST_VERSION || !val || !kind || !lo || !hi || !ctl) return 0;
    g->fast.step = (fast_step_fn)step;
    g->fast.val = val;
    g->fast.kind = kind;
    g->fast.lo = lo;
    g->fast.hi = hi;
    g->fast.ctl = ctl;
    g->fast.n = n;
    return 1;
}

/* Calls served by the fast path so far: out[0] gets, out[1] sets, out[2] doSteps; returns 1
 * if attached. */
EXPORT int fmu_drill_guard_fast_counts(fmi2Component c, long long out[3])
{
    Guard* g = (Guard*)c;
    if (!g || !g->fast.val) {
        out[0] = out[1] = out[2] = 0;
        return 0;
    }
    out[0] = g->fast.ctl[C_FAST_GETS];
    out[1] = g->fast.ctl[C_FAST_SETS];
    out[2] = g->fast.ctl[C_FAST_STEPS];
    return 1;
}

/* every reference known, of type ``want`` and not computed lazily */
static int fast_readable(const Fast* f, const fmi2ValueReference vr[], size_t n, int want)
{
    if (!f->val || (n && !vr)) return 0;
    for (size_t i = 0; i < n; i++)
        if (vr[i] >= f->n || (f->kind[vr[i]] & (K_TYPE | K_LAZY)) != want) return 0;
    f->ctl[C_FAST_GETS]++;
    return 1;
}

/* ---- FMI 2.0 functions --------------------------------------------------------------- */
EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions* f,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    pthread_once(&core_once, load_core);
    if (!core_handle) {
        if (f && f->logger) f->logger(f->componentEnvironment, name, fmi2Fatal, "", core_error);
        return NULL;
    }
    if (!f || !name) return NULL;
    Guard* g = calloc(1, sizeof *g);
    if (!g) return NULL;
    g->name = strdup(name);
    g->host = *f;
    g->mine = *f;
    g->mine.logger = guard_logger;
    g->mine.componentEnvironment = g;
    g->logging = loggingOn;
    g->last_ok = 0.0 / 0.0; /* NaN until a step, as cppfmu */
    attaching = g;
    g->core = core_fmi2Instantiate(name, type, guid, resources, &g->mine, visible, 1);
    attaching = NULL;
    if (!g->core) {
        free(g->name);
        free(g);
        return NULL;
    }
    return g;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Guard* g = (Guard*)c;
    if (!g) return;
    if (!g->broken) core_fmi2FreeInstance(g->core);
    for (int i = 0; i < g->ncat; i++) free(g->cat[i]);
    free(g->name);
    free(g);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String categories[])
{
    Guard* g = (Guard*)c;
    if (!g) return fmi2Error;
    for (int i = 0; i < g->ncat; i++) free(g->cat[i]);
    g->ncat = 0;
    g->logging = on;
    for (size_t i = 0; i < n && g->ncat < MAX_CATEGORIES; i++)
        if (categories[i]) g->cat[g->ncat++] = strdup(categories[i]);
    return fmi2OK; /* the core keeps logging everything to this library */
}

#define GUARDED(call, ...) \
    Guard* g = (Guard*)c; \
    if (!g) return fmi2Error; \
    if (g->broken) return refuse(g, #call); \
    g->worst = fmi2OK; \
    return finish(g, core_##call(g->core, __VA_ARGS__));

#define GUARDED0(call) \
    Guard* g = (Guard*)c; \
    if (!g) return fmi2Error; \
    if (g->broken) return refuse(g, #call); \
    g->worst = fmi2OK; \
    return finish(g, core_##call(g->core));

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol,
                                      fmi2Real t0, fmi2Boolean sd, fmi2Real t1)
{ GUARDED(fmi2SetupExperiment, td, tol, t0, sd, t1) }
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{ GUARDED0(fmi2EnterInitializationMode) }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{ GUARDED0(fmi2ExitInitializationMode) }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { GUARDED0(fmi2Terminate) }
EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    Guard* g = (Guard*)c;
    if (!g) return fmi2Error;
    if (g->broken) return refuse(g, "fmi2Reset");
    g->worst = fmi2OK;
    g->fast.val = NULL; /* pythonfmu replaces the slave object: its values go with it */
    g->fast.step = NULL;
    attaching = g;
    fmi2Status r = core_fmi2Reset(g->core);
    attaching = NULL;
    return finish(g, r);
}
EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              fmi2Real v[])
{
    Guard* fg = (Guard*)c;
    if (fg && !fg->broken && fast_readable(&fg->fast, vr, n, K_REAL)) {
        for (size_t i = 0; i < n; i++) v[i] = fg->fast.val[vr[i]];
        return fmi2OK;
    }
    GUARDED(fmi2GetReal, vr, n, v)
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 fmi2Integer v[])
{
    Guard* fg = (Guard*)c;
    if (fg && !fg->broken && fast_readable(&fg->fast, vr, n, K_INTEGER)) {
        for (size_t i = 0; i < n; i++) v[i] = (fmi2Integer)fg->fast.val[vr[i]];
        return fmi2OK;
    }
    GUARDED(fmi2GetInteger, vr, n, v)
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 fmi2Boolean v[])
{
    Guard* fg = (Guard*)c;
    if (fg && !fg->broken && fast_readable(&fg->fast, vr, n, K_BOOLEAN)) {
        for (size_t i = 0; i < n; i++) v[i] = fg->fast.val[vr[i]] != 0.0;
        return fmi2OK;
    }
    GUARDED(fmi2GetBoolean, vr, n, v)
}
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                fmi2String v[]) { GUARDED(fmi2GetString, vr, n, v) }
/* inputs in step mode, every value in its range, no refused input pending (the slave then
 * stores them and logs nothing); anything else goes to the slave */
static int fast_settable(const Fast* f, const fmi2ValueReference vr[], size_t n,
                         const fmi2Real v[])
{
    if (!f->val || (n && (!vr || !v)) || f->ctl[C_MODE] != MODE_STEP || f->ctl[C_NBAD] != 0)
        return 0;
    for (size_t i = 0; i < n; i++) {
        fmi2ValueReference r = vr[i];
        if (r >= f->n || f->kind[r] != (K_REAL | K_INPUT)) return 0;
        if (!(f->lo[r] <= v[i] && v[i] <= f->hi[r])) return 0; /* NaN fails too */
    }
    f->ctl[C_FAST_SETS]++;
    return 1;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              const fmi2Real v[])
{
    Guard* fg = (Guard*)c;
    if (fg && !fg->broken && fast_settable(&fg->fast, vr, n, v)) {
        for (size_t i = 0; i < n; i++) fg->fast.val[vr[i]] = v[i];
        return fmi2OK;
    }
    GUARDED(fmi2SetReal, vr, n, v)
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Integer v[]) { GUARDED(fmi2SetInteger, vr, n, v) }
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Boolean v[]) { GUARDED(fmi2SetBoolean, vr, n, v) }
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                const fmi2String v[]) { GUARDED(fmi2SetString, vr, n, v) }
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s)
{ GUARDED(fmi2GetFMUstate, s) }
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s)
{
    if (!s) {
        Guard* g = (Guard*)c;
        if (!g) return fmi2Error;
        forward(g, fmi2Error, "logStatusError", "fmi2SetFMUstate: the state is NULL");
        return fmi2Error;
    }
    GUARDED(fmi2SetFMUstate, s)
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s)
{
    if (!s || !*s) return fmi2OK;
    GUARDED(fmi2FreeFMUstate, s)
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* n)
{ GUARDED(fmi2SerializedFMUstateSize, s, n) }
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{ GUARDED(fmi2SerializeFMUstate, s, b, n) }
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                          fmi2FMUstate* s)
{
    static const fmi2Byte none = 0;
    GUARDED(fmi2DeSerializeFMUstate, (b || n) ? b : &none, n, s)
}
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                               size_t nu, const fmi2ValueReference z[],
                                               size_t nz, const fmi2Real du[], fmi2Real dz[])
{ GUARDED(fmi2GetDirectionalDerivative, u, nu, z, nz, du, dz) }
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                              size_t n, const fmi2Integer o[],
                                              const fmi2Real v[])
{ GUARDED(fmi2SetRealInputDerivatives, vr, n, o, v) }
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                               size_t n, const fmi2Integer o[], fmi2Real v[])
{ GUARDED(fmi2GetRealOutputDerivatives, vr, n, o, v) }
/* The slave's fast doStep (registered with its values) runs a step it accepts without
 * pythonfmu's wrapper and returns its status (fmi2OK, or fmi2Discard when do_step returned
 * false), with STEP_FLUSH when it logged messages; those are then delivered through the core
 * (an fmi2GetReal of no variable: pythonfmu passes the slave's queued messages on after every
 * call), so that they reach the host during this call and raise its status as in 1. A step the
 * slave would refuse, or one with a refused input pending, returns -1 without any effect and
 * goes through the core as before. */
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set)
{
    Guard* g = (Guard*)c;
    if (!g) return fmi2Error;
    if (g->broken) return refuse(g, "fmi2DoStep");
    g->worst = fmi2OK;
    fmi2Status r;
    int fast = g->fast.step ? g->fast.step(t, h) : -1;
    if (fast >= 0) {
        g->fast.ctl[C_FAST_STEPS]++;
        r = (fmi2Status)(fast & 7);
        if (fast & STEP_FLUSH) {
            fmi2Status f = core_fmi2GetReal(g->core, NULL, 0, NULL);
            if (f == fmi2Fatal) return finish(g, f);
        }
    } else {
        r = core_fmi2DoStep(g->core, t, h, no_set);
    }
    if (r == fmi2OK) g->last_ok = t + h;
    else if (r == fmi2Discard) g->last_ok = t;
    return finish(g, r);
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { GUARDED0(fmi2CancelStep) }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status* v)
{ GUARDED(fmi2GetStatus, k, v) }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real* v)
{
    Guard* fg = (Guard*)c;
    if (fg && !fg->broken && k == fmi2LastSuccessfulTime && v) { /* steps may bypass the core */
        *v = fg->last_ok;
        return fmi2OK;
    }
    GUARDED(fmi2GetRealStatus, k, v)
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer* v)
{ GUARDED(fmi2GetIntegerStatus, k, v) }
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean* v)
{ GUARDED(fmi2GetBooleanStatus, k, v) }
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String* v)
{ GUARDED(fmi2GetStringStatus, k, v) }
