/* FMI 2.0 Co-Simulation shim in front of the pythonfmu 0.7.0 binary.
 *
 * Installed by orchestrator/fmu_shim.py as binaries/linux64/<id>.so; the
 * original pythonfmu binary sits beside it as <id>_pythonfmu.so. See README.md
 * in this folder for the why and for the environment variables.
 *
 * 1. Non-Python hosts. The pythonfmu binary is not linked against libpython,
 *    so a C host fails with "undefined symbol: _Py_NoneStruct". On
 *    fmi2Instantiate the shim loads the CPython shared library with
 *    RTLD_GLOBAL when the process does not already provide the interpreter's
 *    symbols (it does in any Python process: FMPy is untouched), starts the
 *    interpreter when nobody has (so that `import numpy` sees the packages of
 *    the building environment), and only then loads the pythonfmu binary.
 * 2. fmi2Error. pythonfmu maps a Python exception to fmi2Fatal and a do_step
 *    returning False to fmi2Discard; it never returns fmi2Error. Our slaves
 *    report a bad input/parameter by logging an fmi2Error message. The shim's
 *    logger records the worst status logged during each call, and a call whose
 *    inner status is OK/Warning/Discard but which logged an error returns that
 *    error status (max of the two).
 *
 * The shim itself never touches Python objects; it only calls
 * Py_IsInitialized / Py_SetProgramName / Py_InitializeEx / PyEval_SaveThread
 * (resolved with dlsym) when it has to start the interpreter. GIL handling
 * during FMI calls is pythonfmu's (PyGILState_Ensure/Release).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <stddef.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <wchar.h>

#include "fmi2Functions.h"

#define SHIM_VERSION "1"
#define RUNTIME_FILE "python_runtime.txt"
#define INNER_SUFFIX "_pythonfmu.so"

/* ------------------------------------------------------------------------- */
/* The inner (pythonfmu) API                                                   */
/* ------------------------------------------------------------------------- */

typedef struct {
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *GetRealOutputDerivatives;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} InnerApi;

#define API_ENTRY(name) {"fmi2" #name, offsetof(InnerApi, name)}
static const struct {
    const char *symbol;
    size_t offset;
} API_TABLE[] = {
    API_ENTRY(SetDebugLogging), API_ENTRY(Instantiate), API_ENTRY(FreeInstance),
    API_ENTRY(SetupExperiment), API_ENTRY(EnterInitializationMode), API_ENTRY(ExitInitializationMode),
    API_ENTRY(Terminate), API_ENTRY(Reset), API_ENTRY(GetReal), API_ENTRY(GetInteger),
    API_ENTRY(GetBoolean), API_ENTRY(GetString), API_ENTRY(SetReal), API_ENTRY(SetInteger),
    API_ENTRY(SetBoolean), API_ENTRY(SetString), API_ENTRY(GetFMUstate), API_ENTRY(SetFMUstate),
    API_ENTRY(FreeFMUstate), API_ENTRY(SerializedFMUstateSize), API_ENTRY(SerializeFMUstate),
    API_ENTRY(DeSerializeFMUstate), API_ENTRY(GetDirectionalDerivative), API_ENTRY(SetRealInputDerivatives),
    API_ENTRY(GetRealOutputDerivatives), API_ENTRY(DoStep), API_ENTRY(CancelStep), API_ENTRY(GetStatus),
    API_ENTRY(GetRealStatus), API_ENTRY(GetIntegerStatus), API_ENTRY(GetBooleanStatus),
    API_ENTRY(GetStringStatus),
};

static pthread_mutex_t g_lock = PTHREAD_MUTEX_INITIALIZER;
static void *g_inner_handle = NULL;
static InnerApi g_api;
static void *g_main_tstate = NULL;  /* thread state saved after we started Python; never restored */

