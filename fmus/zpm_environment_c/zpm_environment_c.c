/* ZpmEnvironmentC: the ZpmEnvironment FMU written in C against the FMI 2.0 headers.
 *
 * Same interface as ZpmEnvironment (fmus/zpm_environment): the modelDescription.xml next to
 * this file is derived from ZpmEnvironment's (cosim/c_fmu.py), and the build generates
 * zpm_environment_c_md.h from it: N_VARS, the tables VAR_NAME/VAR_TYPE/VAR_CAUSALITY/
 * VAR_START/VAR_MIN/VAR_MAX indexed by value reference, and one macro per variable
 * (VR_sigma_BO_1 for "sigma_BO[1]", VR_J_B_1_2 for "J_B[1,2]"). A variable renamed in
 * ZpmEnvironment therefore stops this file from compiling instead of silently changing it.
 *
 * Stateless (outputs are functions of sigma_BO, omega_BI_B and the FMU's time), direct
 * feedthrough, computed lazily on get:
 *
 *   tau_gg   = 3 n^2 z x (J z),  z = [BO] [0, 0, 1]^T
 *   tau_aero = r_cp x F,  F = -1/2 rho Cd A |v| v,  v = [BO] v_rel_O(t)
 *   tau_dist = v_d (2 s)^6 (2 s - 2)^6,  s = (t - t0) / (tf - t0)        (Eq. 33)
 *   tau_env_dot_B: the exact time derivative along the motion
 *
 * The arithmetic follows ZpmEnvironment.evaluate operation by operation (and libm's pow,
 * sqrt, sin, cos as CPython's float operations do), so that both agree to rounding.
 *
 * Bad values, as ZpmEnvironment: a non-finite or out-of-range value, a parameter after
 * initialization, an output is not stored and logged with its name and value; here
 * fmi2SetReal/fmi2SetBoolean also return fmi2Error (PythonFMU cannot), and fmi2DoStep
 * returns fmi2Discard while an error is pending (inputs: until a valid value is set;
 * parameters: until fmi2Reset).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "zpm_environment_c_md.h"

#define N_P 20
#define STATE_MAGIC 0x7a706d43u /* "zpmC" */

typedef struct {
    unsigned magic;
    double v[N_VARS];          /* values by value reference (Booleans as 0/1) */
    unsigned char err[N_VARS]; /* refused value pending for this variable */
    double time;
    int initialized, dirty, param_err, out_err, have_p;
    double p[N_P]; /* derived parameters, see initialize() */
} State;

typedef struct {
    State s;
    fmi2CallbackFunctions cb;
    char name[256];
    int logging;
} Inst;

/* ------------------------------------------------------------------ logging */
static void fmt_real(char *buf, size_t n, double x) {
    /* shortest of %.15g / %.17g that reads back as x, like Python's repr */
    snprintf(buf, n, "%.15g", x);
    if (strtod(buf, NULL) != x) snprintf(buf, n, "%.17g", x);
    if (isfinite(x) && !strpbrk(buf, ".en")) strncat(buf, ".0", n - strlen(buf) - 1);
}

