/* FMI 2.0 forwarding shim in front of PythonFMU's binary (linux64).

   Why: PythonFMU 0.7's fmi2Instantiate decodes only "%20" in fmuResourceLocation. An
   importer that encodes the URI as RFC 3986 asks (fmpy: Path.as_uri()) turns a folder
   "café" into "caf%C3%A9", "50%" into "50%25", "#" into "%23": PythonFMU then looks for its
   resources in a folder that does not exist, findClass returns NULL without a Python
   exception, and it calls the NULL class (PySlaveInstance::initialize): a segfault before
   any code of the FMU runs. This shim decodes every percent escape, then calls PythonFMU's
   fmi2Instantiate, which `zpm build` bundles next to it under its soname REAL_LIBRARY;
   every other function is forwarded unchanged. The shim is linked against it (rpath
   $ORIGIN), so loading the shim fails exactly as loading PythonFMU's binary did (e.g.
   without libpython in the process); the calls go to this FMU's own copy, opened by path.

   Left as it is: a path that contains the three characters "%20" itself (PythonFMU turns
   them into a space after the decoding). */

#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef REAL_LIBRARY
#define REAL_LIBRARY "libpythonfmu-export.so"
#endif

static void* real_library(void)
{
    static void* lib = NULL;
    if (lib == NULL) {
        Dl_info info;
        if (dladdr((void*)&real_library, &info) == 0 || info.dli_fname == NULL) return NULL;
        const char* slash = strrchr(info.dli_fname, '/');
        size_t dir = slash == NULL ? 0 : (size_t)(slash - info.dli_fname) + 1;
        char* path = malloc(dir + sizeof(REAL_LIBRARY));
        if (path == NULL) return NULL;
        memcpy(path, info.dli_fname, dir);
        strcpy(path + dir, REAL_LIBRARY);
        lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        free(path);
    }
    return lib;
}

static void* real(const char* name)
{
    void* lib = real_library();
    return lib == NULL ? NULL : dlsym(lib, name);
}

static int hex(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* "file:///tmp/caf%C3%A9" -> "file:///tmp/café" (malloc'ed); "file://localhost/" ->
   "file:///" as PythonFMU strips exactly "file://". */
static char* decode_uri(const char* uri)
{
    const char* s = uri;
    size_t n = strlen(uri);
    char* out = malloc(n + 1);
    if (out == NULL) return NULL;
    char* o = out;
    if (strncmp(s, "file://localhost/", 17) == 0) {
        memcpy(o, "file://", 7);
        o += 7;
        s += 16;
    }
    while (*s) {
        int hi, lo;
        if (s[0] == '%' && (hi = hex(s[1])) >= 0 && (lo = hex(s[2])) >= 0) {
            *o++ = (char)(hi * 16 + lo);
            s += 3;
        } else {
            *o++ = *s++;
        }
    }
    *o = '\0';
    return out;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
    fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
    fmi2Boolean visible, fmi2Boolean loggingOn)
{
    fmi2InstantiateTYPE* f = (fmi2InstantiateTYPE*)real("fmi2Instantiate");
    if (f == NULL) return NULL;
    if (fmuResourceLocation == NULL || strncmp(fmuResourceLocation, "file:", 5) != 0) {
        return f(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible,
            loggingOn);
    }
    char* decoded = decode_uri(fmuResourceLocation);
    if (decoded == NULL) return NULL;
    fmi2Component c = f(instanceName, fmuType, fmuGUID, decoded, functions, visible, loggingOn);
    free(decoded);
    return c;
}

const char* fmi2GetTypesPlatform(void)
{
    fmi2GetTypesPlatformTYPE* f = (fmi2GetTypesPlatformTYPE*)real("fmi2GetTypesPlatform");
    return f == NULL ? fmi2TypesPlatform : f();
}

const char* fmi2GetVersion(void)
{
    fmi2GetVersionTYPE* f = (fmi2GetVersionTYPE*)real("fmi2GetVersion");
    return f == NULL ? fmi2Version : f();
}

void fmi2FreeInstance(fmi2Component c)
{
    fmi2FreeInstanceTYPE* f = (fmi2FreeInstanceTYPE*)real("fmi2FreeInstance");
    if (f != NULL) f(c);
}

/* The rest return an fmi2Status and only pass their arguments on. */
#define FORWARD(name, params, args)                                 \
    fmi2Status name params                                          \
    {                                                               \
        static name##TYPE* f = NULL;                                \
        if (f == NULL) f = (name##TYPE*)real(#name);                \
        return f == NULL ? fmi2Fatal : f args;                      \
    }

FORWARD(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n,
    const fmi2String categories[]), (c, on, n, categories))
FORWARD(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol,
    fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop),
    (c, tolDefined, tol, start, stopDefined, stop))
FORWARD(fmi2EnterInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2ExitInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2Terminate, (fmi2Component c), (c))
FORWARD(fmi2Reset, (fmi2Component c), (c))
FORWARD(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
    fmi2Real v[]), (c, vr, n, v))
FORWARD(fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
    fmi2Integer v[]), (c, vr, n, v))
FORWARD(fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
    fmi2Boolean v[]), (c, vr, n, v))
FORWARD(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
    fmi2String v[]), (c, vr, n, v))
FORWARD(fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Real v[]), (c, vr, n, v))
FORWARD(fmi2SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer v[]), (c, vr, n, v))
FORWARD(fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Boolean v[]), (c, vr, n, v))
FORWARD(fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2String v[]), (c, vr, n, v))
FORWARD(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate* s), (c, s))
FORWARD(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))
FORWARD(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate* s), (c, s))
FORWARD(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t* size),
    (c, s, size))
FORWARD(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[],
    size_t size), (c, s, bytes, size))
FORWARD(fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte bytes[], size_t size,
    fmi2FMUstate* s), (c, bytes, size, s))
FORWARD(fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[],
    size_t nu, const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]),
    (c, u, nu, z, nz, dv, dz))
FORWARD(fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[],
    size_t n, const fmi2Integer order[], const fmi2Real v[]), (c, vr, n, order, v))
FORWARD(fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[],
    size_t n, const fmi2Integer order[], fmi2Real v[]), (c, vr, n, order, v))
FORWARD(fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior),
    (c, t, h, noSetPrior))
FORWARD(fmi2CancelStep, (fmi2Component c), (c))
FORWARD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status* v), (c, k, v))
FORWARD(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Real* v), (c, k, v))
FORWARD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer* v),
    (c, k, v))
FORWARD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean* v),
    (c, k, v))
FORWARD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String* v),
    (c, k, v))
