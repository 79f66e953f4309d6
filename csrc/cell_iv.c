/* cell_iv.c - one PV cell: the single (or double) diode model with Bishop's
 * reverse-bias term, parametrised by its diode voltage, and the safeguarded
 * Newton/bisection solve for the diode voltage at a given current. */
#include <float.h>
#include <math.h>

#include "cell_iv.h"
#include "context.h"

#ifdef PV_PROFILE
long pv_profile_newton;
#endif

void pvacc_cell_model_init(pvacc_cell_model *m)
{
    if (!m) return;
    m->il_ref = 9.0;
    m->g_ref = 1000.0;
    m->i0 = 1e-10;
    m->n = 1.0;
    m->i02 = 0.0;
    m->rs = 0.005;
    m->rsh = 10.0;
    m->temperature_c = 25.0;
    m->breakdown_a = 0.002;
    m->breakdown_vbr = -15.0;
    m->breakdown_m = 3.0;
}

double pvacc_thermal_voltage(double temperature_c)
{
    return PVACC_BOLTZMANN_J_PER_K * (temperature_c + 273.15) / PVACC_ELEMENTARY_CHARGE_C;
}

/* value in [low, high], else a message naming it and the range. */
static pvacc_status in_range(pvacc_context *ctx, const char *name, double value, double low, double high,
                             int low_open)
{
    if (isfinite(value) && (low_open ? value > low : value >= low) && value <= high) return PVACC_OK;
    return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "cell: %s = %g must be in %s%g, %g] (a PV cell's range; "
                   "pvacc_electrical.h)", name, value, low_open ? "(" : "[", low, high);
}

pvacc_status pvacc_cell_model_check(pvacc_context *ctx, const pvacc_cell_model *m)
{
    if (!m) return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "cell: no parameters (NULL)");
    /* Bounds far outside any real cell, inside which the solves stay in floating-point range. */
    pvacc_status st;
    if ((st = in_range(ctx, "il_ref", m->il_ref, 0, 1e4, 0)) || (st = in_range(ctx, "g_ref", m->g_ref, 1e-3, 1e5, 0)) ||
        (st = in_range(ctx, "i0", m->i0, 1e-40, 1e2, 0)) || (st = in_range(ctx, "n", m->n, 0.1, 100, 0)) ||
        (st = in_range(ctx, "i02", m->i02, 0, 1e2, 0)) || (st = in_range(ctx, "rs", m->rs, 0, 1e4, 0)) ||
        (st = in_range(ctx, "rsh", m->rsh, 1e-6, 1e12, 0)) ||
        (st = in_range(ctx, "temperature_c", m->temperature_c, -273.15, 1000, 1)) ||
        (st = in_range(ctx, "breakdown a", m->breakdown_a, 0, 1e3, 0)))
        return st;
    if (m->breakdown_a > 0) {
        if (!(isfinite(m->breakdown_vbr) && m->breakdown_vbr < 0 && m->breakdown_vbr >= -1e4))
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "cell: breakdown vbr = %g must be in [-1e4, 0)",
                           m->breakdown_vbr);
        if ((st = in_range(ctx, "breakdown m", m->breakdown_m, 0, 100, 0))) return st;
    }
    return PVACC_OK;
}

void pv_cell_prepare(const pvacc_cell_model *m, pv_cell *c)
{
    double vt = pvacc_thermal_voltage(m->temperature_c);
    c->il_per_g = m->il_ref / m->g_ref;
    c->i0 = m->i0;
    c->nvt = m->n * vt;
    c->inv_nvt = 1.0 / c->nvt;
    c->i02 = m->i02;
    c->inv_2vt = 1.0 / (2.0 * vt);
    c->rs = m->rs;
    c->rsh = m->rsh;
    c->inv_rsh = 1.0 / m->rsh;
    c->a = m->breakdown_a;
    c->vbr = m->breakdown_vbr;
    c->m = m->breakdown_m;
    c->n_is_one = m->n == 1.0;
    c->m_int = (m->breakdown_m >= 0 && m->breakdown_m <= 8 && m->breakdown_m == floor(m->breakdown_m))
                   ? (int)m->breakdown_m
                   : -1; /* m is not checked when a = 0: any value may come */
}