/* ------------------------------------------------------------------------- */
/* Per-instance data                                                           */
/* ------------------------------------------------------------------------- */

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host; /* copy of the host's callbacks */
    fmi2CallbackFunctions cb;   /* what pythonfmu gets: our logger, env = this struct */
    char *instanceName;
    int worst;                  /* worst status logged during the current call, -1 = none */
    fmi2Boolean loggingOn;      /* the host's debug-logging setting */
    size_t nCategories;
    char **categories;
} ShimInstance;

static char *dup_str(const char *s)
{
    if (!s) s = "";
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d) memcpy(d, s, n);
    return d;
}

static void free_categories(ShimInstance *s)
{
    for (size_t i = 0; i < s->nCategories; ++i) free(s->categories[i]);
    free(s->categories);
    s->categories = NULL;
    s->nCategories = 0;
}

/* A message is passed to the host's printf-style logger as its format; escape
 * '%' so that a literal message (pythonfmu passes no arguments) stays intact. */
static void host_log_literal(const fmi2CallbackFunctions *host, const char *instanceName, fmi2Status status,
                             const char *category, const char *message)
{
    if (!host || !host->logger) return;
    if (!message) message = "";
    if (!strchr(message, '%')) {
        host->logger(host->componentEnvironment, instanceName, status, category, message);
        return;
    }
    size_t n = 0;
    for (const char *p = message; *p; ++p) n += (*p == '%') ? 2 : 1;
    char *esc = malloc(n + 1);
    if (!esc) {
        host->logger(host->componentEnvironment, instanceName, status, category, "%s", message);
        return;
    }
    char *q = esc;
    for (const char *p = message; *p; ++p) {
        *q++ = *p;
        if (*p == '%') *q++ = '%';
    }
    *q = '\0';
    host->logger(host->componentEnvironment, instanceName, status, category, esc);
    free(esc);
}

static const char *status_category(fmi2Status status)
{
    switch (status) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

static int should_forward(const ShimInstance *s, fmi2Status status, const char *category)
{
    if (status >= fmi2Warning) return 1; /* warnings and errors always reach the host */
    if (!s->loggingOn) return 0;     /* quiet by default: info/debug only when debug logging is on */
    if (s->nCategories == 0) return 1;
    for (size_t i = 0; i < s->nCategories; ++i)
        if (strcmp(s->categories[i], "logAll") == 0 || (category && strcmp(category, s->categories[i]) == 0))
            return 1;
    return 0;
}

/* A message of the shim itself (printf-style), to the host's logger. */
static void shim_log(ShimInstance *s, fmi2Status status, const char *fmt, ...)
{
    char buf[4096];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if ((int)status > s->worst) s->worst = (int)status;
    if (should_forward(s, status, status_category(status)))
        host_log_literal(&s->host, s->instanceName, status, status_category(status), buf);
}

/* The logger pythonfmu calls: record the status, forward to the host. pythonfmu
 * passes the message as a literal (no variadic arguments). */
static void shim_logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    ShimInstance *s = (ShimInstance *)env;
    if (!s) return;
    if ((int)status > s->worst) s->worst = (int)status;
    if (should_forward(s, status, category))
        host_log_literal(&s->host, instanceName ? instanceName : s->instanceName, status, category, message);
}

static void shim_step_finished(fmi2ComponentEnvironment env, fmi2Status status)
{
    ShimInstance *s = (ShimInstance *)env;
    if (s && s->host.stepFinished) s->host.stepFinished(s->host.componentEnvironment, status);
}

/* ------------------------------------------------------------------------- */
/* Paths                                                                       */
/* ------------------------------------------------------------------------- */

/* Absolute path of this shared object. */
static int self_path(char *out, size_t n)
{
    Dl_info info;
    if (!dladdr((void *)&self_path, &info) || !info.dli_fname) return 0;
    if (!realpath(info.dli_fname, out)) {
        if (strlen(info.dli_fname) >= n) return 0;
        strcpy(out, info.dli_fname);
    }
    return 1;
}

