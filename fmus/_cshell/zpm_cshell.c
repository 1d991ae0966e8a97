/* zpm_cshell.c: the one FMI 2.0 Co-Simulation shell of every generated zpm C FMU.
 *
 * Nothing here is a model. What an FMU computes comes from two generated files
 * (cosim/cgen/build.py, `zpm build --backend c`):
 *   zpm_model.h      identity, sizes and the variable tables by value reference (name, type,
 *                    causality, unit, start, min, max) written from zpm_models.interfaces;
 *   <model>_gen.c    the CasADi Functions init, pre, sub, post, out, chk traced on the
 *                    zpm_models kernels (cosim/cgen/models.py), all of the arguments
 *                    (x, v, t, h, c, dt, seg): x the internal state, v every variable.
 * The math functions are called through the pointers of zpm_libm.h (set at fmi2Instantiate),
 * so the binary needs no libm linked (fmpy compile's CMake project links none).
 *
 * A doStep of size h runs pre, then ceil(h / max_internal_step) RK4 sub-steps (as
 * ZpmSlave.rk4 in fmus/_common/fmu_common.py), then post. Outputs: a FEEDTHROUGH model
 * evaluates out on demand from the current inputs; the others at initialization and after
 * each step. A model with a resource (HAS_SEG: the guidance's nominal) gets the table of
 * the String parameter VR_SEG_FILE read at exitInitializationMode and passes the segment
 * containing t (plain lookup, no physics) as seg.
 *
 * Bad values as the Python FMUs (fmus/_common/fmu_common.py): not stored, logged with the
 * variable's name and allowed range, and every doStep is refused with fmi2Discard until a
 * valid value is set (inputs) or fmi2Reset (parameters). Unlike PythonFMU the set and get
 * functions also return fmi2Error, and so does exitInitializationMode when a check of chk
 * (cross-field parameter checks, cosim/cgen/checks.py) refuses. The FMU state is the plain State struct (also serialized).
 */
#ifndef _POSIX_C_SOURCE
#define _POSIX_C_SOURCE 200809L /* dlopen under -std=c99 */
#endif
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "zpm_libm.h"
#include "zpm_model.h"

/* ------------------------------------------------------------------ libm (zpm_libm.h) */
#if defined(__GLIBC__)
#include <dlfcn.h>
#define ZPM_LIBM_DEF(f) zpm_libm_f1 zpm_libm_##f = NULL;
#define ZPM_LIBM_DEF2(f) zpm_libm_f2 zpm_libm_##f = NULL;
ZPM_LIBM_F1(ZPM_LIBM_DEF)
ZPM_LIBM_F2(ZPM_LIBM_DEF2)

