/* zpm_libm.h: the math functions of the generated zpm C FMUs, called through pointers that
 * zpm_libm_load() (zpm_cshell.c, at fmi2Instantiate) sets.
 *
 * Why: glibc keeps sin, cos, exp, ... in libm.so.6, and FMI 2.0 has no way for a source FMU
 * to ask the importer to link a library (the <SourceFiles> list names files only; FMPy's
 * maintainer in CATIA-Systems/FMPy#165: "With FMI 2.0 it is currently not possible to
 * provide this information to importers", FMI 3.0's buildDescription can). So the binary
 * `fmpy compile` (its CMake project) builds from our sources would have undefined libm
 * symbols and fail to load in a host that has not loaded libm itself. With this header the
 * FMU's code references no libm symbol: on glibc the pointers come from
 * dlopen("libm.so.6") (dlopen is in libc since glibc 2.34, and any FMI host has it loaded);
 * elsewhere (macOS, Windows, musl: the math functions are in the C library) they are the
 * functions themselves. Same functions, so the same bits.
 *
 * Included after <math.h> by zpm_cshell.c and by the generated <model>_gen.c (the build
 * inserts the #include), so their calls sin(x), ... become zpm_libm_sin(x), ... */
#ifndef ZPM_LIBM_H
#define ZPM_LIBM_H
#include <math.h>

typedef double (*zpm_libm_f1)(double);
typedef double (*zpm_libm_f2)(double, double);

/* every double function the CasADi code generator and the shell may call */
#define ZPM_LIBM_F1(X) X(sin) X(cos) X(tan) X(asin) X(acos) X(atan) X(sinh) X(cosh) \
    X(tanh) X(asinh) X(acosh) X(atanh) X(exp) X(expm1) X(log) X(log1p) X(log10) X(sqrt) \
    X(cbrt) X(fabs) X(floor) X(ceil) X(round) X(trunc) X(erf) X(erfc)
#define ZPM_LIBM_F2(X) X(atan2) X(fmod) X(remainder) X(pow) X(fmin) X(fmax) X(copysign) \
    X(hypot)

#define ZPM_LIBM_DECL1(f) extern zpm_libm_f1 zpm_libm_##f;
#define ZPM_LIBM_DECL2(f) extern zpm_libm_f2 zpm_libm_##f;
ZPM_LIBM_F1(ZPM_LIBM_DECL1)
ZPM_LIBM_F2(ZPM_LIBM_DECL2)

/* 0 once every pointer is set, else 1 */
int zpm_libm_load(void);

#undef sin
#define sin(x) zpm_libm_sin(x)
#undef cos
#define cos(x) zpm_libm_cos(x)
#undef tan
#define tan(x) zpm_libm_tan(x)
#undef asin
#define asin(x) zpm_libm_asin(x)
#undef acos
#define acos(x) zpm_libm_acos(x)
#undef atan
#define atan(x) zpm_libm_atan(x)
#undef sinh
#define sinh(x) zpm_libm_sinh(x)
#undef cosh
#define cosh(x) zpm_libm_cosh(x)
#undef tanh
#define tanh(x) zpm_libm_tanh(x)
#undef asinh
#define asinh(x) zpm_libm_asinh(x)
#undef acosh
#define acosh(x) zpm_libm_acosh(x)
#undef atanh
#define atanh(x) zpm_libm_atanh(x)
#undef exp
#define exp(x) zpm_libm_exp(x)
#undef expm1
#define expm1(x) zpm_libm_expm1(x)
#undef log
#define log(x) zpm_libm_log(x)
#undef log1p
#define log1p(x) zpm_libm_log1p(x)
#undef log10
#define log10(x) zpm_libm_log10(x)
#undef sqrt
#define sqrt(x) zpm_libm_sqrt(x)
#undef cbrt
#define cbrt(x) zpm_libm_cbrt(x)
#undef fabs
#define fabs(x) zpm_libm_fabs(x)
#undef floor
#define floor(x) zpm_libm_floor(x)
#undef ceil
#define ceil(x) zpm_libm_ceil(x)
#undef round
#define round(x) zpm_libm_round(x)
#undef trunc
#define trunc(x) zpm_libm_trunc(x)
#undef erf
#define erf(x) zpm_libm_erf(x)
#undef erfc
#define erfc(x) zpm_libm_erfc(x)
#undef atan2
#define atan2(y, x) zpm_libm_atan2(y, x)
#undef fmod
#define fmod(x, y) zpm_libm_fmod(x, y)
#undef remainder
#define remainder(x, y) zpm_libm_remainder(x, y)
#undef pow
#define pow(x, y) zpm_libm_pow(x, y)
#undef fmin
#define fmin(x, y) zpm_libm_fmin(x, y)
#undef fmax
#define fmax(x, y) zpm_libm_fmax(x, y)
#undef copysign
#define copysign(x, y) zpm_libm_copysign(x, y)
#undef hypot
#define hypot(x, y) zpm_libm_hypot(x, y)

#endif
