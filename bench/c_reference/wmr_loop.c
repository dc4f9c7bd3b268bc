/*
 * The C reference loop: wmr_core's compiled closed loop (wmr_core/kernel.py, tracking mode),
 * written plainly in C99 with libm only, so that its timing says what the same loop costs
 * when a C compiler builds it (docs/physics.md §9 for the loop, §4 for the reduced dynamics,
 * §6.2 for the tracking law).
 *
 * It is the compiled loop and nothing more: Python prepares the inputs exactly as
 * wmr_core.simulation.simulate() does (reduced constants of the plant and controller
 * vehicles, the reference r, r', r'', r''' at every control instant, the start state) and
 * passes them in with preallocated output arrays (bench/c_reference/__init__.py).
 *
 * Every formula follows the Python source term by term, in the same order of operations,
 * so that with IEEE arithmetic (gcc -O2, no -ffast-math, no FMA contraction) it computes the
 * same numbers as numba's default build. sin and cos of one angle are written as two calls:
 * gcc -O2 fuses them into one glibc sincos call, as wmr_core/_sincos.py does by hand.
 *
 * Plant state (9 doubles): x, y, theta, alpha, u, alpha_dot, phi_f, phi_r, phi_l.
 *
 * Like the kernel, the loop sets values below flush_below (wmr_core.kernel.FLUSH_BELOW) to
 * exactly zero where the kernel does: the state after each RK4 step, the torques and the
 * recorded accelerations, so that a decaying error never reaches the slow subnormal floats.
 */
#include <math.h>

/* Index of each reduced constant: wmr_core.reduced.RC (same order). */
enum {
    C_M_E, C_IF_RF2, C_JE_LA2, C_ASYM_LA, C_J_F1, C_JF1_LA, C_R_F, C_INV_R_F, C_INV_R_W,
    C_L_A, C_INV_L_A, C_L_R, C_D, C_COUNT
};

/* Status codes: wmr_core.kernel.STATUS_* (same values). */
enum { STATUS_COMPLETED = 0, STATUS_NOT_FINITE = 1, STATUS_STEERING_LIMIT = 2 };

enum { N_STATE = 9 };

/* The number of reduced constants and state entries this build expects (checked by Python). */
int wmr_n_constants(void) { return C_COUNT; }
int wmr_n_state(void) { return N_STATE; }

/* v, or exactly 0.0 when |v| < below (NaN and inf pass unchanged): the kernel's _flushed. */
static double flushed(double v, double below) { return fabs(v) < below ? 0.0 : v; }

/* ---- reduced dynamics (wmr_core/reduced.py) ----------------------------------------------- */

typedef struct {
    double M_uu, M_ua, M_aa, h_1, h_2, B_11;
} Terms;

/* terms_from_trig: M_r, h and B_11 from T = tan(alpha) and 1/cos(alpha). */
static Terms terms_from_trig(const double *c, double T, double inv_cos_a, double u, double alpha_dot)
{
    Terms m;
    double s2 = 1.0 + T * T;
    m.M_uu = c[C_M_E] + c[C_IF_RF2] * s2 + c[C_JE_LA2] * T * T + c[C_ASYM_LA] * T;
    m.M_ua = c[C_JF1_LA] * T;
    m.M_aa = c[C_J_F1] + 0.0 * T; /* as in Python: nan when T is not finite */
    m.h_1 = u * alpha_dot * s2 * ((c[C_IF_RF2] + c[C_JE_LA2]) * T + 0.5 * c[C_ASYM_LA]);
    m.h_2 = c[C_JF1_LA] * u * alpha_dot * s2;
    m.B_11 = c[C_INV_R_F] * inv_cos_a;
    return m;
}

/* accelerations_from_trig: nu_dot = M_r^-1 (B tau - h). */
static void accelerations_from_trig(const double *c, double T, double inv_cos_a, double u, double alpha_dot,
                                    double tau_f, double tau_alpha, double *u_dot, double *alpha_ddot)
{
    Terms m = terms_from_trig(c, T, inv_cos_a, u, alpha_dot);
    double f_1 = m.B_11 * tau_f - m.h_1;
    double f_2 = tau_alpha - m.h_2;
    double inv_det = 1.0 / (m.M_uu * m.M_aa - m.M_ua * m.M_ua);
    *u_dot = (m.M_aa * f_1 - m.M_ua * f_2) * inv_det;
    *alpha_ddot = (m.M_uu * f_2 - m.M_ua * f_1) * inv_det;
}

/* torques_from_trig: tau = B^-1 (M_r nu_dot + h). */
static void torques_from_trig(const double *c, double T, double inv_cos_a, double u, double alpha_dot,
                              double u_dot, double alpha_ddot, double *tau_f, double *tau_alpha)
{
    Terms m = terms_from_trig(c, T, inv_cos_a, u, alpha_dot);
    *tau_f = (m.M_uu * u_dot + m.M_ua * alpha_ddot + m.h_1) / m.B_11;
    *tau_alpha = m.M_ua * u_dot + m.M_aa * alpha_ddot + m.h_2;
}

/* ---- the plant's right-hand side and RK4 (wmr_core/kernel.py) ------------------------------ */

