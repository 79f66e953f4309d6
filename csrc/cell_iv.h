/* cell_iv.h - internal: one cell's IV relation in its diode voltage, and the
 * safeguarded solve for the diode voltage at a given current. */
#ifndef PVACC_CELL_IV_H
#define PVACC_CELL_IV_H

#include "pvacc_electrical.h"

typedef struct pv_cell {
    double il_per_g;     /* il_ref / g_ref */
    double i0, nvt, inv_nvt;
    double i02, inv_2vt;
    double rs, rsh, inv_rsh;
    double a, vbr, m;    /* a == 0: no breakdown term */
    int n_is_one;        /* exp(vd/2Vt) = sqrt(exp(vd/nVt)) */
    int m_int;           /* m as a small integer, or -1 */
} pv_cell;

void pv_cell_prepare(const pvacc_cell_model *model, pv_cell *cell);

/* I(vd) and dI/dvd; *scale = sum of the magnitudes of its terms (the
 * rounding level of I).  vd must be > vbr when a > 0. */
double pv_cell_current(const pv_cell *c, double il, double vd, double *di_dvd, double *scale);

/* A previous solution: diode voltage, current and dI/dvd there (vd NAN: none). */
typedef struct pv_cell_state {
    double vd, i, di;
} pv_cell_state;

/* The diode voltage at which the cell carries current i, starting from
 * *state (may be NULL) and updating it.  Writes the cell voltage and dV/dI. */
double pv_cell_solve(const pv_cell *c, double il, double i, pv_cell_state *state, double *v, double *dv_di);

#ifdef PV_PROFILE
extern long pv_profile_newton;
#endif

#endif
