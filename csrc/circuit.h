/* circuit.h - internal: the circuit's layout and the per-thread workspace of
 * its solve (mpp.c). */
#ifndef PVACC_CIRCUIT_H
#define PVACC_CIRCUIT_H

#include <stddef.h>
#include <stdint.h>

#include "cell_iv.h"
#include "pvacc_electrical.h"

#define PV_NO_GROUP UINT32_MAX

/* A run of cells in series: a bypass group (group != PV_NO_GROUP, clamped at
 * bypass_v) or a module without bypass diodes (one unclamped chain). */
typedef struct pv_segment {
    uint32_t first, count, group;
} pv_segment;

typedef struct pv_module {
    uint32_t first_cell, cell_count, first_segment, segment_count, model, string;
} pv_module;

typedef struct pv_string {
    uint32_t first_module, module_count;
} pv_string;

struct pvacc_circuit {
    pvacc_context *context;
    double bypass_v;
    int committed;
    pv_cell *models;
    pvacc_cell_model *model_params;
    uint32_t model_count, model_cap, model_params_cap;
    pv_module *modules;
    uint32_t module_count, module_cap;
    pv_segment *segments; /* in cell numbering */
    uint32_t segment_count, segment_cap, group_count, cell_count;
    pv_string *strings;
    uint32_t string_count, string_cap;
    uint32_t *string_modules;
    uint32_t string_modules_count, string_modules_cap;
    /* after commit: cells in string order ("positions") */
    uint32_t *pos_cell, *pos_model;
    uint32_t *string_pos;  /* string s holds positions string_pos[s] .. string_pos[s+1]-1 */
    pv_segment *sseg;      /* segments in position numbering, string by string */
    uint32_t *string_sseg; /* string s holds sseg[string_sseg[s] .. string_sseg[s+1]-1] */
    uint32_t max_string_cells;
};

typedef struct pv_work pv_work;

pv_work *pv_work_create(const pvacc_circuit *circuit);
void pv_work_destroy(pv_work *work);
/* Checks and takes one hour's irradiance (hour only names it in errors). */
pvacc_status pv_work_load(pv_work *work, const double *irradiance, size_t hour);
/* Each string's scan table (needed by pv_string_current). */
pvacc_status pv_work_tables(pv_work *work);
/* Loads, solves and fills the result. */
pvacc_status pv_work_solve(pv_work *work, const double *irradiance, size_t hour, pvacc_circuit_result *result);
/* One string's voltage at current i, and dV/dI. */
double pv_string_voltage(pv_work *work, uint32_t s, double i, double *dv_di);
/* One string's current at voltage v (after pv_work_tables), and dV/dI there. */
double pv_string_current(pv_work *work, uint32_t s, double v, double *dv_di);

#endif