double pv_cell_current(const pv_cell *c, double il, double vd, double *di_dvd, double *scale)
{
    double e1 = exp(vd * c->inv_nvt);
    double d1, g;
    int overflow = !(e1 <= DBL_MAX);
    if (!overflow) {
        d1 = c->i0 * (e1 - 1.0);
        g = c->i0 * e1 * c->inv_nvt;
    } else { /* exp alone overflows but i0 exp may not (a tiny i0 with a huge photocurrent) */
        double t = exp(vd * c->inv_nvt + log(c->i0));
        d1 = t - c->i0;
        g = t * c->inv_nvt;
    }
    double i = il - d1;
    double s = fabs(il) + fabs(d1);
    if (c->i02 > 0) {
        double d2, g2;
        if (!overflow) {
            double e2 = c->n_is_one ? sqrt(e1) : exp(vd * c->inv_2vt);
            d2 = c->i02 * (e2 - 1.0);
            g2 = c->i02 * e2 * c->inv_2vt;
        } else {
            double t = exp(vd * c->inv_2vt + log(c->i02));
            d2 = t - c->i02;
            g2 = t * c->inv_2vt;
        }
        i -= d2;
        s += fabs(d2);
        g += g2;
    }
    double sh = vd * c->inv_rsh;
    i -= sh;
    s += fabs(sh);
    g += c->inv_rsh;
    if (c->a > 0) {
        double u = 1.0 - vd / c->vbr;   /* > 0 on the domain */
        double p;
        if (c->m_int >= 0) { /* integer exponents (m = 3, say): no log, no exp */
            double q = 1.0;
            for (int k = 0; k < c->m_int; ++k) q *= u;
            p = 1.0 / q;
        } else {
            p = exp(-c->m * log(u));
        }
        double b = c->a * sh * p;
        i -= b;
        s += fabs(b);
        g += c->a * c->inv_rsh * p * (1.0 + c->m * vd / (c->vbr * u));
    }
    if (di_dvd) *di_dvd = -g;
    if (scale) *scale = s;
    return i;
}

/* Brackets the root of I(vd) = i from the model's structure (I falls with vd):
 *   i <= il: I(0) = il >= i, and for vd >= 0 I(vd) <= il - i0 (exp(vd/nVt) - 1),
 *            so the root lies in [0, nVt log(1 + (il - i)/i0)]; and as the
 *            diodes and the breakdown term carry >= 0 there, vd/Rsh <= il - i,
 *            so also in [0, (il - i) Rsh] (the tighter one for a huge n);
 *   i >  il: I(0) = il < i, and for vd <= 0 I(vd) >= il - vd/Rsh, so the
 *            root lies in [max((il - i) Rsh, vbr), 0] (vbr excluded).
 * Newton from the previous solution's tangent (a step that costs no
 * evaluation), kept inside the bracket, bisection when it is slow.  A Newton
 * step below 1e-8 nVt is taken as the last one: the error after it is
 * (f''/2f') dx^2, below an ulp of vd.  (nVt in these absolute tolerances is
 * capped by the bracket's width, for models whose nVt dwarfs the root.) */
/* nVt log(1 + d/i0), the forward bracket's diode bound, also where d/i0
 * overflows (then a hair above nVt (log d - log i0)). */
static double log_bound(const pv_cell *c, double d)
{
    double r = d / c->i0;
    if (isfinite(r)) return c->nvt * log1p(r);
    return c->nvt * (log(d) - log(c->i0)) * (1 + 1e-12);
}