static void logmsg(Inst *c, fmi2Status status, const char *fmt, ...) {
    char msg[1024];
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

static void describe_range(char *buf, size_t n, int vr) {
    char lo[40], hi[40];
    if (VAR_TYPE[vr] == 'B') {
        snprintf(buf, n, "a Boolean");
        return;
    }
    if (isinf(VAR_MIN[vr]) && isinf(VAR_MAX[vr])) {
        snprintf(buf, n, "finite");
        return;
    }
    snprintf(lo, sizeof lo, "%g", VAR_MIN[vr]);
    snprintf(hi, sizeof hi, "%g", VAR_MAX[vr]);
    snprintf(buf, n, "finite and in [%s, %s]%s%s", lo, hi,
             strcmp(VAR_UNIT[vr], "1") && VAR_UNIT[vr][0] ? " " : "",
             strcmp(VAR_UNIT[vr], "1") ? VAR_UNIT[vr] : "");
}

/* ------------------------------------------------------------------ model */
static void reset_state(State *s) {
    memset(s, 0, sizeof *s);
    s->magic = STATE_MAGIC;
    for (int i = 0; i < N_VARS; i++) s->v[i] = VAR_START[i];
    s->dirty = 1;
}

static int validate_parameters(Inst *c) {
    const double *v = c->s.v;
    double a = v[VR_J_B_1_1], b = v[VR_J_B_1_2], cc = v[VR_J_B_1_3], d = v[VR_J_B_2_2],
           e = v[VR_J_B_2_3], f = v[VR_J_B_3_3];
    int bad = 0;
    double m2 = a * d - b * b;
    double det = a * (d * f - e * e) - b * (b * f - e * cc) + cc * (b * e - d * cc);
    if (!(a > 0.0 && m2 > 0.0 && det > 0.0)) { /* Sylvester's criterion */
        logmsg(c, fmi2Error, "J_B = [[%g, %g, %g], [%g, %g, %g], [%g, %g, %g]] rejected: "
               "must be positive definite kg.m2", a, b, cc, b, d, e, cc, e, f);
        bad = 1;
    }
    if (!(v[VR_orbit_rate] > 0.0)) {
        logmsg(c, fmi2Error, "orbit_rate = %g rejected: must be > 0 rad/s", v[VR_orbit_rate]);
        bad = 1;
    }
    if (!(v[VR_earth_mu] > 0.0)) {
        logmsg(c, fmi2Error, "earth_mu = %g rejected: must be > 0 m3/s2", v[VR_earth_mu]);
        bad = 1;
    }
    if (!(v[VR_tf] > v[VR_t0])) {
        char tf[40], t0[40];
        fmt_real(tf, sizeof tf, v[VR_tf]);
        fmt_real(t0, sizeof t0, v[VR_t0]);
        logmsg(c, fmi2Error, "tf = %s rejected: must be > t0 = %s s", tf, t0);
        bad = 1;
    }
    return bad;
}

static void initialize(State *s) {
    const double *v = s->v;
    double n = v[VR_orbit_rate];
    double r = pow(v[VR_earth_mu] / (n * n), 1.0 / 3.0);
    double we = v[VR_rotating_atmosphere] != 0.0 ? v[VR_earth_rate] : 0.0;
    double inc = v[VR_inclination];
    double q = 0.5 * v[VR_density] * v[VR_drag_coefficient] * v[VR_area];
    double p[N_P] = {v[VR_J_B_1_1], v[VR_J_B_1_2], v[VR_J_B_1_3], v[VR_J_B_2_2],
                     v[VR_J_B_2_3], v[VR_J_B_3_3], 3.0 * n * n, q,
                     v[VR_r_cp_B_1], v[VR_r_cp_B_2], v[VR_r_cp_B_3],
                     n * r - we * r * cos(inc), we * r * sin(inc), v[VR_arg_latitude0], n,
                     v[VR_t0], v[VR_tf], v[VR_v_d_B_1], v[VR_v_d_B_2], v[VR_v_d_B_3]};
    memcpy(s->p, p, sizeof p);
    s->have_p = 1;
    s->dirty = 1;
}

static void evaluate(Inst *c) {
    State *st = &c->s;
    double *v = st->v;
    const double *p = st->p;
    if (!st->have_p) return;
    double j11 = p[0], j12 = p[1], j13 = p[2], j22 = p[3], j23 = p[4], j33 = p[5];
    double g3 = p[6], q = p[7], r1 = p[8], r2 = p[9], r3 = p[10], vx = p[11], wrs = p[12];
    double u0 = p[13], n = p[14], t0 = p[15], tf = p[16], d1 = p[17], d2 = p[18], d3 = p[19];
    double s1 = v[VR_sigma_BO_1], s2 = v[VR_sigma_BO_2], s3 = v[VR_sigma_BO_3];
    double w1 = v[VR_omega_BI_B_1], w2 = v[VR_omega_BI_B_2], w3 = v[VR_omega_BI_B_3];
    double t = st->time;
    /* [BO] = I + k (8 (s s^T - s^2 I) - 4 (1 - s^2) [s x]), k = 1 / (1 + s^2)^2 */
    double ss = s1 * s1 + s2 * s2 + s3 * s3;
    double k = 1.0 / ((1.0 + ss) * (1.0 + ss));
    double k8 = 8.0 * k;
    double m4 = 4.0 * k * (1.0 - ss);
    double c11 = 1.0 + k8 * (s1 * s1 - ss);
    double c22 = 1.0 + k8 * (s2 * s2 - ss);
    double c33 = 1.0 + k8 * (s3 * s3 - ss);
    double c12 = k8 * s1 * s2 + m4 * s3;
    double c21 = k8 * s1 * s2 - m4 * s3;
    double c13 = k8 * s1 * s3 - m4 * s2;
    double c31 = k8 * s1 * s3 + m4 * s2;
    double c23 = k8 * s2 * s3 + m4 * s1;
    double c32 = k8 * s2 * s3 - m4 * s1;
    /* gravity gradient, z = third column */
    double z1 = c13, z2 = c23, z3 = c33;
    double y1 = j11 * z1 + j12 * z2 + j13 * z3;
    double y2 = j12 * z1 + j22 * z2 + j23 * z3;
    double y3 = j13 * z1 + j23 * z2 + j33 * z3;
    double gg1 = g3 * (z2 * y3 - z3 * y2);
    double gg2 = g3 * (z3 * y1 - z1 * y3);
    double gg3 = g3 * (z1 * y2 - z2 * y1);
    /* aerodynamics: v_O = [vx, -we r sin i cos u, 0], v_B = [BO] v_O */
    double u = u0 + n * (t - t0);
    double vy = -wrs * cos(u);
    double vyd = wrs * n * sin(u);
    double b1 = c11 * vx + c12 * vy;
    double b2 = c21 * vx + c22 * vy;
    double b3 = c31 * vx + c32 * vy;
    double vn = sqrt(b1 * b1 + b2 * b2 + b3 * b3);
    double f1 = -q * vn * b1, f2 = -q * vn * b2, f3 = -q * vn * b3;
    double a1 = r2 * f3 - r3 * f2;
    double a2 = r3 * f1 - r1 * f3;
    double a3 = r1 * f2 - r2 * f1;
    /* disturbance, Eq. 33 */
    double T = tf - t0;
    double s = (t - t0) / T;
    double pr = pow(2.0 * s, 6.0) * pow(2.0 * s - 2.0, 6.0);
    double gs = 4.0 * s * s - 4.0 * s;
    double pd = 6.0 * pow(gs, 5.0) * (8.0 * s - 4.0) / T;
    /* rates: omega_BO = omega - omega_o, omega_o = -n [BO] e_y */
    double o1 = w1 + n * c12, o2 = w2 + n * c22, o3 = w3 + n * c32;
    double zd1 = -(o2 * z3 - o3 * z2);
    double zd2 = -(o3 * z1 - o1 * z3);
    double zd3 = -(o1 * z2 - o2 * z1);
    double x1 = j11 * zd1 + j12 * zd2 + j13 * zd3;
    double x2 = j12 * zd1 + j22 * zd2 + j23 * zd3;
    double x3 = j13 * zd1 + j23 * zd2 + j33 * zd3;
    double ggd1 = g3 * ((zd2 * y3 - zd3 * y2) + (z2 * x3 - z3 * x2));
    double ggd2 = g3 * ((zd3 * y1 - zd1 * y3) + (z3 * x1 - z1 * x3));
    double ggd3 = g3 * ((zd1 * y2 - zd2 * y1) + (z1 * x2 - z2 * x1));
    double bd1 = -(o2 * b3 - o3 * b2) + c12 * vyd;
    double bd2 = -(o3 * b1 - o1 * b3) + c22 * vyd;
    double bd3 = -(o1 * b2 - o2 * b1) + c32 * vyd;
    double vvd = vn > 0.0 ? (b1 * bd1 + b2 * bd2 + b3 * bd3) / vn : 0.0;
    double fd1 = -q * (vn * bd1 + vvd * b1);
    double fd2 = -q * (vn * bd2 + vvd * b2);
    double fd3 = -q * (vn * bd3 + vvd * b3);
    double dist1 = d1 * pr, dist2 = d2 * pr, dist3 = d3 * pr;
    double td1 = ggd1 + (r2 * fd3 - r3 * fd2) + d1 * pd;
    double td2 = ggd2 + (r3 * fd1 - r1 * fd3) + d2 * pd;
    double td3 = ggd3 + (r1 * fd2 - r2 * fd1) + d3 * pd;
    double chk = gg1 + gg2 + gg3 + a1 + a2 + a3 + dist1 + dist2 + dist3 + td1 + td2 + td3;
    if (!isfinite(chk)) { /* keep the last valid outputs; the next doStep is refused */
        logmsg(c, fmi2Error, "torque not finite at t = %.17g s for sigma_BO = [%g, %g, %g], "
               "omega_BI_B = [%g, %g, %g]", t, s1, s2, s3, w1, w2, w3);
        st->out_err = 1;
        return;
    }
    st->out_err = 0;
    v[VR_tau_gg_B_1] = gg1; v[VR_tau_gg_B_2] = gg2; v[VR_tau_gg_B_3] = gg3;
    v[VR_tau_aero_B_1] = a1; v[VR_tau_aero_B_2] = a2; v[VR_tau_aero_B_3] = a3;
    v[VR_tau_dist_B_1] = dist1; v[VR_tau_dist_B_2] = dist2; v[VR_tau_dist_B_3] = dist3;
    v[VR_tau_modelled_B_1] = gg1 + a1;
    v[VR_tau_modelled_B_2] = gg2 + a2;
    v[VR_tau_modelled_B_3] = gg3 + a3;
    v[VR_tau_env_B_1] = gg1 + a1 + dist1;
    v[VR_tau_env_B_2] = gg2 + a2 + dist2;
    v[VR_tau_env_B_3] = gg3 + a3 + dist3;
    v[VR_tau_env_dot_B_1] = td1; v[VR_tau_env_dot_B_2] = td2; v[VR_tau_env_dot_B_3] = td3;
}

static int pending(const State *s) {
    if (s->param_err || s->out_err) return 1;
    for (int i = 0; i < N_VARS; i++)
        if (s->err[i]) return 1;
    return 0;
}

/* ------------------------------------------------------------------ set/get helpers */
static fmi2Status set_value(Inst *c, fmi2ValueReference vr, double x, char type) {
    char val[40], range[192];
    State *s = &c->s;
    s->dirty = 1;
    fmt_real(val, sizeof val, x);
    if (type == 'B') snprintf(val, sizeof val, "%s", x != 0.0 ? "True" : "False");
    if (vr >= N_VARS) {
        logmsg(c, fmi2Error, "set: unknown value reference %u (value %s)", vr, val);
        return fmi2Error;
    }
    if (VAR_TYPE[vr] != type) {
        logmsg(c, fmi2Error, "set: %s is a %s variable, got %s", VAR_NAME[vr],
               VAR_TYPE[vr] == 'B' ? "Boolean" : "Real", val);
        return fmi2Error;
    }
    if (VAR_CAUSALITY[vr] == 'o') {
        logmsg(c, fmi2Error, "%s is an output and cannot be set (got %s)", VAR_NAME[vr], val);
        return fmi2Error;
    }
    if (VAR_CAUSALITY[vr] == 'p' && s->initialized) {
        logmsg(c, fmi2Error, "%s is a fixed parameter and cannot be changed after "
               "initialization (got %s); reset the instance", VAR_NAME[vr], val);
        s->param_err = 1;
        return fmi2Error;
    }
    if (type == 'R' && !(isfinite(x) && VAR_MIN[vr] <= x && x <= VAR_MAX[vr])) {
        describe_range(range, sizeof range, (int)vr);
        logmsg(c, fmi2Error, "%s = %s rejected: must be %s", VAR_NAME[vr], val, range);
        if (VAR_CAUSALITY[vr] == 'p') s->param_err = 1;
        else s->err[vr] = 1;
        return fmi2Error;
    }
    s->v[vr] = x;
    s->err[vr] = 0;
    return fmi2OK;
}

static void refresh(Inst *c) {
    if (c->s.dirty) {
        evaluate(c);
        c->s.dirty = 0;
    }
}

/* ------------------------------------------------------------------ FMI: common */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)n; (void)cat;
    ((Inst *)c)->logging = on != fmi2False;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    (void)resources; (void)visible;
    Inst tmp;
    memset(&tmp, 0, sizeof tmp);
    if (cb) tmp.cb = *cb;
    snprintf(tmp.name, sizeof tmp.name, "%s", name ? name : "ZpmEnvironmentC");
    tmp.logging = logging != fmi2False;
    if (type != fmi2CoSimulation) {
        logmsg(&tmp, fmi2Error, "fmi2Instantiate: only Co-Simulation is supported");
        return NULL;
    }
    if (guid == NULL || strcmp(guid, MODEL_GUID) != 0) {
        logmsg(&tmp, fmi2Error, "fmi2Instantiate: GUID %s does not match %s",
               guid ? guid : "(null)", MODEL_GUID);
        return NULL;
    }
    Inst *c = calloc(1, sizeof *c);
    if (c == NULL) return NULL;
    *c = tmp;
    reset_state(&c->s);
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    Inst *i = c;
    if (!isfinite(start)) {
        logmsg(i, fmi2Error, "setupExperiment: startTime = %g must be finite", start);
        i->s.param_err = 1;
        return fmi2Error;
    }
    i->s.time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Inst *i = c;
    if (!i->s.param_err) {
        if (validate_parameters(i)) i->s.param_err = 1;
        else initialize(&i->s);
    }
    i->s.initialized = 1;
    i->s.dirty = 1;
    return i->s.param_err ? fmi2Error : fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) {
    reset_state(&((Inst *)c)->s);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Inst *i = c;
    fmi2Status st = fmi2OK;
    refresh(i);
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_VARS || VAR_TYPE[vr[k]] != 'R') {
            logmsg(i, fmi2Error, "getReal: unknown Real value reference %u", vr[k]);
            v[k] = 0.0;
            st = fmi2Error;
        } else {
            v[k] = i->s.v[vr[k]];
        }
    }
    return st;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    for (size_t k = 0; k < n; k++) v[k] = 0;
    if (n) logmsg(c, fmi2Error, "getInteger: this FMU has no Integer variables (vr %u)", vr[0]);
    return n ? fmi2Error : fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Inst *i = c;
    fmi2Status st = fmi2OK;
    refresh(i);
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_VARS || VAR_TYPE[vr[k]] != 'B') {
            logmsg(i, fmi2Error, "getBoolean: unknown Boolean value reference %u", vr[k]);
            v[k] = fmi2False;
            st = fmi2Error;
        } else {
            v[k] = i->s.v[vr[k]] != 0.0 ? fmi2True : fmi2False;
        }
    }
    return st;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    for (size_t k = 0; k < n; k++) v[k] = "";
    if (n) logmsg(c, fmi2Error, "getString: this FMU has no String variables (vr %u)", vr[0]);
    return n ? fmi2Error : fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    fmi2Status st = fmi2OK;
    for (size_t k = 0; k < n; k++)
        if (set_value(c, vr[k], v[k], 'R') != fmi2OK) st = fmi2Error;
    return st;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)v;
    if (n) logmsg(c, fmi2Error, "setInteger: this FMU has no Integer variables (vr %u)", vr[0]);
    return n ? fmi2Error : fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    fmi2Status st = fmi2OK;
    for (size_t k = 0; k < n; k++)
        if (set_value(c, vr[k], v[k] ? 1.0 : 0.0, 'B') != fmi2OK) st = fmi2Error;
    return st;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)v;
    if (n) logmsg(c, fmi2Error, "setString: this FMU has no String variables (vr %u)", vr[0]);
    return n ? fmi2Error : fmi2OK;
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
    if (s == NULL || s->magic != STATE_MAGIC) {
        logmsg(c, fmi2Error, "setFMUstate: invalid state");
        return fmi2Error;
    }
    ((Inst *)c)->s = *s;
    ((Inst *)c)->s.dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    free(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c; (void)state;
    *size = sizeof(State);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte data[], size_t size) {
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
    if (size != sizeof(State) || ((const State *)(const void *)data)->magic != STATE_MAGIC) {
        logmsg(c, fmi2Error, "deSerializeFMUstate: not a state of this FMU (%zu bytes)", size);
        return fmi2Error;
    }
    s = malloc(sizeof(State));
    if (s == NULL) return fmi2Error;
    memcpy(s, data, sizeof(State));
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real du[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz;
    logmsg(c, fmi2Error, "getDirectionalDerivative is not provided");
    return fmi2Error;
}

/* ------------------------------------------------------------------ FMI: co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    logmsg(c, fmi2Error, "setRealInputDerivatives: canInterpolateInputs is false");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    logmsg(c, fmi2Error, "getRealOutputDerivatives: maxOutputDerivativeOrder is 0");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    (void)noSetPrior;
    Inst *i = c;
    State *s = &i->s;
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
    if (pending(s)) {
        for (int k = 0; k < N_VARS; k++)
            if (s->err[k])
                logmsg(i, fmi2Error, "doStep at t = %.17g s refused: %s holds a rejected value",
                       t, VAR_NAME[k]);
        if (s->param_err) logmsg(i, fmi2Error, "doStep at t = %.17g s refused: a parameter "
                                 "was rejected (reset the instance)", t);
        if (s->out_err) logmsg(i, fmi2Error, "doStep at t = %.17g s refused: outputs not "
                               "finite", t);
        return fmi2Discard;
    }
    s->time = t + h;
    s->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    (void)c; (void)k; *v = fmi2OK; return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (k == fmi2LastSuccessfulTime) {
        *v = ((Inst *)c)->s.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    (void)c; (void)k; (void)v; return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    (void)c; (void)k; *v = fmi2False; return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)c; (void)k; *v = ""; return fmi2Discard;
}
