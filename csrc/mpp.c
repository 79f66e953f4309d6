/* mpp.c - the exact solve of a circuit for one hour: string voltages at a
 * current (cells by their diode voltage), string currents at a voltage, the
 * scan of the power curve and the refinement of every local maximum, and the
 * operating point of every cell and bypass group at the maximum.
 *
 * Why a bracketed root of dP/dx finds every maximum exactly: each cell's V(I)
 * is smooth and strictly decreasing; a bypass clamp max(sum, bypass_v) only
 * makes the string's dV/dI jump up (less negative), so dP/dI = V + I dV/dI
 * (and, for strings in parallel, dP/dV = sum I + V sum dI/dV) has upward jumps
 * only.  A bracket with dP > 0 at its left end and dP < 0 at its right end
 * therefore holds a point where dP crosses zero continuously from + to -, a
 * local maximum, and Brent's bracketed root search converges to one. */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "circuit.h"
#include "context.h"

#define PV_UNIFORM_I 24        /* uniform points of a string's current scan */
#define PV_UNIFORM_V 32        /* uniform points of the array's voltage scan */
#define PV_KNEE_MERGE 1e-3     /* first merge distance (share of the range) when knees are too many */
#define PV_MAX_KNEES 128
#define PV_SUBDIVIDE_DEPTH 4   /* halvings of an interval that hides a maximum */

typedef struct pv_key {
    double il;
    uint32_t model, pos;
} pv_key;

typedef struct pv_found {
    double p, x, y; /* power, scan coordinate, the other coordinate */
} pv_found;

typedef struct dbuf {
    double *v;
    size_t n, cap;
} dbuf;

struct pv_work {
    const pvacc_circuit *c;
    const double *g;
    size_t hour;
    int failed; /* out of memory inside a scan */
    double *il;       /* by position */
    uint32_t *cls_of; /* by position */
    double *cls_il, *cls_v, *cls_dv;
    pv_cell_state *cls_st;
    uint32_t *cls_model, *cls_first;
    double *il_max;   /* by string */
    double *str_i;    /* by string: last current (warm start) */
    pv_key *keys;
    dbuf tab_i, tab_v; /* the strings' scan tables, one after the other */
    size_t *tab_first;
    dbuf x, knees;
    pv_found *found;
    size_t found_n, found_cap;
    pv_cell_state *seg_st; /* by position: warm starts of the bypassed-group solve */
};