int zpm_libm_load(void) {
    static void *lib = NULL;
    void *p;
    if (lib != NULL) return 0;
    p = dlopen("libm.so.6", RTLD_NOW | RTLD_LOCAL);
    if (p == NULL) return 1;
#define ZPM_LIBM_SYM(f)                                                                    \
    {                                                                                      \
        void *q = dlsym(p, #f);                                                            \
        if (q == NULL) return 1;                                                           \
        memcpy(&zpm_libm_##f, &q, sizeof q); /* POSIX: object to function pointer */     \
    }
    ZPM_LIBM_F1(ZPM_LIBM_SYM)
    ZPM_LIBM_F2(ZPM_LIBM_SYM)
    lib = p;
    return 0;
}
#else /* the math functions are in the C library: the pointers are the functions */
#define ZPM_LIBM_DEF(f) zpm_libm_f1 zpm_libm_##f = (f);
#define ZPM_LIBM_DEF2(f) zpm_libm_f2 zpm_libm_##f = (f);
ZPM_LIBM_F1(ZPM_LIBM_DEF)
ZPM_LIBM_F2(ZPM_LIBM_DEF2)

int zpm_libm_load(void) { return 0; }
#endif

#define STATE_MAGIC 0x7a706d47u /* "zpmG" */
#define STR_MAX 1024
#define PHASES 6

enum { F_INIT, F_PRE, F_SUB, F_POST, F_OUT, F_CHK };

typedef int (*zpm_fn)(const casadi_real **arg, casadi_real **res, casadi_int *iw,
                      casadi_real *w, int mem);
static const zpm_fn FN[PHASES] = {ZPM_INIT, ZPM_PRE, ZPM_SUB, ZPM_POST, ZPM_OUT, ZPM_CHK};

typedef struct {
    unsigned magic;
    double v[N_VARS];          /* values by value reference (Booleans, Integers as doubles) */
    unsigned char err[N_VARS]; /* refused value pending for this variable */
    char str[STR_MAX];         /* the String parameter (VR_SEG_FILE), if any */
    double x[N_X];             /* internal state of the generated functions */
    double time, h_last;
    int initialized, in_init, dirty, param_err, out_err;
} State;

typedef struct {
    int m;          /* knots */
    int w, nc;      /* doubles per segment, constants */
    double *knots;  /* m */
    double *coef;   /* (m - 1) w */
    double *consts; /* nc */
    char path[STR_MAX];
} Table;

typedef struct {
    State s;
    Table tab;
    fmi2CallbackFunctions cb;
    char name[256];
    char resources[STR_MAX];
    int logging;
    const casadi_real *arg[SZ_ARG];
    casadi_real *res[SZ_RES];
    casadi_int iw[SZ_IW];
    casadi_real w[SZ_W];
    double seg[N_SEG];
} Inst;

/* ------------------------------------------------------------------ logging */
static void fmt_real(char *buf, size_t n, double x) {
    /* shortest of %.15g / %.17g that reads back as x, like Python's repr */
    snprintf(buf, n, "%.15g", x);
    if (strtod(buf, NULL) != x) snprintf(buf, n, "%.17g", x);
    if (isfinite(x) && !strpbrk(buf, ".en")) strncat(buf, ".0", n - strlen(buf) - 1);
    if (isnan(x)) snprintf(buf, n, "nan");
}

static void logmsg(Inst *c, fmi2Status status, const char *fmt, ...) {
    char msg[2048];
    va_list args;
    if (!c->logging || c->cb.logger == NULL) return;
    va_start(args, fmt);
    vsnprintf(msg, sizeof msg, fmt, args);
    va_end(args);
    for (char *q = msg; *q; q++)
        if (*q == '%') *q = ' '; /* the logger treats the message as a format */
    c->cb.logger(c->cb.componentEnvironment, c->name, status,
                 status == fmi2OK ? "logAll" : (status == fmi2Warning ? "logStatusWarning"
                                                                      : "logStatusError"),
                 msg);
}

static const char *type_name(char t) {
    return t == 'R' ? "Real" : t == 'I' ? "Integer" : t == 'B' ? "Boolean" : "String";
}

static void describe_range(char *buf, size_t n, int vr) {
    const char *u = VAR_UNIT[vr];
    int unit = u[0] && strcmp(u, "1");
    if (VAR_TYPE[vr] == 'B' || VAR_TYPE[vr] == 'S') {
        snprintf(buf, n, "a %s", type_name(VAR_TYPE[vr]));
    } else if (isinf(VAR_MIN[vr]) && isinf(VAR_MAX[vr])) {
        snprintf(buf, n, "finite");
    } else {
        snprintf(buf, n, "finite and in %s%g, %g]%s%s", VAR_LO_OPEN[vr] ? "(" : "[",
                 VAR_MIN[vr], VAR_MAX[vr], unit ? " " : "", unit ? u : "");
    }
}

/* ------------------------------------------------------------------ generated functions */
static int call(Inst *c, int f, const double *x, double t, double h, double cc, double dt,
                double *out) {
    double ht[4] = {t, h, cc, dt};
    c->arg[0] = x;
    c->arg[1] = c->s.v;
    c->arg[2] = &ht[0];
    c->arg[3] = &ht[1];
    c->arg[4] = &ht[2];
    c->arg[5] = &ht[3];
    c->arg[6] = c->seg;
    c->res[0] = out;
    return FN[f](c->arg, c->res, c->iw, c->w, 0);
}

static int all_finite(const double *x, int n) {
    for (int k = 0; k < n; k++)
        if (!isfinite(x[k])) return 0;
    return 1;
}

/* ------------------------------------------------------------------ resource table */
static void table_free(Table *t) {
    free(t->knots);
    free(t->coef);
    free(t->consts);
    memset(t, 0, sizeof *t);
}

#if HAS_SEG
/* FNV-1a over the file's 64-bit little-endian words (zero-padded), then its length
 * (cosim/cgen/nominal.py file_hash); 0 if the file cannot be read. */
static int file_hash(const char *path, unsigned long long *out) {
    unsigned char buf[8];
    unsigned long long h = 0xCBF29CE484222325ull, len = 0;
    size_t n;
    FILE *fp = fopen(path, "rb");
    if (fp == NULL) return 0;
    while ((n = fread(buf, 1, 8, fp)) > 0) {
        unsigned long long w = 0;
        for (size_t k = 0; k < 8; k++) w |= (unsigned long long)(k < n ? buf[k] : 0) << (8 * k);
        h = (h ^ w) * 0x100000001B3ull;
        len += n;
    }
    fclose(fp);
    *out = (h ^ len) * 0x100000001B3ull;
    return 1;
}
#endif

/* The table of the String parameter (a nominal .npz, as for the Python FMU): the file
 * "<name>.seg" next to it, else "<basename>.seg" in resources/ (where the default is),
 * written by cosim/cgen/nominal.py: "ZPMSEG1\n", int32 m, w, nc, uint64 hash of the .npz,
 * then doubles knots[m], coef[(m-1) w], consts[nc]. A table whose hash is not that of the
 * named .npz (if it exists) is refused. Returns 0 or logs why not. */
static int table_load(Inst *c) {
#if HAS_SEG
    char path[2 * STR_MAX + 16], npz[2 * STR_MAX + 16];
    char magic[8];
    int hdr[3];
    unsigned long long hash, have;
    FILE *fp;
    Table *t = &c->tab;
    const char *name = c->s.str;
    const char *base = strrchr(name, '/') ? strrchr(name, '/') + 1 : name;
    int named_exists;
    if (name[0] == '/') snprintf(npz, sizeof npz, "%s", name);
    else snprintf(npz, sizeof npz, "%s/%s", c->resources, name);
    snprintf(path, sizeof path, "%s.seg", npz);
    fp = fopen(path, "rb");
    if (fp == NULL) {
        snprintf(path, sizeof path, "%s/%s.seg", c->resources, base);
        fp = fopen(path, "rb");
    }
    if (fp == NULL) {
        logmsg(c, fmi2Error, "%s = '%s' (%s) refused: no table %s.seg beside it or in the "
               "FMU's resources (write it with python -m cosim.cgen.nominal %s)",
               VAR_NAME[VR_SEG_FILE], name, npz, npz, npz);
        return 1;
    }
    if (fread(magic, 1, 8, fp) != 8 || memcmp(magic, "ZPMSEG1\n", 8) != 0 ||
        fread(hdr, sizeof(int), 3, fp) != 3 || fread(&hash, sizeof hash, 1, fp) != 1 ||
        hdr[0] < 2 || hdr[1] < 0 || hdr[2] < 0 || 3 + hdr[2] + hdr[1] != N_SEG) {
        fclose(fp);
        logmsg(c, fmi2Error, "%s = '%s' (%s) refused: not a table of this FMU (%d doubles per "
               "segment expected)", VAR_NAME[VR_SEG_FILE], name, path, N_SEG);
        return 1;
    }
    named_exists = file_hash(npz, &have);
    if (named_exists && have != hash) {
        fclose(fp);
        logmsg(c, fmi2Error, "%s = '%s' refused: the table %s was not exported from this file "
               "(re-export it with python -m cosim.cgen.nominal %s)", VAR_NAME[VR_SEG_FILE],
               name, path, npz);
        return 1;
    }
    if (t->knots && strcmp(t->path, path) == 0) {
        fclose(fp);
        return 0;
    }
    table_free(t);
    t->m = hdr[0];
    t->w = hdr[1];
    t->nc = hdr[2];
    t->knots = malloc(sizeof(double) * (size_t)t->m);
    t->coef = malloc(sizeof(double) * (size_t)(t->m - 1) * (size_t)t->w + 1);
    t->consts = malloc(sizeof(double) * (size_t)t->nc + 1);
    if (!t->knots || !t->coef || !t->consts ||
        fread(t->knots, sizeof(double), (size_t)t->m, fp) != (size_t)t->m ||
        fread(t->coef, sizeof(double), (size_t)(t->m - 1) * t->w, fp) !=
            (size_t)(t->m - 1) * t->w ||
        fread(t->consts, sizeof(double), (size_t)t->nc, fp) != (size_t)t->nc) {
        fclose(fp);
        table_free(t);
        logmsg(c, fmi2Error, "%s = '%s' (%s) refused: file truncated", VAR_NAME[VR_SEG_FILE],
               name, path);
        return 1;
    }
    fclose(fp);
    for (int k = 1; k < t->m; k++)
        if (!(t->knots[k] > t->knots[k - 1])) {
            table_free(t);
            logmsg(c, fmi2Error, "%s = '%s' refused: knots not strictly increasing",
                   VAR_NAME[VR_SEG_FILE], name);
            return 1;
        }
    snprintf(t->path, sizeof t->path, "%s", path);
#else
    (void)c;
#endif
    return 0;
}

/* seg = [t_k, t0, tf, consts, coef of the segment holding t (clamped to [t0, tf])] */
static void table_segment(Inst *c, double t) {
#if HAS_SEG
    Table *tb = &c->tab;
    int lo = 0, hi, k;
    double tr = t;
    if (tb->knots == NULL) return;
    hi = tb->m;
    if (!(tb->knots[0] <= tr && tr <= tb->knots[tb->m - 1]))
        tr = fmin(fmax(tr, tb->knots[0]), tb->knots[tb->m - 1]);
    while (lo < hi) { /* bisect_right */
        int mid = (lo + hi) / 2;
        if (tr < tb->knots[mid]) hi = mid;
        else lo = mid + 1;
    }
    k = lo - 1;
    if (k >= tb->m - 1) k = tb->m - 2;
    if (k < 0) k = 0;
    c->seg[0] = tb->knots[k];
    c->seg[1] = tb->knots[0];
    c->seg[2] = tb->knots[tb->m - 1];
    memcpy(c->seg + 3, tb->consts, sizeof(double) * (size_t)tb->nc);
    memcpy(c->seg + 3 + tb->nc, tb->coef + (size_t)k * tb->w, sizeof(double) * (size_t)tb->w);
#else
    (void)c;
    (void)t;
#endif
}

/* ------------------------------------------------------------------ model */
static void reset_state(State *s) {
    memset(s, 0, sizeof *s);
    s->magic = STATE_MAGIC;
    for (int i = 0; i < N_VARS; i++) {
        s->v[i] = VAR_START[i];
        if (VAR_TYPE[i] == 'S') snprintf(s->str, sizeof s->str, "%s", VAR_START_STR[i]);
    }
    s->dirty = 1;
}

/* outputs from x at the FMU time into v; 0, or 1 (logged, outputs kept) if not finite */
static int outputs(Inst *c, const double *x, double h) {
    double o[N_OUT];
    State *s = &c->s;
    table_segment(c, s->time);
    if (call(c, F_OUT, x, s->time, h, 0.0, 0.0, o) || !all_finite(o, N_OUT)) {
        logmsg(c, fmi2Error, "outputs not finite at t = %.17g s (inputs out of the model's "
               "domain)", s->time);
        s->out_err = 1;
        return 1;
    }
    s->out_err = 0;
    for (int k = 0; k < N_OUT; k++) s->v[OUT_VR[k]] = o[k];
    return 0;
}

static void refresh(Inst *c) {
    State *s = &c->s;
    if (!s->dirty) return;
    s->dirty = 0;
    if (s->initialized) {
        if (FEEDTHROUGH && !s->param_err) outputs(c, s->x, 0.0);
    } else if (s->in_init && !s->param_err) { /* preview of the initial outputs */
        double x[N_X];
        int err = s->out_err;
        if (HAS_SEG && table_load(c)) return;
        table_segment(c, s->time);
        if (call(c, F_INIT, s->x, s->time, 0.0, 0.0, 0.0, x) == 0) outputs(c, x, 0.0);
        s->out_err = err; /* errors are reported by exitInitializationMode */
    }
}

static int pending(const State *s) {
    if (s->param_err || s->out_err) return 1;
    for (int i = 0; i < N_VARS; i++)
        if (s->err[i]) return 1;
    return 0;
}

/* ------------------------------------------------------------------ set/get helpers */
static fmi2Status refuse(Inst *c, fmi2ValueReference vr, const char *val) {
    char range[192];
    State *s = &c->s;
    if (VAR_CAUSALITY[vr] == 'o') {
        logmsg(c, fmi2Error, "%s is an output and cannot be set (got %s)", VAR_NAME[vr], val);
        s->err[vr] = 1;
        return fmi2Error;
    }
    if (VAR_CAUSALITY[vr] == 'p' && s->initialized) {
        logmsg(c, fmi2Error, "%s is a fixed parameter and cannot be changed after "
               "initialization (got %s); reset the instance", VAR_NAME[vr], val);
        s->param_err = 1;
        return fmi2Error;
    }
    describe_range(range, sizeof range, (int)vr);
    logmsg(c, fmi2Error, "%s = %s rejected: must be %s", VAR_NAME[vr], val, range);
    if (VAR_CAUSALITY[vr] == 'p') s->param_err = 1;
    else s->err[vr] = 1;
    return fmi2Error;
}

static fmi2Status set_value(Inst *c, fmi2ValueReference vr, double x, char type) {
    char val[40];
    State *s = &c->s;
    s->dirty = 1;
    if (type == 'B') snprintf(val, sizeof val, "%s", x != 0.0 ? "True" : "False");
    else if (type == 'I') snprintf(val, sizeof val, "%.0f", x);
    else fmt_real(val, sizeof val, x);
    if (vr >= N_VARS) {
        logmsg(c, fmi2Error, "set%s: unknown value reference %u (this FMU has %d) (value %s)",
               type_name(type), vr, N_VARS, val);
        return fmi2Error;
    }
    if (VAR_TYPE[vr] != type) {
        logmsg(c, fmi2Error, "set%s: value reference %u is %s, a %s variable, not %s (value "
               "%s)", type_name(type), vr, VAR_NAME[vr], type_name(VAR_TYPE[vr]),
               type_name(type), val);
        return fmi2Error;
    }
    if (VAR_CAUSALITY[vr] == 'o' || (VAR_CAUSALITY[vr] == 'p' && s->initialized))
        return refuse(c, vr, val);
    if (type != 'B' && !(isfinite(x) && (VAR_LO_OPEN[vr] ? VAR_MIN[vr] < x : VAR_MIN[vr] <= x)
                         && x <= VAR_MAX[vr]))
        return refuse(c, vr, val);
    s->v[vr] = x;
    s->err[vr] = 0;
    return fmi2OK;
}

static fmi2Status get_values(Inst *c, const fmi2ValueReference vr[], size_t n, char type,
                             double *out) {
    fmi2Status st = fmi2OK;
    refresh(c);
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_VARS || VAR_TYPE[vr[k]] != type) {
            if (vr[k] >= N_VARS)
                logmsg(c, fmi2Error, "get%s: unknown value reference %u (this FMU has %d)",
                       type_name(type), vr[k], N_VARS);
            else
                logmsg(c, fmi2Error, "get%s: value reference %u is %s, a %s variable, not %s",
                       type_name(type), vr[k], VAR_NAME[vr[k]], type_name(VAR_TYPE[vr[k]]),
                       type_name(type));
            out[k] = 0.0;
            st = fmi2Error;
        } else {
            out[k] = c->s.v[vr[k]];
        }
    }
    return st;
}