/* _rates: the rates of the 9 state entries under held torques (rates_from_trig inlined). */
static void rates(const double *c, double sin_t, double cos_t, double sin_a, double cos_a, double u,
                  double alpha_dot, double tau_f, double tau_alpha, double *r)
{
    double inv_cos_a = 1.0 / cos_a;
    double T = sin_a * inv_cos_a;
    double theta_dot = u * T * c[C_INV_L_A];
    double lateral = c[C_L_R] * theta_dot;
    r[0] = u * cos_t - lateral * sin_t;
    r[1] = u * sin_t + lateral * cos_t;
    r[2] = theta_dot;
    r[3] = alpha_dot;
    accelerations_from_trig(c, T, inv_cos_a, u, alpha_dot, tau_f, tau_alpha, &r[4], &r[5]);
    r[6] = u * c[C_INV_R_F] * inv_cos_a;
    r[7] = (u + c[C_D] * theta_dot) * c[C_INV_R_W];
    r[8] = (u - c[C_D] * theta_dot) * c[C_INV_R_W];
}

/* _rates_at: rates at the given angles. */
static void rates_at(const double *c, double theta, double alpha, double u, double alpha_dot, double tau_f,
                     double tau_alpha, double *r)
{
    rates(c, sin(theta), cos(theta), sin(alpha), cos(alpha), u, alpha_dot, tau_f, tau_alpha, r);
}

/* _rk4_step: one classical RK4 step of length h, in place on s (trig of s given).
 * Writes the first stage's (u_dot, alpha_ddot): the accelerations at the start of the step. */
static void rk4_step(const double *c, double *s, double sin_t, double cos_t, double sin_a, double cos_a,
                     double tau_f, double tau_alpha, double h, double below, double *u_dot, double *alpha_ddot)
{
    double k1[N_STATE], k2[N_STATE], k3[N_STATE], k4[N_STATE];
    double theta = s[2], alpha = s[3], u = s[4], alpha_dot = s[5];
    double g = 0.5 * h;
    rates(c, sin_t, cos_t, sin_a, cos_a, u, alpha_dot, tau_f, tau_alpha, k1);
    rates_at(c, theta + g * k1[2], alpha + g * k1[3], u + g * k1[4], alpha_dot + g * k1[5], tau_f, tau_alpha, k2);
    rates_at(c, theta + g * k2[2], alpha + g * k2[3], u + g * k2[4], alpha_dot + g * k2[5], tau_f, tau_alpha, k3);
    rates_at(c, theta + h * k3[2], alpha + h * k3[3], u + h * k3[4], alpha_dot + h * k3[5], tau_f, tau_alpha, k4);
    double w = h / 6.0;
    for (int i = 0; i < N_STATE; i++)
        s[i] = flushed(s[i] + w * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]), below);
    *u_dot = k1[4];
    *alpha_ddot = k1[5];
}

/* ---- the tracking law (wmr_core/control.py, tracking_law_trig) ----------------------------- */

/* Lines 1-11 of the law: the torques from the measured state and ref = (r, r', r'', r''') at
 * this instant, ref[d * stride + j] for derivative d and coordinate j. */
static void tracking_law_trig(const double *c, double lam, double k_s, double eps, double x, double y,
                              double st, double ct, double sin_a, double cos_a, double u, double alpha_dot,
                              const double *ref, long stride, double *tau_f, double *tau_alpha)
{
    const double *r0 = ref, *r1 = ref + stride, *r2 = ref + 2 * stride, *r3 = ref + 3 * stride;
    double inv_l_a = c[C_INV_L_A];
    double l_r = c[C_L_R];
    double lr_la = l_r * inv_l_a;
    /* line 1 */
    double inv_cos_a = 1.0 / cos_a;
    double T = sin_a * inv_cos_a;
    double s2 = 1.0 + T * T;
    double theta_dot = u * T * inv_l_a;
    /* line 2: e, e', a = r_d'' - 2 lam e' - lam^2 e in the body frame */
    double x_dot = u * ct - l_r * theta_dot * st;
    double y_dot = u * st + l_r * theta_dot * ct;
    double ex = x - r0[0];
    double ey = y - r0[1];
    double edx = x_dot - r1[0];
    double edy = y_dot - r1[1];
    double ax = r2[0] - 2.0 * lam * edx - lam * lam * ex;
    double ay = r2[1] - 2.0 * lam * edy - lam * lam * ey;
    double a_t = ax * ct + ay * st;
    double a_n = -ax * st + ay * ct;
    /* line 3 */
    double u_dot_star = a_t + lr_la * inv_l_a * u * u * T * T;
    /* line 4: damped inverse */
    double N = a_n - u * u * T * inv_l_a - lr_la * T * u_dot_star;
    double D = lr_la * u * s2;
    double inv_den = 1.0 / (D * D + eps * eps);
    double alpha_dot_star = N * D * inv_den;
    /* line 5: c'' with the measured steering rate */
    double theta_ddot = (u_dot_star * T + u * alpha_dot * s2) * inv_l_a;
    double cdd_t = u_dot_star - l_r * theta_dot * theta_dot;
    double cdd_n = u * theta_dot + l_r * theta_ddot;
    double cddx = cdd_t * ct - cdd_n * st;
    double cddy = cdd_t * st + cdd_n * ct;
    /* line 6 */
    double adx = r3[0] - 2.0 * lam * (cddx - r2[0]) - lam * lam * edx;
    double ady = r3[1] - 2.0 * lam * (cddy - r2[1]) - lam * lam * edy;
    double ad_t = adx * ct + ady * st + theta_dot * a_n;
    double ad_n = -adx * st + ady * ct - theta_dot * a_t;
    /* line 7 */
    double u_ddot_star = ad_t + lr_la * inv_l_a * (2.0 * u * u_dot_star * T * T + 2.0 * u * u * T * s2 * alpha_dot);
    /* line 8 */
    double N_dot = ad_n - (2.0 * u * u_dot_star * T + u * u * s2 * alpha_dot) * inv_l_a
                   - lr_la * (s2 * alpha_dot * u_dot_star + T * u_ddot_star);
    double D_dot = lr_la * (u_dot_star * s2 + 2.0 * u * T * s2 * alpha_dot);
    /* line 9 */
    double alpha_dot_star_dot = (N_dot * D + N * D_dot - 2.0 * N * D * D * D_dot * inv_den) * inv_den;
    /* line 10 */
    double alpha_ddot_star = alpha_dot_star_dot + k_s * (alpha_dot_star - alpha_dot);
    /* line 11 */
    torques_from_trig(c, T, inv_cos_a, u, alpha_dot, u_dot_star, alpha_ddot_star, tau_f, tau_alpha);
}