double pv_cell_solve(const pv_cell *c, double il, double i, pv_cell_state *state, double *v, double *dv_di)
{
    double lo, hi;
    int lo_open = 0; /* lo == vbr: I is +inf there, never evaluated */
    int hi_lazy = 0; /* hi = the shunt bound stands for min(it, nVt log(1 + (il - i)/i0)) until needed */
    double vs = c->nvt; /* the scale of the absolute voltage tolerances */
    if (i <= il) {
        lo = 0;
        hi = (il - i) * c->rsh;
        hi_lazy = 1;
        if (!(hi >= vs)) vs = hi;
    } else {
        hi = 0;
        lo = (il - i) * c->rsh;
        if (c->a > 0 && lo <= c->vbr) {
            lo = c->vbr;
            lo_open = 1;
        }
        if (!(-lo >= vs)) vs = -lo;
    }
    double x = NAN;
    if (state && isfinite(state->vd) && state->di < 0) {
        x = state->vd + (i - state->i) / state->di; /* the tangent at the previous solution */
        if (!(x > lo && x < hi)) x = state->vd > lo && state->vd < hi ? state->vd : NAN;
    }
    if (!isfinite(x) && hi_lazy) {
        hi = fmin(hi, log_bound(c, il - i));
        hi_lazy = 0;
    }
    if (!isfinite(x)) {
        if (i <= il) x = hi; /* I is concave here: Newton from the right converges monotonically */
        else x = lo_open ? 0.5 * (lo + hi) : lo;
    }
    if (hi == lo) x = lo;
    double f, df = -c->inv_rsh, scale;
    double dx_old = INFINITY, dx = dx_old;
    double accept = 1e-8 * vs;
    for (int iter = 0; iter < 200; ++iter) {
#ifdef PV_PROFILE
        pv_profile_newton++;
#endif
        f = pv_cell_current(c, il, x, &df, &scale) - i;
        if (f == 0) break;
        if (f > 0) {
            lo = x, lo_open = 0;
        } else {
            hi = x;
            hi_lazy = 0;
            if (!isfinite(f) && i <= il) { /* far beyond any real diode voltage: take the true bound */
                double h = log_bound(c, il - i);
                if (h < hi) hi = h;
            }
        }
        double step = f / df, xn = x - step;
        int newton_ok = df < 0 && isfinite(f);
        if (newton_ok && hi_lazy && xn > x) {
            /* a step to the right with the upper end still unknown */
            hi = fmin(hi, log_bound(c, il - i));
            hi_lazy = 0;
        }
        if (newton_ok) {
            if (fabs(step) <= accept && xn >= lo && xn <= hi) {
                x = xn;
                break;
            }
            /* Newton stays inside the bracket and at least halves its step,
             * else bisection */
            if (!(xn > lo && xn < hi) || fabs(2 * step) > fabs(dx_old)) newton_ok = 0;
        }
        if (!newton_ok && hi_lazy) {
            hi = fmin(hi, log_bound(c, il - i));
            hi_lazy = 0;
        }
        dx_old = dx;
        if (newton_ok) {
            dx = step;
        } else {
            xn = 0.5 * (lo + hi);
            dx = xn - x;
        }
        /* converged: the step is below an ulp of x (or of nVt near vd = 0), or
         * the residual is at the rounding level of I */
        double tol = 2 * DBL_EPSILON * fabs(xn) + 1e-17 * vs;
        if (fabs(dx) <= tol || (isfinite(f) && fabs(f) <= 2 * DBL_EPSILON * scale) || hi - lo <= tol) {
            /* (x itself may lie outside the bracket when the current overflowed there) */
            if (newton_ok || !(x >= lo && x <= hi)) x = xn;
            break;
        }
        x = xn;
    }
    (void)lo_open;
    if (c->a > 0 && x <= c->vbr) x = nextafter(c->vbr, 0);
    /* df: the slope at the last iterate, within a step of 1e-8 nVt (or at the
     * rounding level of I) of the root */
    if (state) {
        state->vd = x;
        state->i = i;
        state->di = df;
    }
    *v = x - i * c->rs;
    if (dv_di) *dv_di = 1.0 / df - c->rs;
    return x;
}

pvacc_status pvacc_cell_at_diode_voltage(pvacc_context *ctx, const pvacc_cell_model *model, double g, double vd,
                                         double *out_i, double *out_v)
{
    pvacc_status st = pvacc_cell_model_check(ctx, model);
    if (st) return st;
    if (!(isfinite(g) && g >= 0)) return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "irradiance %g must be >= 0", g);
    if (!isfinite(vd) || (model->breakdown_a > 0 && vd <= model->breakdown_vbr))
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "diode voltage %g must be finite and above vbr", vd);
    if (!out_i || !out_v) return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "cell: NULL output");
    pv_cell c;
    pv_cell_prepare(model, &c);
    double i = pv_cell_current(&c, c.il_per_g * g, vd, NULL, NULL);
    *out_i = i;
    *out_v = vd - i * c.rs;
    return PVACC_OK;
}

pvacc_status pvacc_cell_voltage_at_current(pvacc_context *ctx, const pvacc_cell_model *model, double g,
                                           const double *currents, size_t count, double *voltages)
{
    pvacc_status st = pvacc_cell_model_check(ctx, model);
    if (st) return st;
    if (!(isfinite(g) && g >= 0)) return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "irradiance %g must be >= 0", g);
    if (count && (!currents || !voltages)) return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "cell: NULL array");
    pv_cell c;
    pv_cell_prepare(model, &c);
    pv_cell_state state = {NAN, 0, 0};
    for (size_t k = 0; k < count; ++k) {
        if (!isfinite(currents[k]))
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "currents[%zu] = %g is not finite", k, currents[k]);
        pv_cell_solve(&c, c.il_per_g * g, currents[k], &state, &voltages[k], NULL);
    }
    return PVACC_OK;
}
