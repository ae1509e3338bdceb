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

#define LOAD(name)                                                                  \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                             \
    if (!name) {                                                                    \
        fprintf(stderr, "minimal_host: symbol %s missing: %s\n", #name, dlerror()); \
        return 1;                                                                   \
    }

int main(int argc, char **argv)
{
    if (argc < 6) {
        fprintf(stderr, "usage: %s <binary.so> <resourceURI> <guid> <instanceName> <loggingOn> CMD...\n", argv[0]);
        return 1;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        const char *err = dlerror();
        fprintf(stderr, "minimal_host: dlopen failed: %s\n", err);
        printf("DLOPEN FAILED %s\n", err);
        return 1;
    }
    LOAD(fmi2Instantiate)
    LOAD(fmi2FreeInstance)
    LOAD(fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode)
    LOAD(fmi2SetReal)
    LOAD(fmi2GetReal)
    LOAD(fmi2DoStep)
    LOAD(fmi2Terminate)

    static fmi2CallbackFunctions callbacks = {host_logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate(argv[4], fmi2CoSimulation, argv[3], argv[2], &callbacks, fmi2False,
                                      atoi(argv[5]) ? fmi2True : fmi2False);
    if (!c) {
        printf("INSTANTIATE NULL\n");
        fflush(stdout);
        return 2;
    }
    printf("INSTANTIATE OK\n");
    fmi2Status worst = fmi2OK;
    for (int i = 6; i < argc && worst < fmi2Error; ++i) {
        const char *cmd = argv[i];
        fmi2Status s;
        if (strncmp(cmd, "setup:", 6) == 0) {
            s = fmi2SetupExperiment(c, fmi2False, 0.0, strtod(cmd + 6, NULL), fmi2False, 0.0);
        } else if (strcmp(cmd, "enter") == 0) {
            s = fmi2EnterInitializationMode(c);
        } else if (strcmp(cmd, "exit") == 0) {
            s = fmi2ExitInitializationMode(c);
        } else if (strcmp(cmd, "terminate") == 0) {
            s = fmi2Terminate(c);
        } else if (strncmp(cmd, "set:", 4) == 0) {
            char *end;
            fmi2ValueReference vr = (fmi2ValueReference)strtoul(cmd + 4, &end, 10);
            if (*end != '=') {
                fprintf(stderr, "bad command %s\n", cmd);
                return 1;
            }
            fmi2Real v = strtod(end + 1, NULL);
            s = fmi2SetReal(c, &vr, 1, &v);
        } else if (strncmp(cmd, "step:", 5) == 0) {
            char *end;
            double t = strtod(cmd + 5, &end);
            double h = strtod(end + 1, NULL);
            s = fmi2DoStep(c, t, h, fmi2True);
        } else if (strncmp(cmd, "get:", 4) == 0) {
            fmi2ValueReference vrs[256];
            fmi2Real vals[256];
            size_t n = 0;
            const char *p = cmd + 4;
            while (*p && n < 256) {
                char *end;
                vrs[n++] = (fmi2ValueReference)strtoul(p, &end, 10);
                p = (*end == ',') ? end + 1 : end;
                if (end == p && *p) break;
            }
            s = fmi2GetReal(c, vrs, n, vals);
            if (s <= fmi2Warning)
                for (size_t k = 0; k < n; ++k) printf("GET %u %.17g\n", (unsigned)vrs[k], vals[k]);
        } else {
            fprintf(stderr, "unknown command %s\n", cmd);
            return 1;
        }
        printf("STATUS %s %d\n", cmd, (int)s);
        fflush(stdout);
        if (s > worst) worst = s;
    }
    if (worst < fmi2Fatal) fmi2FreeInstance(c);
    printf("DONE %d\n", (int)worst);
    fflush(stdout);
    return 0;
}
