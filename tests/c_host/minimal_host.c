/* Minimal FMI 2.0 Co-Simulation host in plain C, used by tests/test_fmu_shim.py.
 *
 * It is a non-Python process: it is NOT linked against libpython and the test
 * runs it without LD_PRELOAD, so it reproduces what the libcosim CLI or the
 * FMU compliance checker see when they load a pythonfmu FMU.
 *
 * Usage:
 *   minimal_host <binary.so> <resourceURI> <guid> <instanceName> <loggingOn 0|1> CMD...
 *
 * Commands (executed in order):
 *   setup:T0            fmi2SetupExperiment(no tolerance, start T0, no stop time)
 *   enter               fmi2EnterInitializationMode
 *   exit                fmi2ExitInitializationMode
 *   set:VR=VALUE        fmi2SetReal of one variable (VALUE parsed by strtod: "nan" works)
 *   step:T:H            fmi2DoStep(T, H, fmi2True)
 *   get:VR,VR,...       fmi2GetReal; prints "GET <vr> <value %.17g>" per variable
 *   terminate           fmi2Terminate
 *   debug:ON[:CAT,CAT]  fmi2SetDebugLogging(ON 0|1, the categories; none = all)
 *   savestate           fmi2GetFMUstate into the instance's one state slot
 *   restorestate        fmi2SetFMUstate from that slot (the slot is kept)
 *
 * Several FMUs in one process (a coupled run, e.g. dynamics + controller):
 *   fmu:N:BINARY|RESOURCE_URI|GUID|NAME   dlopen and instantiate instance N (1..7; instance 0 is the
 *                                         one of the command line), loggingOn as for instance 0;
 *                                         prints "INSTANTIATE@N OK" or "INSTANTIATE@N NULL"
 *   @N:CMD              run CMD (any command above) on instance N; GET lines then read
 *                       "GET@N <vr> <value>"
 *   copy:A:VR,..>B:VR,..   fmi2GetReal of instance A, fmi2SetReal of those values on instance B
 *                          (the master's wiring; one STATUS line with the worse status)
 *
 * Output (stdout, line based, parsed by the test):
 *   LOG <status> <category> <message>     every logger callback (message on one line)
 *   STATUS <command> <fmi2Status>         after every FMI call
 *   GET <vr> <value>
 *   INSTANTIATE NULL                      when fmi2Instantiate failed (exit code 2)
 * After a call returns fmi2Error or worse the remaining commands are skipped
 * (fmi2FreeInstance is still called after fmi2Error, as FMI 2.0 allows; not
 * after fmi2Fatal). Exit code 0 when the command list ran (whatever the
 * statuses), 2 when instantiation failed, 1 on usage/loading errors.
 *
 * Every instance's binary is dlopen'ed separately (RTLD_LOCAL), as FMI hosts do.
 *
 * Build: gcc -O1 -o minimal_host minimal_host.c -ldl -I fmus/loader
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void host_logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    char buf[16384];
    va_list ap;
    (void)env;
    (void)instanceName;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message ? message : "", ap);
    va_end(ap);
    for (char *p = buf; *p; ++p)
        if (*p == '\n' || *p == '\r') *p = ' ';
    printf("LOG %d %s %s\n", (int)status, (category && *category) ? category : "-", buf);
    fflush(stdout);
}

typedef struct {
    void *lib;
    fmi2Component c;
    fmi2FMUstate state;
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2SetRealTYPE *SetReal;
    fmi2GetRealTYPE *GetReal;
    fmi2DoStepTYPE *DoStep;
    fmi2TerminateTYPE *Terminate;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
} Instance;

#define MAX_INSTANCES 8
static Instance g_inst[MAX_INSTANCES];
static fmi2CallbackFunctions g_callbacks = {host_logger, calloc, free, NULL, NULL};

#define LOAD(field, name)                                                           \
    in->field = (name##TYPE *)dlsym(in->lib, #name);                                \
    if (!in->field) {                                                               \
        fprintf(stderr, "minimal_host: symbol %s missing: %s\n", #name, dlerror()); \
        return 1;                                                                   \
    }

/* dlopen + resolve + instantiate. 0 = OK, 1 = loading error, 2 = instantiation failed. */
static int open_instance(Instance *in, const char *binary, const char *resources, const char *guid,
                         const char *name, int loggingOn)
{
    in->lib = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (!in->lib) {
        const char *err = dlerror();
        fprintf(stderr, "minimal_host: dlopen failed: %s\n", err);
        printf("DLOPEN FAILED %s\n", err);
        return 1;
    }
    LOAD(Instantiate, fmi2Instantiate)
    LOAD(FreeInstance, fmi2FreeInstance)
    LOAD(SetupExperiment, fmi2SetupExperiment)
    LOAD(EnterInitializationMode, fmi2EnterInitializationMode)
    LOAD(ExitInitializationMode, fmi2ExitInitializationMode)
    LOAD(SetReal, fmi2SetReal)
    LOAD(GetReal, fmi2GetReal)
    LOAD(DoStep, fmi2DoStep)
    LOAD(Terminate, fmi2Terminate)
    LOAD(SetDebugLogging, fmi2SetDebugLogging)
    LOAD(GetFMUstate, fmi2GetFMUstate)
    LOAD(SetFMUstate, fmi2SetFMUstate)
    LOAD(FreeFMUstate, fmi2FreeFMUstate)
    in->c = in->Instantiate(name, fmi2CoSimulation, guid, resources, &g_callbacks, fmi2False,
                            loggingOn ? fmi2True : fmi2False);
    return in->c ? 0 : 2;
}