static int hexval(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* resources directory from fmuResourceLocation (file:///p, file://localhost/p,
 * file:/p, or a plain path), percent-decoded; falls back to
 * <shim>/../../resources. */
static void resources_dir(const char *uri, char *out, size_t n)
{
    out[0] = '\0';
    if (uri && *uri) {
        const char *p = uri;
        if (strncmp(p, "file://localhost/", 17) == 0) p += 16;
        else if (strncmp(p, "file:///", 8) == 0) p += 7;
        else if (strncmp(p, "file:/", 6) == 0) p += 5;
        size_t k = 0;
        for (; *p && k + 1 < n; ++p) {
            if (*p == '%' && hexval(p[1]) >= 0 && hexval(p[2]) >= 0) {
                out[k++] = (char)(hexval(p[1]) * 16 + hexval(p[2]));
                p += 2;
            } else {
                out[k++] = *p;
            }
        }
        out[k] = '\0';
        while (k > 1 && out[k - 1] == '/') out[--k] = '\0';
        if (access(out, R_OK) == 0) return;
    }
    char self[PATH_MAX];
    if (self_path(self, sizeof self)) {
        for (int up = 0; up < 3; ++up) {
            char *slash = strrchr(self, '/');
            if (slash) *slash = '\0';
        }
        snprintf(out, n, "%s/resources", self);
    }
}

typedef struct {
    char libpython[PATH_MAX];
    char executable[PATH_MAX];
    int found;
} Runtime;

static void read_runtime(const char *resources, Runtime *rt, char *file, size_t n)
{
    memset(rt, 0, sizeof *rt);
    snprintf(file, n, "%s/%s", resources, RUNTIME_FILE);
    FILE *f = fopen(file, "r");
    if (!f) return;
    rt->found = 1;
    char line[PATH_MAX + 64];
    while (fgets(line, sizeof line, f)) {
        size_t len = strlen(line);
        while (len && (line[len - 1] == '\n' || line[len - 1] == '\r')) line[--len] = '\0';
        if (line[0] == '#' || !strchr(line, '=')) continue;
        char *val = strchr(line, '=');
        *val++ = '\0';
        if (strcmp(line, "libpython") == 0) snprintf(rt->libpython, sizeof rt->libpython, "%s", val);
        else if (strcmp(line, "executable") == 0) snprintf(rt->executable, sizeof rt->executable, "%s", val);
    }
    fclose(f);
}

/* ------------------------------------------------------------------------- */
/* Python runtime and inner binary                                             */
/* ------------------------------------------------------------------------- */

typedef int PyIsInitializedFn(void);
typedef void PySetProgramNameFn(const wchar_t *);
typedef wchar_t *PyDecodeLocaleFn(const char *, size_t *);
typedef void PyInitializeExFn(int);
typedef void *PyEvalSaveThreadFn(void);

static void *py_sym(void *handle, const char *name)
{
    void *p = dlsym(RTLD_DEFAULT, name);
    if (!p && handle) p = dlsym(handle, name);
    return p;
}

/* Called with g_lock held. Returns 1 when the interpreter is usable. */
static int ensure_python(ShimInstance *s, const char *resourceLocation)
{
    void *handle = NULL;
    char resources[PATH_MAX + 16], rtfile[PATH_MAX + 48];
    Runtime rt;
    const char *env_lib = getenv("CUBESAT_FMU_LIBPYTHON");

    resources_dir(resourceLocation, resources, sizeof resources);
    read_runtime(resources, &rt, rtfile, sizeof rtfile);

    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        const char *path = (env_lib && *env_lib) ? env_lib : rt.libpython;
        const char *origin = (env_lib && *env_lib) ? "environment variable CUBESAT_FMU_LIBPYTHON" : rtfile;
        if (!path || !*path) {
            shim_log(s, fmi2Fatal,
                     "cubesat fmi2 shim: this process has no Python interpreter and no libpython is known: "
                     "%s %s; set CUBESAT_FMU_LIBPYTHON to the CPython shared library (libpython3.X.so.1.0) "
                     "of an interpreter that has this FMU's requirements",
                     rtfile, rt.found ? "has no libpython= line" : "is missing");
            return 0;
        }
        handle = dlopen(path, RTLD_NOW | RTLD_GLOBAL);
        if (!handle) {
            const char *err = dlerror();
            shim_log(s, fmi2Fatal,
                     "cubesat fmi2 shim: cannot load the Python runtime '%s' (from %s): %s. Set "
                     "CUBESAT_FMU_LIBPYTHON to the CPython shared library (libpython3.X.so.1.0) of an "
                     "interpreter that has this FMU's requirements",
                     path, origin, err ? err : "unknown error");
            return 0;
        }
        shim_log(s, fmi2OK, "cubesat fmi2 shim: loaded the Python runtime %s (from %s)", path, origin);
    }

    PyIsInitializedFn *is_init = (PyIsInitializedFn *)py_sym(handle, "Py_IsInitialized");
    if (!is_init) {
        shim_log(s, fmi2Fatal, "cubesat fmi2 shim: Py_IsInitialized not found after loading libpython");
        return 0;
    }
    if (is_init()) return 1; /* a Python host (FMPy) or an earlier instance: nothing to do */

    /* Start the interpreter ourselves so that it uses the building environment
     * (a venv: its pyvenv.cfg is found next to the program name) and so that it
     * installs no signal handlers in the host. pythonfmu then sees an
     * initialised interpreter and leaves it alone. */
    const char *env_prog = getenv("CUBESAT_FMU_PYTHON");
    const char *program = NULL;
    if (env_prog) program = env_prog; /* may be empty: use libpython's own prefix */
    else if (!(env_lib && *env_lib) && rt.executable[0] && access(rt.executable, X_OK) == 0)
        program = rt.executable;

    PySetProgramNameFn *set_prog = (PySetProgramNameFn *)py_sym(handle, "Py_SetProgramName");
    PyDecodeLocaleFn *decode = (PyDecodeLocaleFn *)py_sym(handle, "Py_DecodeLocale");
    PyInitializeExFn *init_ex = (PyInitializeExFn *)py_sym(handle, "Py_InitializeEx");
    PyEvalSaveThreadFn *save = (PyEvalSaveThreadFn *)py_sym(handle, "PyEval_SaveThread");
    if (!init_ex || !save) {
        shim_log(s, fmi2Fatal, "cubesat fmi2 shim: Py_InitializeEx/PyEval_SaveThread not found in libpython");
        return 0;
    }
    if (program && *program) {
        if (set_prog && decode) {
            wchar_t *w = decode(program, NULL); /* kept alive: Python keeps the pointer */
            if (w) set_prog(w);
        } else {
            shim_log(s, fmi2Warning, "cubesat fmi2 shim: Py_SetProgramName unavailable; program %s not set", program);
        }
    }
    init_ex(0);
    if (!is_init()) {
        shim_log(s, fmi2Fatal, "cubesat fmi2 shim: Py_InitializeEx failed");
        return 0;
    }
    g_main_tstate = save(); /* release the GIL; pythonfmu takes it with PyGILState_Ensure */
    shim_log(s, fmi2OK, "cubesat fmi2 shim: started an embedded Python interpreter (program name %s)",
             (program && *program) ? program : "(libpython default)");
    return 1;
}