/* ------------------------------------------------------------------ FMI: common */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                               const fmi2String cat[]) {
    (void)n;
    (void)cat;
    ((Inst *)c)->logging = on != fmi2False;
    return fmi2OK;
}

static void resources_dir(Inst *c, const char *uri) {
    /* file:///abs/path or file:/abs/path, percent-escapes of the URI decoded */
    const char *p = uri ? uri : "";
    char *q = c->resources;
    if (strncmp(p, "file://", 7) == 0) p += 7;
    else if (strncmp(p, "file:", 5) == 0) p += 5;
    while (*p && q < c->resources + STR_MAX - 1) {
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            *q++ = (char)strtol(hex, NULL, 16);
            p += 3;
        } else {
            *q++ = *p++;
        }
    }
    *q = 0;
    if (q > c->resources && q[-1] == '/') q[-1] = 0;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    (void)visible;
    Inst *c = calloc(1, sizeof *c);
    if (c == NULL) return NULL;
    if (cb) c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : MODEL_NAME);
    c->logging = logging != fmi2False;
    if (type != fmi2CoSimulation) {
        logmsg(c, fmi2Error, "fmi2Instantiate: only Co-Simulation is supported");
        free(c);
        return NULL;
    }
    if (guid == NULL || strcmp(guid, MODEL_GUID) != 0) {
        logmsg(c, fmi2Error, "fmi2Instantiate: GUID %s does not match %s",
               guid ? guid : "(null)", MODEL_GUID);
        free(c);
        return NULL;
    }
    if (zpm_libm_load()) {
        logmsg(c, fmi2Error, "fmi2Instantiate: cannot load the math functions from libm.so.6");
        free(c);
        return NULL;
    }
    resources_dir(c, resources);
    reset_state(&c->s);
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c == NULL) return;
    table_free(&((Inst *)c)->tab);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    (void)tolDef;
    (void)tol;
    (void)stopDef;
    (void)stop;
    Inst *i = c;
    if (!isfinite(start)) {
        logmsg(i, fmi2Error, "setupExperiment: startTime = %g must be finite", start);
        i->s.param_err = 1;
        return fmi2Error;
    }
    i->s.time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ((Inst *)c)->s.in_init = 1;
    ((Inst *)c)->s.dirty = 1;
    return fmi2OK;
}