static size_t parse_vrs(const char *p, fmi2ValueReference *vrs, size_t max, const char **rest)
{
    size_t n = 0;
    while (*p && n < max) {
        char *end;
        vrs[n++] = (fmi2ValueReference)strtoul(p, &end, 10);
        if (end == p) break;
        p = end;
        if (*p != ',') break;
        ++p;
    }
    if (rest) *rest = p;
    return n;
}

/* Runs one command on instance idx; sets *status. Returns 0, or 1 on a usage error. */
static int run_command(int idx, const char *cmd, int loggingOn, fmi2Status *status)
{
    Instance *in = &g_inst[idx];
    fmi2Status s = fmi2OK;
    if (strncmp(cmd, "fmu:", 4) == 0) {
        char *end;
        long n = strtol(cmd + 4, &end, 10);
        char buf[4096];
        if (n < 1 || n >= MAX_INSTANCES || *end != ':' || g_inst[n].c || strlen(end + 1) >= sizeof buf) {
            fprintf(stderr, "bad command %s\n", cmd);
            return 1;
        }
        strcpy(buf, end + 1);
        char *fields[4];
        char *p = buf;
        for (int k = 0; k < 4; ++k) {
            fields[k] = p;
            p = strchr(p, '|');
            if (k < 3) {
                if (!p) {
                    fprintf(stderr, "bad command %s\n", cmd);
                    return 1;
                }
                *p++ = '\0';
            }
        }
        int rc = open_instance(&g_inst[n], fields[0], fields[1], fields[2], fields[3], loggingOn);
        if (rc == 1) return 1;
        printf("INSTANTIATE@%ld %s\n", n, rc == 0 ? "OK" : "NULL");
        s = rc == 0 ? fmi2OK : fmi2Fatal;
    } else if (!in->c) {
        fprintf(stderr, "instance %d does not exist: %s\n", idx, cmd);
        return 1;
    } else if (strncmp(cmd, "setup:", 6) == 0) {
        s = in->SetupExperiment(in->c, fmi2False, 0.0, strtod(cmd + 6, NULL), fmi2False, 0.0);
    } else if (strcmp(cmd, "enter") == 0) {
        s = in->EnterInitializationMode(in->c);
    } else if (strcmp(cmd, "exit") == 0) {
        s = in->ExitInitializationMode(in->c);
    } else if (strcmp(cmd, "terminate") == 0) {
        s = in->Terminate(in->c);
    } else if (strncmp(cmd, "set:", 4) == 0) {
        char *end;
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(cmd + 4, &end, 10);
        if (*end != '=') {
            fprintf(stderr, "bad command %s\n", cmd);
            return 1;
        }
        fmi2Real v = strtod(end + 1, NULL);
        s = in->SetReal(in->c, &vr, 1, &v);
    } else if (strncmp(cmd, "step:", 5) == 0) {
        char *end;
        double t = strtod(cmd + 5, &end);
        double h = strtod(end + 1, NULL);
        s = in->DoStep(in->c, t, h, fmi2True);
    } else if (strncmp(cmd, "get:", 4) == 0) {
        fmi2ValueReference vrs[256];
        fmi2Real vals[256];
        size_t n = parse_vrs(cmd + 4, vrs, 256, NULL);
        s = in->GetReal(in->c, vrs, n, vals);
        if (s <= fmi2Warning)
            for (size_t k = 0; k < n; ++k) {
                if (idx == 0)
                    printf("GET %u %.17g\n", (unsigned)vrs[k], vals[k]);
                else
                    printf("GET@%d %u %.17g\n", idx, (unsigned)vrs[k], vals[k]);
            }
    } else if (strncmp(cmd, "copy:", 5) == 0) {
        /* copy:A:VR,..>B:VR,.. */
        fmi2ValueReference from[256], to[256];
        fmi2Real vals[256];
        char *end;
        long a = strtol(cmd + 5, &end, 10);
        if (*end != ':' || a < 0 || a >= MAX_INSTANCES || !g_inst[a].c) {
            fprintf(stderr, "bad command %s\n", cmd);
            return 1;
        }
        const char *rest;
        size_t n = parse_vrs(end + 1, from, 256, &rest);
        if (*rest != '>') {
            fprintf(stderr, "bad command %s\n", cmd);
            return 1;
        }
        long b = strtol(rest + 1, &end, 10);
        if (*end != ':' || b < 0 || b >= MAX_INSTANCES || !g_inst[b].c) {
            fprintf(stderr, "bad command %s\n", cmd);
            return 1;
        }
        size_t m = parse_vrs(end + 1, to, 256, NULL);
        if (m != n) {
            fprintf(stderr, "bad command %s (%zu sources, %zu targets)\n", cmd, n, m);
            return 1;
        }
        s = g_inst[a].GetReal(g_inst[a].c, from, n, vals);
        if (s <= fmi2Warning) {
            fmi2Status s2 = g_inst[b].SetReal(g_inst[b].c, to, n, vals);
            if (s2 > s) s = s2;
        }
    } else if (strncmp(cmd, "debug:", 6) == 0) {
        int on = atoi(cmd + 6);
        const char *cats = strchr(cmd + 6, ':');
        fmi2String list[32];
        char buf[1024];
        size_t n = 0;
        if (cats && strlen(cats + 1) < sizeof buf) {
            strcpy(buf, cats + 1);
            for (char *tok = strtok(buf, ","); tok && n < 32; tok = strtok(NULL, ",")) list[n++] = tok;
        }
        s = in->SetDebugLogging(in->c, on ? fmi2True : fmi2False, n, n ? list : NULL);
    } else if (strcmp(cmd, "savestate") == 0) {
        s = in->GetFMUstate(in->c, &in->state);
    } else if (strcmp(cmd, "restorestate") == 0) {
        s = in->SetFMUstate(in->c, in->state);
    } else {
        fprintf(stderr, "unknown command %s\n", cmd);
        return 1;
    }
    *status = s;
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 6) {
        fprintf(stderr, "usage: %s <binary.so> <resourceURI> <guid> <instanceName> <loggingOn> CMD...\n", argv[0]);
        return 1;
    }
    int loggingOn = atoi(argv[5]);
    int rc = open_instance(&g_inst[0], argv[1], argv[2], argv[3], argv[4], loggingOn);
    if (rc == 1) return 1;
    if (rc == 2) {
        printf("INSTANTIATE NULL\n");
        fflush(stdout);
        return 2;
    }
    printf("INSTANTIATE OK\n");
    fmi2Status worst = fmi2OK;
    for (int i = 6; i < argc && worst < fmi2Error; ++i) {
        const char *cmd = argv[i];
        int idx = 0;
        if (cmd[0] == '@') {
            char *end;
            idx = (int)strtol(cmd + 1, &end, 10);
            if (*end != ':' || idx < 0 || idx >= MAX_INSTANCES) {
                fprintf(stderr, "bad command %s\n", cmd);
                return 1;
            }
            cmd = end + 1;
        }
        fmi2Status s;
        if (run_command(idx, cmd, loggingOn, &s)) return 1;
        printf("STATUS %s %d\n", argv[i], (int)s);
        fflush(stdout);
        if (s > worst) worst = s;
    }
    if (worst < fmi2Fatal)
        for (int k = MAX_INSTANCES - 1; k >= 0; --k) {
            Instance *in = &g_inst[k];
            if (!in->c) continue;
            if (in->state) in->FreeFMUstate(in->c, &in->state);
            in->FreeInstance(in->c);
        }
    printf("DONE %d\n", (int)worst);
    fflush(stdout);
    return 0;
}