/* pythonfmu 0.7.0 keeps its interpreter guard in a static std::shared_ptr
 * (`pyState`) and resets it again from an __attribute__((destructor)) function
 * (finalizePythonInterpreter). At process exit the C++ static destructor runs
 * first (exit handlers run before _dl_fini), so the later reset releases an
 * already freed control block: a heap corruption that aborts the host at exit
 * ("free(): corrupted unsorted chunks"), seen in C hosts with and without the
 * shim. dlclose cannot help (the library has STB_GNU_UNIQUE symbols, so glibc
 * never unloads it). Instead this handler, registered right after the inner
 * library is loaded (so it runs before that library's static destructors),
 * calls finalizePythonInterpreter itself: the shared_ptr is then empty when
 * the static destructor and the destructor function run. It also runs when the
 * shim is unloaded (atexit in a shared object is __cxa_atexit with its dso
 * handle). pythonfmu never started the interpreter here (the host or the shim
 * did), so this never calls Py_Finalize. */
typedef void FinalizeFn(void);
static FinalizeFn *g_inner_finalize = NULL;

static void unload_inner(void)
{
    pthread_mutex_lock(&g_lock);
    if (g_inner_finalize) g_inner_finalize();
    g_inner_finalize = NULL;
    if (g_inner_handle) dlclose(g_inner_handle);
    g_inner_handle = NULL;
    memset(&g_api, 0, sizeof g_api);
    pthread_mutex_unlock(&g_lock);
}