/* The model's parameter checks (chk, on x from init): each failed one logged as
 * "<variable> = <values> rejected: <rule>"; 1 if any failed. */
static int checks_fail(Inst *c, const double *x) {
    double f[N_CHK > 0 ? N_CHK : 1];
    int bad = 0;
    if (call(c, F_CHK, x, c->s.time, 0.0, 0.0, 0.0, f)) return 1;
    for (int k = 0; k < N_CHK; k++) {
        char val[512], one[40];
        if (f[k] == 0.0) continue;
        bad = 1;
        val[0] = 0;
        for (int j = 0; j < CHK_NV[k]; j++) {
            fmt_real(one, sizeof one, c->s.v[CHK_VR[k] + j]);
            strncat(val, j ? ", " : (CHK_NV[k] > 1 ? "[" : ""), sizeof val - strlen(val) - 1);
            strncat(val, one, sizeof val - strlen(val) - 1);
        }
        if (CHK_NV[k] > 1) strncat(val, "]", sizeof val - strlen(val) - 1);
        logmsg(c, fmi2Error, "%s = %s rejected: %s", CHK_NAME[k], val, CHK_RULE[k]);
    }
    return bad;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Inst *i = c;
    State *s = &i->s;
    if (!s->param_err && HAS_SEG && table_load(i)) s->param_err = 1;
    if (!s->param_err) {
        double x[N_X];
        table_segment(i, s->time);
        if (call(i, F_INIT, s->x, s->time, 0.0, 0.0, 0.0, x) == 0 && all_finite(x, N_X)) {
            memcpy(s->x, x, sizeof x);
            if (checks_fail(i, x)) s->param_err = 1;
            else if (!FEEDTHROUGH) outputs(i, s->x, 0.0);
        } else {
            logmsg(i, fmi2Error, "exitInitializationMode: initial state not finite");
            s->param_err = 1;
        }
    }
    s->initialized = 1;
    s->in_init = 0;
    s->dirty = 1;
    return s->param_err ? fmi2Error : fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    (void)c;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    reset_state(&((Inst *)c)->s);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       fmi2Real v[]) {
    return get_values(c, vr, n, 'R', v);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer v[]) {
    fmi2Status st = fmi2OK;
    for (size_t k = 0; k < n; k++) {
        double x;
        if (get_values(c, &vr[k], 1, 'I', &x) != fmi2OK) st = fmi2Error;
        v[k] = (fmi2Integer)x;
    }
    return st;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean v[]) {
    fmi2Status st = fmi2OK;
    for (size_t k = 0; k < n; k++) {
        double x;
        if (get_values(c, &vr[k], 1, 'B', &x) != fmi2OK) st = fmi2Error;
        v[k] = x != 0.0 ? fmi2True : fmi2False;
    }
    return st;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String v[]) {
    Inst *i = c;
    fmi2Status st = fmi2OK;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] < N_VARS && VAR_TYPE[vr[k]] == 'S') {
            v[k] = i->s.str;
        } else {
            logmsg(i, fmi2Error, "getString: value reference %u is not a String variable",
                   vr[k]);
            v[k] = "";
            st = fmi2Error;
        }
    }
    return st;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real v[]) {
    fmi2Status st = fmi2OK;
    for (size_t k = 0; k < n; k++)
        if (set_value(c, vr[k], v[k], 'R') != fmi2OK) st = fmi2Error;
    return st;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer v[]) {
    fmi2Status st = fmi2OK;
    for (size_t k = 0; k < n; k++)
        if (set_value(c, vr[k], (double)v[k], 'I') != fmi2OK) st = fmi2Error;
    return st;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean v[]) {
    fmi2Status st = fmi2OK;
    for (size_t k = 0; k < n; k++)
        if (set_value(c, vr[k], v[k] ? 1.0 : 0.0, 'B') != fmi2OK) st = fmi2Error;
    return st;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String v[]) {
    Inst *i = c;
    fmi2Status st = fmi2OK;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] < N_VARS && VAR_TYPE[vr[k]] == 'S' && !i->s.initialized && v[k] &&
            strlen(v[k]) < STR_MAX) {
            snprintf(i->s.str, sizeof i->s.str, "%s", v[k]);
            i->s.dirty = 1;
        } else if (vr[k] < N_VARS && VAR_TYPE[vr[k]] == 'S' && i->s.initialized) {
            st = refuse(i, vr[k], v[k] ? v[k] : "(null)");
        } else {
            logmsg(i, fmi2Error, "setString: value reference %u is not a String variable, or "
                   "the string is longer than %d", vr[k], STR_MAX - 1);
            st = fmi2Error;
        }
    }
    return st;
}