static int dbuf_push(pv_work *w, dbuf *b, double v)
{
    if (b->n == b->cap) {
        size_t cap = b->cap ? 2 * b->cap : 64;
        double *q = realloc(b->v, cap * sizeof *q);
        if (!q) {
            w->failed = 1;
            return 0;
        }
        b->v = q;
        b->cap = cap;
    }
    b->v[b->n++] = v;
    return 1;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static int cmp_key(const void *a, const void *b)
{
    const pv_key *x = a, *y = b;
    if (x->model != y->model) return x->model < y->model ? -1 : 1;
    return (x->il > y->il) - (x->il < y->il);
}

static int cmp_found(const void *a, const void *b)
{
    const pv_found *x = a, *y = b;
    return (x->p < y->p) - (x->p > y->p); /* descending power */
}

pv_work *pv_work_create(const pvacc_circuit *c)
{
    pv_work *w = calloc(1, sizeof *w);
    if (!w) return NULL;
    w->c = c;
    size_t n = c->cell_count ? c->cell_count : 1, S = c->string_count;
    w->il = malloc(n * sizeof *w->il);
    w->cls_of = malloc(n * sizeof *w->cls_of);
    w->cls_il = malloc(n * sizeof *w->cls_il);
    w->cls_st = malloc(n * sizeof *w->cls_st);
    w->cls_v = malloc(n * sizeof *w->cls_v);
    w->cls_dv = malloc(n * sizeof *w->cls_dv);
    w->cls_model = malloc(n * sizeof *w->cls_model);
    w->seg_st = malloc(n * sizeof *w->seg_st);
    w->cls_first = malloc((S + 1) * sizeof *w->cls_first);
    w->il_max = malloc((S + 1) * sizeof *w->il_max);
    w->str_i = malloc((S + 1) * sizeof *w->str_i);
    w->tab_first = malloc((S + 1) * sizeof *w->tab_first);
    w->keys = malloc(n * sizeof *w->keys);
    if (!w->il || !w->cls_of || !w->cls_il || !w->cls_st || !w->cls_v || !w->cls_dv || !w->cls_model ||
        !w->seg_st || !w->cls_first || !w->il_max || !w->str_i || !w->tab_first || !w->keys) {
        pv_work_destroy(w);
        return NULL;
    }
    return w;
}

void pv_work_destroy(pv_work *w)
{
    if (!w) return;
    free(w->il), free(w->cls_of), free(w->cls_il), free(w->cls_st), free(w->cls_v), free(w->cls_dv);
    free(w->cls_model), free(w->seg_st), free(w->cls_first), free(w->il_max), free(w->str_i), free(w->tab_first);
    free(w->keys), free(w->tab_i.v), free(w->tab_v.v), free(w->x.v), free(w->knees.v), free(w->found);
    free(w);
}

/* Cells of a string with the same model and photocurrent behave alike: each
 * such class is solved once per current. */
pvacc_status pv_work_load(pv_work *w, const double *g, size_t hour)
{
    const pvacc_circuit *c = w->c;
    for (uint32_t k = 0; k < c->cell_count; ++k)
        if (!(isfinite(g[k]) && g[k] >= 0))
            return pv_fail(c->context, PVACC_ERROR_INVALID_ARGUMENT,
                           "hour %zu, cell %u: irradiance %g must be finite and >= 0", hour, k, g[k]);
    w->g = g;
    w->hour = hour;
    w->failed = 0;
    uint32_t next_class = 0;
    for (uint32_t s = 0; s < c->string_count; ++s) {
        uint32_t p0 = c->string_pos[s], p1 = c->string_pos[s + 1];
        double il_max = 0;
        for (uint32_t p = p0; p < p1; ++p) {
            uint32_t model = c->pos_model[p];
            double il = c->models[model].il_per_g * g[c->pos_cell[p]];
            w->il[p] = il;
            if (il > il_max) il_max = il;
            w->keys[p - p0] = (pv_key){il, model, p};
        }
        w->il_max[s] = il_max;
        qsort(w->keys, p1 - p0, sizeof *w->keys, cmp_key);
        w->cls_first[s] = next_class;
        for (uint32_t k = 0; k < p1 - p0; ++k) {
            const pv_key *key = &w->keys[k];
            if (k == 0 || key->model != w->keys[k - 1].model || key->il != w->keys[k - 1].il) {
                w->cls_il[next_class] = key->il;
                w->cls_model[next_class] = key->model;
                w->cls_st[next_class] = (pv_cell_state){NAN, 0, 0};
                next_class++;
            }
            w->cls_of[key->pos] = next_class - 1;
        }
        w->str_i[s] = NAN;
    }
    w->cls_first[c->string_count] = next_class;
    return PVACC_OK;
}

#ifdef PV_PROFILE
long pv_profile_string_evals, pv_profile_cell_solves;
#endif

double pv_string_voltage(pv_work *w, uint32_t s, double i, double *dv_di)
{
    const pvacc_circuit *c = w->c;
#ifdef PV_PROFILE
    pv_profile_string_evals++;
    pv_profile_cell_solves += w->cls_first[s + 1] - w->cls_first[s];
#endif
    for (uint32_t k = w->cls_first[s]; k < w->cls_first[s + 1]; ++k)
        pv_cell_solve(&c->models[w->cls_model[k]], w->cls_il[k], i, &w->cls_st[k], &w->cls_v[k], &w->cls_dv[k]);
    double v = 0, d = 0;
    for (uint32_t q = c->string_sseg[s]; q < c->string_sseg[s + 1]; ++q) {
        const pv_segment *sg = &c->sseg[q];
        double sv = 0, sd = 0;
        for (uint32_t p = sg->first; p < sg->first + sg->count; ++p) {
            uint32_t k = w->cls_of[p];
            sv += w->cls_v[k];
            sd += w->cls_dv[k];
        }
        if (sg->group != PV_NO_GROUP && sv < c->bypass_v) {
            sv = c->bypass_v;
            sd = 0;
        }
        v += sv;
        d += sd;
    }
    if (dv_di) *dv_di = d;
    return v;
}

/* ------------------------------------------------------- Brent's zeroin */

typedef double (*pv_fn)(pv_work *w, void *arg, double x, double *aux);

/* Root of f on [a, b] with f(a), f(b) of opposite signs (Brent 1973, as in
 * netlib's zeroin); *aux_root gets the aux value computed with f at the root. */
static double zeroin(pv_work *w, pv_fn f, void *arg, double a, double fa, double aux_a, double b, double fb,
                     double aux_b, double tol_abs, double *aux_root)
{
    double c = a, fc = fa, aux_c = aux_a, d = b - a, e = d;
    for (int iter = 0; iter < 200; ++iter) {
        if ((fb > 0 && fc > 0) || (fb < 0 && fc < 0)) {
            c = a, fc = fa, aux_c = aux_a;
            d = e = b - a;
        }
        if (fabs(fc) < fabs(fb)) {
            a = b, fa = fb, aux_a = aux_b;
            b = c, fb = fc, aux_b = aux_c;
            c = a, fc = fa, aux_c = aux_a;
        }
        double tol1 = 2 * DBL_EPSILON * fabs(b) + 0.5 * tol_abs;
        double xm = 0.5 * (c - b);
        if (fabs(xm) <= tol1 || fb == 0) break;
        if (fabs(e) >= tol1 && fabs(fa) > fabs(fb)) {
            double s = fb / fa, p, q;
            if (a == c) {
                p = 2 * xm * s;
                q = 1 - s;
            } else {
                double qq = fa / fc, r = fb / fc;
                p = s * (2 * xm * qq * (qq - r) - (b - a) * (r - 1));
                q = (qq - 1) * (r - 1) * (s - 1);
            }
            if (p > 0) q = -q; else p = -p;
            if (2 * p < fmin(3 * xm * q - fabs(tol1 * q), fabs(e * q))) {
                e = d;
                d = p / q;
            } else {
                d = xm;
                e = d;
            }
        } else {
            d = xm;
            e = d;
        }
        a = b, fa = fb, aux_a = aux_b;
        b += fabs(d) > tol1 ? d : (xm > 0 ? tol1 : -tol1);
        fb = f(w, arg, b, &aux_b);
    }
    if (aux_root) *aux_root = aux_b;
    return b;
}

/* ------------------------------------------------ a string at a voltage */

typedef struct pv_vtarget {
    uint32_t s;
    double v;
} pv_vtarget;

/* The string's current at voltage v: V(I) falls with I, bracketed from the
 * string's scan table (or by stepping out beyond it), then Newton kept
 * inside the bracket, bisection when it is slow. */
double pv_string_current(pv_work *w, uint32_t s, double v, double *dv_di)
{
    const double *ti = w->tab_i.v + w->tab_first[s], *tv = w->tab_v.v + w->tab_first[s];
    size_t n = w->tab_first[s + 1] - w->tab_first[s];
    double lo, hi, glo, ghi; /* g = V(I) - v: g(lo) >= 0 >= g(hi) */
    double scale = w->il_max[s] > 0 ? w->il_max[s] : 1e-3;
    if (tv[0] < v) {
        hi = ti[0], ghi = tv[0] - v;
        double step = 1e-3 * scale;
        for (int k = 0;; ++k) {
            lo = ti[0] - step;
            glo = pv_string_voltage(w, s, lo, NULL) - v;
            if (glo >= 0 || k > 200) break;
            hi = lo, ghi = glo;
            step *= 4;
        }
    } else if (tv[n - 1] > v) {
        lo = ti[n - 1], glo = tv[n - 1] - v;
        double step = 1e-3 * scale;
        for (int k = 0;; ++k) {
            hi = ti[n - 1] + step;
            ghi = pv_string_voltage(w, s, hi, NULL) - v;
            if (ghi <= 0 || k > 200) break;
            lo = hi, glo = ghi;
            step *= 4;
        }
    } else {
        /* first table entry with tv <= v (tv is non-increasing) */
        size_t a = 0, b = n - 1;
        while (b - a > 1) {
            size_t m = (a + b) / 2;
            if (tv[m] <= v) b = m; else a = m;
        }
        if (tv[a] <= v) b = a;
        if (b == 0) {
            lo = hi = ti[0], glo = ghi = tv[0] - v;
        } else {
            lo = ti[b - 1], glo = tv[b - 1] - v;
            hi = ti[b], ghi = tv[b] - v;
        }
    }
    double x = w->str_i[s];
    if (!(x > lo && x < hi)) x = glo - ghi > 0 ? lo + (hi - lo) * glo / (glo - ghi) : 0.5 * (lo + hi);
    if (glo == 0) x = lo;
    else if (ghi == 0) x = hi;
    double d = 0, dx_old = hi - lo, dx = dx_old;
    for (int iter = 0; iter < 200; ++iter) {
        double g = pv_string_voltage(w, s, x, &d) - v;
        if (g == 0) break;
        if (g > 0) lo = x; else hi = x;
        int newton = d < 0;
        double step = 0;
        if (newton) {
            step = g / d;
            double xn = x - step;
            if (!(xn > lo && xn < hi) || fabs(2 * step) > fabs(dx_old)) newton = 0;
        }
        dx_old = dx;
        double xn = newton ? x - step : 0.5 * (lo + hi);
        dx = xn - x;
        double tol = 2 * DBL_EPSILON * fabs(x) + 1e-16 * scale;
        if (fabs(dx) <= tol || hi - lo <= tol) {
            if (newton) x = xn;
            break;
        }
        x = xn;
    }
    w->str_i[s] = x;
    pv_string_voltage(w, s, x, &d); /* leaves the cells at x */
    if (dv_di) *dv_di = d;
    return x;
}

/* --------------------------------------------------------- power scans */

/* P and dP/dx at x; *y the other coordinate (V for a current scan, I for a
 * voltage scan). */
typedef void (*pv_objective)(pv_work *w, void *arg, double x, double *p, double *dp, double *y);

static void obj_current(pv_work *w, void *arg, double i, double *p, double *dp, double *y)
{
    uint32_t s = *(const uint32_t *)arg;
    double dv;
    double v = pv_string_voltage(w, s, i, &dv);
    *p = i * v;
    *dp = v + i * dv;
    *y = v;
}

static void obj_voltage(pv_work *w, void *arg, double v, double *p, double *dp, double *y)
{
    (void)arg;
    double total = 0, didv = 0;
    for (uint32_t s = 0; s < w->c->string_count; ++s) {
        double dv;
        total += pv_string_current(w, s, v, &dv);
        didv += dv < 0 ? 1.0 / dv : -1e300;
    }
    *p = v * total;
    *dp = total + v * didv;
    *y = total;
}

typedef struct pv_scan {
    pv_objective f;
    void *arg;
    double tol_abs;
    int refine;
} pv_scan;

static double dp_fn(pv_work *w, void *arg, double x, double *aux)
{
    const pv_scan *sc = arg;
    double p, dp, y;
    sc->f(w, sc->arg, x, &p, &dp, &y);
    /* aux packs nothing but p; y is recomputed at the root by the caller */
    *aux = p;
    return dp;
}

static void add_found(pv_work *w, double p, double x, double y)
{
    if (w->found_n == w->found_cap) {
        size_t cap = w->found_cap ? 2 * w->found_cap : 16;
        pv_found *q = realloc(w->found, cap * sizeof *q);
        if (!q) {
            w->failed = 1;
            return;
        }
        w->found = q;
        w->found_cap = cap;
    }
    w->found[w->found_n++] = (pv_found){p, x, y};
}

static void scan_interval(pv_work *w, const pv_scan *sc, double a, double pa, double da, double b, double pb,
                          double db, int depth)
{
    if (!sc->refine) return;
    if (da >= 0 && db < 0) {
        double p;
        double x = zeroin(w, dp_fn, (void *)sc, a, da, pa, b, db, pb, sc->tol_abs, &p);
        double pp, dp, y;
        sc->f(w, sc->arg, x, &pp, &dp, &y);
        if (!(pp > 0) && a >= 0 && b > 1e3 * a) {
            /* the maximum sits many decades below b (a huge photocurrent behind a
             * series resistance), beyond zeroin's 200 steps: bracket it by decades */
            for (int k = 0; k < 700 && b > 1e3 * a; ++k) {
                double t = b * 1e-3, pt, dt, yt;
                sc->f(w, sc->arg, t, &pt, &dt, &yt);
                if (!(dt < 0)) {
                    a = t, pa = pt, da = dt;
                    break;
                }
                b = t, pb = pt, db = dt;
            }
            if (da >= 0 && db < 0) {
                x = zeroin(w, dp_fn, (void *)sc, a, da, pa, b, db, pb, sc->tol_abs, &p);
                sc->f(w, sc->arg, x, &pp, &dp, &y);
            }
        }
        if (pp > 0) add_found(w, pp, x, y);
        return;
    }
    /* both ends slope the same way but the chord the other way: dP changes
     * sign inside, so a maximum hides there */
    if (depth < PV_SUBDIVIDE_DEPTH && ((da > 0 && db > 0 && pb < pa) || (da < 0 && db < 0 && pb > pa))) {
        double m = 0.5 * (a + b), pm, dm, ym;
        sc->f(w, sc->arg, m, &pm, &dm, &ym);
        scan_interval(w, sc, a, pa, da, m, pm, dm, depth + 1);
        scan_interval(w, sc, m, pm, dm, b, pb, db, depth + 1);
    }
}

/* Evaluates the sorted grid w->x, keeps (x, y) in *tab_x, *tab_y if given,
 * and refines every bracketed maximum into w->found. */
static void scan_grid(pv_work *w, const pv_scan *sc, dbuf *tab_x, dbuf *tab_y)
{
    size_t n = w->x.n;
    double pa = 0, da = 0, a = 0;
    for (size_t k = 0; k < n; ++k) {
        double x = w->x.v[k], p, dp, y;
        sc->f(w, sc->arg, x, &p, &dp, &y);
        if (tab_x) {
            dbuf_push(w, tab_x, x);
            dbuf_push(w, tab_y, y);
        }
        if (k > 0) scan_interval(w, sc, a, pa, da, x, p, dp, 0);
        a = x, pa = p, da = dp;
    }
}

static void sort_unique(dbuf *b)
{
    if (b->n < 2) return;
    qsort(b->v, b->n, sizeof *b->v, cmp_double);
    size_t m = 0;
    for (size_t k = 0; k < b->n; ++k)
        if (m == 0 || b->v[k] != b->v[m - 1]) b->v[m++] = b->v[k];
    b->n = m;
}

static double segment_voltage(pv_work *w, const pv_segment *sg, double i);
typedef struct pv_segtarget {
    const pv_segment *sg;
    double v;
} pv_segtarget;
static double seg_fn(pv_work *w, void *arg, double i, double *aux);

/* The current where bypass group sg starts to conduct (its cells' voltages
 * sum to bypass_v; the sum falls strictly with the current), or a negative
 * number if it does not within [0, X].  There dP/dI jumps upwards. */
static double clamp_current(pv_work *w, const pv_segment *sg, double X)
{
    const pvacc_circuit *c = w->c;
    for (uint32_t p = sg->first; p < sg->first + sg->count; ++p) w->seg_st[p] = (pv_cell_state){NAN, 0, 0};
    pv_segtarget t = {sg, c->bypass_v};
    double aux;
    double f0 = seg_fn(w, &t, 0.0, &aux);
    if (!(f0 > 0)) return -1;
    double fx = seg_fn(w, &t, X, &aux);
    if (!(fx < 0)) return -1;
    /* bracket by decades first: the clamp may sit many decades below X
     * (beyond zeroin's 200 steps); then a relative tolerance */
    double a = 0, fa = f0, b = X, fb = fx;
    for (int k = 0; k < 700; ++k) {
        double x = b * 1e-3, fxk = seg_fn(w, &t, x, &aux);
        if (!(x > 0)) break;
        if (fxk > 0) {
            a = x, fa = fxk;
            break;
        }
        b = x, fb = fxk;
    }
    return zeroin(w, seg_fn, &t, a, fa, 0, b, fb, 0, 1e-300, &aux);
}

/* The current grid of string s: uniform over [0, max IL] and around its
 * knees, the photocurrents where cells turn to reverse bias (the two weakest
 * cells of each bypass group, every cell of a chain without bypass diodes). */
static void current_grid(pv_work *w, uint32_t s)
{
    const pvacc_circuit *c = w->c;
    double X = w->il_max[s];
    w->x.n = 0;
    for (int k = 0; k <= PV_UNIFORM_I; ++k) dbuf_push(w, &w->x, X * k / PV_UNIFORM_I);
    w->knees.n = 0;
    /* Both sides of every group's clamp current: dP/dI jumps up there, so a
     * scan interval that straddles one could hide a maximum right after it
     * (the points are twice zeroin's error bound either side of its root). */
    for (uint32_t q = c->string_sseg[s]; q < c->string_sseg[s + 1]; ++q) {
        const pv_segment *sg = &c->sseg[q];
        if (sg->group == PV_NO_GROUP) {
            for (uint32_t p = sg->first; p < sg->first + sg->count; ++p) dbuf_push(w, &w->knees, w->il[p]);
            continue;
        }
        double m1 = INFINITY, m2 = INFINITY;
        for (uint32_t p = sg->first; p < sg->first + sg->count; ++p) {
            double il = w->il[p];
            if (il < m1) m2 = m1, m1 = il;
            else if (il < m2) m2 = il;
        }
        /* (a group may clamp without any knee: through its series resistances) */
        double ic = clamp_current(w, sg, X);
        if (ic > 0) {
            double d = 8 * DBL_EPSILON * ic + 1e-300; /* twice zeroin's bound on its error */
            if (ic - d > 0) dbuf_push(w, &w->x, ic - d);
            if (ic + d < X) dbuf_push(w, &w->x, ic + d);
        }
        dbuf_push(w, &w->knees, m1);
        /* the second weakest cell matters only if it turns before the group is bypassed */
        if (isfinite(m2) && !(ic > 0 && m2 >= ic)) dbuf_push(w, &w->knees, m2);
    }
    sort_unique(&w->knees);
    /* Knees are kept apart however close they are (two cells a few W/m2 apart
     * in different groups make two peaks a few mA apart); only a chain with
     * more than PV_MAX_KNEES distinct photocurrents has its knees merged. */
    double merge = 0;
    size_t m;
    for (;;) {
        m = 0;
        for (size_t k = 0; k < w->knees.n; ++k) {
            double v = w->knees.v[k];
            if (!(v > 0) || v >= X * (1 - 1e-12)) continue;
            if (m == 0 || v - w->knees.v[m - 1] > merge) w->knees.v[m++] = v;
        }
        if (m <= PV_MAX_KNEES) break;
        merge = merge > 0 ? 2 * merge : PV_KNEE_MERGE * X;
    }
    w->knees.n = m;
    /* Just below a knee, dP/dI < 0 only where IL - I < I nVt / V_string: a
     * relative width of about nVt / V_string (5e-2 for one cell, 1e-4 for
     * 600), so one point sits a quarter of that below each knee. */
    double nvt = INFINITY;
    for (uint32_t k = w->cls_first[s]; k < w->cls_first[s + 1]; ++k)
        if (c->models[w->cls_model[k]].nvt < nvt) nvt = c->models[w->cls_model[k]].nvt;
    double cells = (double)(c->string_pos[s + 1] - c->string_pos[s]);
    double near = 0.25 * nvt / (0.7 * cells);
    if (!(near < 1e-3)) near = 1e-3;
    if (near < 1e-9) near = 1e-9;
    for (size_t k = 0; k < m; ++k) {
        double v = w->knees.v[k];
        /* below the knee (a narrow peak before it), at it (the cell's diode
         * voltage 0: about its steepest slope, where dP is lowest), and half
         * way to the next one */
        dbuf_push(w, &w->x, v * (1 - near));
        dbuf_push(w, &w->x, v);
        double next = k + 1 < m ? w->knees.v[k + 1] : X;
        dbuf_push(w, &w->x, 0.5 * (v + next));
    }
    sort_unique(&w->x);
}

pvacc_status pv_work_tables(pv_work *w)
{
    const pvacc_circuit *c = w->c;
    w->tab_i.n = w->tab_v.n = 0;
    for (uint32_t s = 0; s < c->string_count; ++s) {
        w->tab_first[s] = w->tab_i.n;
        current_grid(w, s);
        pv_scan sc = {obj_current, &s, 0, 0};
        scan_grid(w, &sc, &w->tab_i, &w->tab_v);
    }
    w->tab_first[c->string_count] = w->tab_i.n;
    if (w->failed) return pv_fail(c->context, PVACC_ERROR_OUT_OF_MEMORY, "circuit: out of memory");
    return PVACC_OK;
}

/* --------------------------------------------------- bypassed groups */

static double segment_voltage(pv_work *w, const pv_segment *sg, double i)
{
    const pvacc_circuit *c = w->c;
    double sum = 0;
    for (uint32_t p = sg->first; p < sg->first + sg->count; ++p) {
        double v;
        pv_cell_solve(&c->models[c->pos_model[p]], w->il[p], i, &w->seg_st[p], &v, NULL);
        sum += v;
    }
    return sum;
}

static double seg_fn(pv_work *w, void *arg, double i, double *aux)
{
    const pv_segtarget *t = arg;
    *aux = 0;
    return segment_voltage(w, t->sg, i) - t->v;
}

/* Writes the cells of string s at current i (the smaller current of the
 * cells of a bypassed group) and the groups' bypass states. */
static void report_string(pv_work *w, uint32_t s, double i, pvacc_circuit_result *r)
{
    const pvacc_circuit *c = w->c;
    pv_string_voltage(w, s, i, NULL);
    for (uint32_t q = c->string_sseg[s]; q < c->string_sseg[s + 1]; ++q) {
        const pv_segment *sg = &c->sseg[q];
        double sv = 0;
        for (uint32_t p = sg->first; p < sg->first + sg->count; ++p) sv += w->cls_v[w->cls_of[p]];
        int bypassed = sg->group != PV_NO_GROUP && sv < c->bypass_v;
        if (sg->group != PV_NO_GROUP && r->group_bypassed) r->group_bypassed[sg->group] = (uint8_t)bypassed;
        if (!r->cell_v && !r->cell_i) continue;
        if (!bypassed) {
            for (uint32_t p = sg->first; p < sg->first + sg->count; ++p) {
                uint32_t cell = c->pos_cell[p];
                if (r->cell_v) r->cell_v[cell] = w->cls_v[w->cls_of[p]];
                if (r->cell_i) r->cell_i[cell] = i;
            }
            continue;
        }
        /* the cells carry ig < i with their voltages summing to bypass_v;
         * at 0 A their sum is >= 0 >= bypass_v */
        for (uint32_t p = sg->first; p < sg->first + sg->count; ++p) w->seg_st[p] = w->cls_st[w->cls_of[p]];
        pv_segtarget t = {sg, c->bypass_v};
        double aux;
        double f0 = seg_fn(w, &t, 0.0, &aux), f1 = sv - c->bypass_v;
        double ig = f0 <= 0 ? 0.0 : zeroin(w, seg_fn, &t, 0.0, f0, 0, i, f1, 0, 1e-16 * fabs(i), &aux);
        for (uint32_t p = sg->first; p < sg->first + sg->count; ++p) {
            double v;
            pv_cell_solve(&c->models[c->pos_model[p]], w->il[p], ig, &w->seg_st[p], &v, NULL);
            uint32_t cell = c->pos_cell[p];
            if (r->cell_v) r->cell_v[cell] = v;
            if (r->cell_i) r->cell_i[cell] = ig;
        }
    }
    if (r->string_i) r->string_i[s] = i;
}

/* ----------------------------------------------------------- the solve */

pvacc_status pv_work_solve(pv_work *w, const double *g, size_t hour, pvacc_circuit_result *r)
{
    const pvacc_circuit *c = w->c;
    pvacc_status st = pv_work_load(w, g, hour);
    if (st) return st;
    w->found_n = 0;
    uint32_t S = c->string_count;
    int dark = 1;
    for (uint32_t s = 0; s < S; ++s)
        if (w->il_max[s] > 0) dark = 0;
    double *currents = malloc(S * sizeof *currents);
    if (!currents) return pv_fail(c->context, PVACC_ERROR_OUT_OF_MEMORY, "circuit: out of memory");
    if (dark) {
        for (uint32_t s = 0; s < S; ++s) currents[s] = 0;
        r->mpp = (pvacc_peak){0, 0, pv_string_voltage(w, 0, 0, NULL)};
    } else if (S == 1) {
        uint32_t s = 0;
        current_grid(w, s);
        /* a relative tolerance (zeroin adds 2 eps |x|): the maximum may sit far below the range's
         * scale (e.g. a huge photocurrent behind a series resistance) */
        pv_scan sc = {obj_current, &s, 1e-300, 1};
        scan_grid(w, &sc, NULL, NULL);
    } else {
        st = pv_work_tables(w);
        if (st) {
            free(currents);
            return st;
        }
        double vmax = 0;
        for (uint32_t s = 0; s < S; ++s) {
            double v0 = w->tab_v.v[w->tab_first[s]]; /* the string's open-circuit voltage (first entry: I = 0) */
            if (v0 > vmax) vmax = v0;
        }
        w->x.n = 0;
        for (int k = 0; k <= PV_UNIFORM_V; ++k) dbuf_push(w, &w->x, vmax * k / PV_UNIFORM_V);
        for (size_t k = 0; k < w->tab_v.n; ++k)
            if (w->tab_v.v[k] > 0 && w->tab_v.v[k] < vmax) dbuf_push(w, &w->x, w->tab_v.v[k]);
        sort_unique(&w->x);
        pv_scan sc = {obj_voltage, NULL, 1e-300, 1};
        scan_grid(w, &sc, NULL, NULL);
    }
    if (w->failed) {
        free(currents);
        return pv_fail(c->context, PVACC_ERROR_OUT_OF_MEMORY, "circuit: out of memory");
    }
    if (!dark) {
        if (w->found_n > 1) qsort(w->found, w->found_n, sizeof *w->found, cmp_found);
        if (w->found_n == 0) {
            /* (not expected: dP > 0 at 0 and < 0 at the range's end always brackets one) */
            r->mpp = (pvacc_peak){0, 0, 0};
        } else if (S == 1) {
            r->mpp = (pvacc_peak){w->found[0].p, w->found[0].x, w->found[0].y};
        } else {
            r->mpp = (pvacc_peak){w->found[0].p, w->found[0].y, w->found[0].x};
        }
        if (S == 1) {
            currents[0] = r->mpp.i_a;
        } else {
            for (uint32_t s = 0; s < S; ++s) currents[s] = pv_string_current(w, s, r->mpp.v_v, NULL);
        }
    }
    r->peak_count = (uint32_t)w->found_n;
    for (uint32_t k = 0; k < r->peak_count && k < r->peak_capacity; ++k) {
        const pv_found *f = &w->found[k];
        r->peaks[k] = S == 1 ? (pvacc_peak){f->p, f->x, f->y} : (pvacc_peak){f->p, f->y, f->x};
    }
    for (uint32_t s = 0; s < S; ++s) report_string(w, s, currents[s], r);
    free(currents);
    return PVACC_OK;
}