/* Called with g_lock held. */
static int ensure_inner(ShimInstance *s)
{
    if (g_inner_handle) return 1;
    char self[PATH_MAX], inner[PATH_MAX + 32];
    if (!self_path(self, sizeof self)) {
        shim_log(s, fmi2Fatal, "cubesat fmi2 shim: cannot determine the path of the shim library (dladdr)");
        return 0;
    }
    size_t len = strlen(self);
    if (len > 3 && strcmp(self + len - 3, ".so") == 0) self[len - 3] = '\0';
    snprintf(inner, sizeof inner, "%s%s", self, INNER_SUFFIX);
    void *h = dlopen(inner, RTLD_NOW | RTLD_LOCAL);
    if (!h) {
        const char *err = dlerror();
        shim_log(s, fmi2Fatal, "cubesat fmi2 shim: cannot load the pythonfmu binary %s: %s", inner,
                 err ? err : "unknown error");
        return 0;
    }
    InnerApi api;
    for (size_t i = 0; i < sizeof API_TABLE / sizeof API_TABLE[0]; ++i) {
        void *f = dlsym(h, API_TABLE[i].symbol);
        if (!f) {
            shim_log(s, fmi2Fatal, "cubesat fmi2 shim: %s does not export %s", inner, API_TABLE[i].symbol);
            dlclose(h);
            return 0;
        }
        memcpy((char *)&api + API_TABLE[i].offset, &f, sizeof f);
    }
    g_api = api;
    g_inner_handle = h;
    g_inner_finalize = (FinalizeFn *)dlsym(h, "finalizePythonInterpreter");
    atexit(unload_inner);
    return 1;
}

/* ------------------------------------------------------------------------- */
/* Status rule                                                                 */
/* ------------------------------------------------------------------------- */

static fmi2Status finish(ShimInstance *s, fmi2Status inner)
{
    if (inner <= fmi2Discard && s->worst >= fmi2Error) return (fmi2Status)s->worst;
    return inner;
}

#define BEGIN                                       \
    ShimInstance *s = (ShimInstance *)c;            \
    if (!s || !s->inner) return fmi2Error;          \
    s->worst = -1

#define FORWARD(call) \
    BEGIN;            \
    return finish(s, g_api.call)

/* ------------------------------------------------------------------------- */
/* FMI 2.0 API                                                                 */
/* ------------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (!functions) return NULL;
    ShimInstance *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    s->host = *functions;
    s->instanceName = dup_str(instanceName);
    s->loggingOn = loggingOn;
    s->worst = -1;

    pthread_mutex_lock(&g_lock);
    int ok = ensure_python(s, fmuResourceLocation) && ensure_inner(s);
    pthread_mutex_unlock(&g_lock);
    if (!ok) goto fail;

    s->cb.logger = shim_logger;
    s->cb.allocateMemory = functions->allocateMemory;
    s->cb.freeMemory = functions->freeMemory;
    s->cb.stepFinished = functions->stepFinished ? shim_step_finished : NULL;
    s->cb.componentEnvironment = s;
    /* pythonfmu only forwards messages when its loggingOn is true; it always is,
     * the host's setting is applied here (errors are always forwarded). */
    s->inner = g_api.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &s->cb, visible, fmi2True);
    if (!s->inner) {
        if (s->worst < fmi2Error)
            shim_log(s, fmi2Fatal, "cubesat fmi2 shim: pythonfmu's fmi2Instantiate failed without a message "
                                   "(see the process's stderr)");
        goto fail;
    }
    return s;