/* FMU state: the whole State struct (plain data), also as its serialized form */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    State *s = *state ? (State *)*state : malloc(sizeof(State));
    if (s == NULL) return fmi2Error;
    *s = ((Inst *)c)->s;
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    const State *s = state;
    Inst *i = c;
    if (s == NULL || s->magic != STATE_MAGIC) {
        logmsg(i, fmi2Error, "setFMUstate: invalid state refused");
        return fmi2Error;
    }
    i->s = *s;
    i->s.dirty = 1;
    if (HAS_SEG && i->s.initialized && !i->s.param_err && table_load(i)) {
        i->s.param_err = 1;
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    free(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c;
    (void)state;
    *size = sizeof(State);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte data[],
                                 size_t size) {
    if (size < sizeof(State)) {
        logmsg(c, fmi2Error, "serializeFMUstate: buffer of %zu bytes, need %zu", size,
               sizeof(State));
        return fmi2Error;
    }
    memcpy(data, state, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte data[], size_t size,
                                   fmi2FMUstate *state) {
    State *s;
    unsigned magic = 0;
    if (size == sizeof(State)) memcpy(&magic, data, sizeof magic);
    if (magic != STATE_MAGIC) {
        logmsg(c, fmi2Error, "deSerializeFMUstate: not a state of this FMU (%zu bytes)", size);
        return fmi2Error;
    }
    s = malloc(sizeof(State));
    if (s == NULL) return fmi2Error;
    memcpy(s, data, sizeof(State));
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                        size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real du[], fmi2Real dz[]) {
    (void)u;
    (void)nu;
    (void)z;
    (void)nz;
    (void)du;
    (void)dz;
    logmsg(c, fmi2Error, "getDirectionalDerivative is not provided");
    return fmi2Error;
}

/* ------------------------------------------------------------------ FMI: co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t n, const fmi2Integer order[],
                                       const fmi2Real v[]) {
    (void)vr;
    (void)n;
    (void)order;
    (void)v;
    logmsg(c, fmi2Error, "setRealInputDerivatives: canInterpolateInputs is false");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t n, const fmi2Integer order[], fmi2Real v[]) {
    (void)vr;
    (void)n;
    (void)order;
    (void)v;
    logmsg(c, fmi2Error, "getRealOutputDerivatives: maxOutputDerivativeOrder is 0");
    return fmi2Error;
}

static fmi2Status refused(Inst *i, double t) {
    State *s = &i->s;
    for (int k = 0; k < N_VARS; k++)
        if (s->err[k])
            logmsg(i, fmi2Error, "doStep at t = %.17g s refused: %s holds a rejected value",
                   t, VAR_NAME[k]);
    if (s->param_err)
        logmsg(i, fmi2Error, "doStep at t = %.17g s refused: a parameter was rejected (reset "
               "the instance)", t);
    if (s->out_err)
        logmsg(i, fmi2Error, "doStep at t = %.17g s refused: outputs not finite", t);
    return fmi2Discard;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    (void)noSetPrior;
    Inst *i = c;
    State *s = &i->s;
    double x[N_X], dt;
    long nsub = 1;
    if (!(isfinite(h) && h > 0.0)) {
        char val[40];
        fmt_real(val, sizeof val, h);
        logmsg(i, fmi2Error, "doStep: step_size = %s rejected: must be finite and > 0 s", val);
        return fmi2Discard;
    }
    if (!s->initialized) {
        logmsg(i, fmi2Error, "doStep called before exitInitializationMode");
        return fmi2Error;
    }
    if (fabs(t - s->time) > 1e-9 * fmax(1.0, fabs(s->time))) {
        logmsg(i, fmi2Error, "doStep: currentCommunicationPoint = %.17g does not match the "
               "FMU time %.17g s (roll back with fmi2SetFMUstate first)", t, s->time);
        return fmi2Discard;
    }
    if (pending(s) && s->dirty) refresh(i); /* new inputs may clear an output error */
    if (pending(s)) return refused(i, t);
    if (VR_DT_MAX >= 0) {
        double ratio = h / s->v[VR_DT_MAX < 0 ? 0 : VR_DT_MAX];
        if (!(ratio <= MAX_SUBSTEPS)) {
            logmsg(i, fmi2Error, "doStep at t = %.17g s refused: step_size = %.17g s would "
                   "need %.3g internal steps of at most %s; at most %d are allowed per doStep",
                   t, h, ratio, VAR_NAME[VR_DT_MAX < 0 ? 0 : VR_DT_MAX], MAX_SUBSTEPS);
            return fmi2Discard;
        }
        nsub = (long)ceil(ratio - 1e-9);
        if (nsub < 1) nsub = 1;
    }
    dt = h / (double)nsub;
    table_segment(i, t);
    if (call(i, F_PRE, s->x, t, h, 0.0, dt, x)) return fmi2Error;
    for (long j = 0; j < nsub; j++) {
        double y[N_X];
        if (call(i, F_SUB, x, t, h, (double)j * dt, dt, y)) return fmi2Error;
        memcpy(x, y, sizeof x);
    }
    {
        double y[N_X];
        if (call(i, F_POST, x, t, h, 0.0, dt, y)) return fmi2Error;
        memcpy(x, y, sizeof x);
    }
    if (!all_finite(x, N_X)) { /* refuse the step, keep state and outputs */
        logmsg(i, fmi2Error, "doStep at t = %.17g s failed: state not finite after the step "
               "(inputs too large)", t);
        return fmi2Error;
    }
    memcpy(s->x, x, sizeof x);
    s->time = t + h;
    s->h_last = h;
    s->dirty = 1;
    if (!FEEDTHROUGH) outputs(i, s->x, h);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    (void)c;
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    (void)c;
    (void)k;
    *v = fmi2OK;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (k == fmi2LastSuccessfulTime) {
        *v = ((Inst *)c)->s.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    (void)c;
    (void)k;
    (void)v;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    (void)c;
    (void)k;
    *v = fmi2False;
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)c;
    (void)k;
    *v = "";
    return fmi2Discard;
}