/* ---- the loop (wmr_core/kernel.py, run_loop in MODE_TRACKING) -------------------------------- */

/*
 * Run n control periods of length dt, n_sub RK4 steps each, torques held over a period.
 *
 * ref: (4, n + 1, 2) C order, the reference and its first three derivatives at t_k = k dt.
 * state0: (9,). out_state (n + 1, 9), out_tau (n + 1, 2), out_nu_dot (n + 1, 2): row k holds
 * the state at t_k, the torques held from t_k and the accelerations at t_k.
 * flush_below: FLUSH_BELOW of the kernel (0.0 flushes nothing). The caller flushes ref.
 * Returns the number of complete rows written; *status gets a STATUS_* code.
 */
long wmr_run_tracking(const double *c_plant, const double *c_ctrl, double lam, double k_s, double eps,
                      const double *ref, const double *state0, double dt, long n_sub, double alpha_limit,
                      double flush_below, long n, double *out_state, double *out_tau, double *out_nu_dot,
                      int *status)
{
    double s[N_STATE];
    double h = dt / (double)n_sub;
    long stride = 2 * (n + 1); /* from one derivative's rows to the next */
    for (int i = 0; i < N_STATE; i++)
        s[i] = flushed(state0[i], flush_below);
    for (long k = 0; k <= n; k++) {
        for (int i = 0; i < N_STATE; i++) {
            out_state[k * N_STATE + i] = s[i];
            if (!isfinite(s[i])) {
                *status = STATUS_NOT_FINITE;
                return k;
            }
        }
        if (fabs(s[3]) > alpha_limit) {
            *status = STATUS_STEERING_LIMIT;
            return k;
        }
        double sin_t = sin(s[2]), cos_t = cos(s[2]);
        double sin_a = sin(s[3]), cos_a = cos(s[3]);
        double tau_f, tau_alpha;
        tracking_law_trig(c_ctrl, lam, k_s, eps, s[0], s[1], sin_t, cos_t, sin_a, cos_a, s[4], s[5], ref + 2 * k,
                          stride, &tau_f, &tau_alpha);
        if (!(isfinite(tau_f) && isfinite(tau_alpha))) {
            *status = STATUS_NOT_FINITE;
            return k;
        }
        tau_f = flushed(tau_f, flush_below);
        tau_alpha = flushed(tau_alpha, flush_below);
        out_tau[2 * k] = tau_f;
        out_tau[2 * k + 1] = tau_alpha;
        double u_dot, alpha_ddot;
        if (k == n) { /* last sample: its accelerations only */
            double r[N_STATE];
            rates(c_plant, sin_t, cos_t, sin_a, cos_a, s[4], s[5], tau_f, tau_alpha, r);
            u_dot = r[4];
            alpha_ddot = r[5];
        } else {
            double ignored_u, ignored_a;
            rk4_step(c_plant, s, sin_t, cos_t, sin_a, cos_a, tau_f, tau_alpha, h, flush_below, &u_dot, &alpha_ddot);
            for (long j = 1; j < n_sub; j++)
                rk4_step(c_plant, s, sin(s[2]), cos(s[2]), sin(s[3]), cos(s[3]), tau_f, tau_alpha, h, flush_below,
                         &ignored_u, &ignored_a);
        }
        out_nu_dot[2 * k] = flushed(u_dot, flush_below);
        out_nu_dot[2 * k + 1] = flushed(alpha_ddot, flush_below);
    }
    *status = STATUS_COMPLETED;
    return n + 1;
}