fail:
    free(s->instanceName);
    free(s);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c)
{
    ShimInstance *s = (ShimInstance *)c;
    if (!s) return;
    if (s->inner) g_api.FreeInstance(s->inner);
    free_categories(s);
    free(s->instanceName);
    free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    BEGIN;
    free_categories(s);
    s->loggingOn = loggingOn;
    if (nCategories && categories) {
        s->categories = calloc(nCategories, sizeof(char *));
        if (s->categories) {
            for (size_t i = 0; i < nCategories; ++i) s->categories[i] = dup_str(categories[i]);
            s->nCategories = nCategories;
        }
    }
    return finish(s, g_api.SetDebugLogging(s->inner, fmi2True, 0, NULL));
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    /* pythonfmu passes only the start time to Python, so the stop time is checked here. */
    if (stopTimeDefined && !(stopTime >= startTime)) {
        BEGIN;
        shim_log(s, fmi2Error, "%s: stopTime=%g: must not be before startTime=%g", s->instanceName, stopTime,
                 startTime);
        return fmi2Error;
    }
    FORWARD(SetupExperiment(s->inner, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD(EnterInitializationMode(s->inner)); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD(ExitInitializationMode(s->inner)); }
fmi2Status fmi2Terminate(fmi2Component c) { FORWARD(Terminate(s->inner)); }
fmi2Status fmi2Reset(fmi2Component c) { FORWARD(Reset(s->inner)); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    FORWARD(GetReal(s->inner, vr, nvr, value));
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    FORWARD(GetInteger(s->inner, vr, nvr, value));
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    FORWARD(GetBoolean(s->inner, vr, nvr, value));
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    FORWARD(GetString(s->inner, vr, nvr, value));
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    FORWARD(SetReal(s->inner, vr, nvr, value));
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    FORWARD(SetInteger(s->inner, vr, nvr, value));
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    FORWARD(SetBoolean(s->inner, vr, nvr, value));
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    FORWARD(SetString(s->inner, vr, nvr, value));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) { FORWARD(GetFMUstate(s->inner, state)); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { FORWARD(SetFMUstate(s->inner, state)); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) { FORWARD(FreeFMUstate(s->inner, state)); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    FORWARD(SerializedFMUstateSize(s->inner, state, size));
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[], size_t size)
{
    FORWARD(SerializeFMUstate(s->inner, state, serializedState, size));
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *state)
{
    FORWARD(DeSerializeFMUstate(s->inner, serializedState, size, state));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    FORWARD(GetDirectionalDerivative(s->inner, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown));
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    FORWARD(SetRealInputDerivatives(s->inner, vr, nvr, order, value));
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    FORWARD(GetRealOutputDerivatives(s->inner, vr, nvr, order, value));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    FORWARD(DoStep(s->inner, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint));
}
fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD(CancelStep(s->inner)); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Status *value)
{
    FORWARD(GetStatus(s->inner, s_, value));
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Real *value)
{
    FORWARD(GetRealStatus(s->inner, s_, value));
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Integer *value)
{
    FORWARD(GetIntegerStatus(s->inner, s_, value));
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Boolean *value)
{
    FORWARD(GetBooleanStatus(s->inner, s_, value));
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s_, fmi2String *value)
{
    FORWARD(GetStringStatus(s->inner, s_, value));
}

/* Identification string, visible with `strings`. */
const char cubesat_fmi2_shim_version[] __attribute__((visibility("default"))) = "cubesat-fmi2-shim " SHIM_VERSION;
