/*
 * pvacc_electrical.h - what the shading costs in watts: PV cells wired into
 * bypass groups, modules and strings, solved exactly hour by hour (issue 9).
 *
 * A cell is the single-diode model with an optional second diode of ideality
 * 2 (PVMismatch's cell) and Bishop's (1988) reverse-bias term, written in the
 * diode voltage Vd:
 *
 *   I  = IL - I0 (exp(Vd/(n Vt)) - 1) - I02 (exp(Vd/(2 Vt)) - 1) - Vd/Rsh
 *           - a (Vd/Rsh) (1 - Vd/Vbr)^(-m)
 *   V  = Vd - I Rs,   IL = IL_ref G / G_ref,   Vt = k T / q
 *
 * with k and q of CODATA 2018 (exact in the SI).  I falls and V rises
 * strictly with Vd on (Vbr, +inf), so every cell has one voltage for every
 * current.  Cells in series form bypass groups: a group's voltage is
 * max(sum of its cells' voltages, bypass_v) (an ideal bypass diode that
 * conducts at bypass_v, e.g. -0.5 V; the cells then carry the smaller current
 * at which their sum is bypass_v).  Groups in series form a module (a module
 * without bypass diodes is one unclamped chain), modules in series a string,
 * strings in parallel one maximum power point tracker (no blocking diodes: a
 * string above its own open-circuit voltage takes current back).
 *
 * Solved exactly, not on interpolated IV grids: each cell's voltage at a
 * current is a safeguarded Newton/bisection solve for Vd; the power curve is
 * scanned (uniformly and around every bypass group's weakest cells) and every
 * local maximum is refined to floating-point precision by a bracketed root
 * search on the analytic dP/dI (one string) or dP/dV (strings in parallel).
 *
 * These functions need no Embree; errors are reported on a context
 * (pvacc_context_last_error), naming the value at fault.  A committed circuit
 * is immutable and may be solved from many threads at once.
 */
#ifndef PVACC_ELECTRICAL_H
#define PVACC_ELECTRICAL_H

#include "pvacc.h"

#ifdef __cplusplus
extern "C" {
#endif

/* CODATA 2018 (exact since the 2019 SI) */
#define PVACC_BOLTZMANN_J_PER_K 1.380649e-23
#define PVACC_ELEMENTARY_CHARGE_C 1.602176634e-19
#define PVACC_MAX_CIRCUIT_CELLS (1u << 24)

/* One cell's parameters (LAYOUT.json's "cell"). */
typedef struct pvacc_cell_model {
    double il_ref;        /* A, photocurrent at g_ref (>= 0) */
    double g_ref;         /* W/m2 (> 0) */
    double i0;            /* A, saturation current of the first diode (> 0) */
    double n;             /* its ideality factor (> 0) */
    double i02;           /* A, saturation current of the second diode, ideality 2 (>= 0; 0 = none) */
    double rs;            /* ohm (>= 0) */
    double rsh;           /* ohm (> 0, finite) */
    double temperature_c; /* cell temperature, deg C (> -273.15) */
    double breakdown_a;   /* Bishop's a (>= 0; 0 = no breakdown term) */
    double breakdown_vbr; /* V, breakdown voltage (< 0) */
    double breakdown_m;   /* Bishop's exponent m (>= 0) */
} pvacc_cell_model;

/* The contract's defaults: il_ref 9, g_ref 1000, i0 1e-10, n 1, i02 0,
 * rs 0.005, rsh 10, 25 C, a 0.002, vbr -15, m 3. */
PVACC_API void pvacc_cell_model_init(pvacc_cell_model *model);

/* k T / q in volts. */
PVACC_API double pvacc_thermal_voltage(double temperature_c);

/* PVACC_ERROR_INVALID_ARGUMENT naming the first field at fault (NULL context allowed): each value
 * finite and within bounds far outside any real cell (il_ref <= 1e4 A, g_ref 1e-3..1e5, i0 1e-40..100 A,
 * n 0.1..100, i02 <= 100 A, rs <= 1e4 ohm, rsh 1e-6..1e12 ohm, temperature -273.15..1000 C, breakdown
 * a <= 1000, vbr -1e4..0, m <= 100), inside which every solve stays in floating-point range. */
PVACC_API pvacc_status pvacc_cell_model_check(pvacc_context *context, const pvacc_cell_model *model);

/* The explicit parametrisation: current and voltage of a cell at irradiance g
 * and diode voltage vd (vd > vbr when the breakdown term is on). */
PVACC_API pvacc_status pvacc_cell_at_diode_voltage(pvacc_context *context, const pvacc_cell_model *model,
                                                   double g, double vd, double *out_i, double *out_v);

/* The cell's voltage at each of count currents (the inverse of the above). */
PVACC_API pvacc_status pvacc_cell_voltage_at_current(pvacc_context *context, const pvacc_cell_model *model,
                                                     double g, const double *currents, size_t count,
                                                     double *voltages);

/* ---------------------------------------------------------------- circuits */

typedef struct pvacc_circuit pvacc_circuit;

/* bypass_v: the voltage at which a group's bypass diode conducts (<= 0). */
PVACC_API pvacc_status pvacc_circuit_create(pvacc_context *context, double bypass_v, pvacc_circuit **out_circuit);
PVACC_API void pvacc_circuit_destroy(pvacc_circuit *circuit);

/* A module of cell_count cells in series (they get the next cell_count cell
 * indices, in series order); group_sizes: group_count consecutive counts that
 * sum to cell_count, each group bypassed by one diode (group_count 0 = no
 * bypass diodes).  Groups are numbered over the circuit in module order. */
PVACC_API pvacc_status pvacc_circuit_add_module(pvacc_circuit *circuit, const pvacc_cell_model *cell,
                                                uint32_t cell_count, const uint32_t *group_sizes,
                                                uint32_t group_count, uint32_t *out_module);
/* A string: modules in series, each module in exactly one string. */
PVACC_API pvacc_status pvacc_circuit_add_string(pvacc_circuit *circuit, const uint32_t *modules,
                                                uint32_t module_count);
/* Checks that every module is in a string; no more additions after it. */
PVACC_API pvacc_status pvacc_circuit_commit(pvacc_circuit *circuit);

typedef struct pvacc_circuit_info {
    uint32_t cell_count, group_count, module_count, string_count;
} pvacc_circuit_info;
PVACC_API pvacc_status pvacc_circuit_get_info(const pvacc_circuit *circuit, pvacc_circuit_info *out_info);

typedef struct pvacc_peak {
    double p_w, i_a, v_v;
} pvacc_peak;

/* Everything but mpp and peak_count is optional (NULL = not wanted). */
typedef struct pvacc_circuit_result {
    pvacc_peak mpp;           /* the global maximum power point (all dark: 0 W at 0 A) */
    uint32_t peak_count;      /* local maxima of positive power found (>= 1 unless all dark) */
    uint32_t peak_capacity;   /* size of peaks */
    pvacc_peak *peaks;        /* sorted by power, peaks[0] == mpp */
    double *cell_v;           /* cell_count: each cell's voltage at the MPP */
    double *cell_i;           /* cell_count: its current (less than the string's in a bypassed group) */
    uint8_t *group_bypassed;  /* group_count: 1 if the group's bypass diode conducts at the MPP */
    double *string_i;         /* string_count: each string's current at the MPP */
} pvacc_circuit_result;

/* irradiance: cell_count values, W/m2 (finite, >= 0). */
PVACC_API pvacc_status pvacc_circuit_solve(const pvacc_circuit *circuit, const double *irradiance,
                                           pvacc_circuit_result *result);

/* One string's voltage at each of count currents. */
PVACC_API pvacc_status pvacc_circuit_string_voltage(const pvacc_circuit *circuit, const double *irradiance,
                                                    uint32_t string_index, const double *currents,
                                                    size_t count, double *voltages);
/* The array's current (sum over strings) at each of count voltages. */
PVACC_API pvacc_status pvacc_circuit_current(const pvacc_circuit *circuit, const double *irradiance,
                                             const double *voltages, size_t count, double *currents);

/* Many hours in one call: hour h's irradiance is irradiance[h * cell_count ..].
 * Outputs are arrays of hour_count (cell_v/cell_i: hour_count * cell_count,
 * group_bypassed: hour_count * group_count, peaks: hour_count * peak_capacity),
 * each optional.  p_uniform_w: the power with every cell at the hour's mean
 * irradiance over all cells (the mismatch reference). */
typedef struct pvacc_circuit_batch {
    size_t hour_count;
    const double *irradiance;
    uint32_t threads;          /* 0 = all cores */
    double *p_mp_w, *i_mp_a, *v_mp_v;
    double *p_uniform_w;
    uint32_t peak_capacity;
    pvacc_peak *peaks;
    uint32_t *peak_count;
    double *cell_v, *cell_i;
    uint8_t *group_bypassed;
} pvacc_circuit_batch;

PVACC_API pvacc_status pvacc_circuit_solve_hours(const pvacc_circuit *circuit, const pvacc_circuit_batch *batch);

#ifdef __cplusplus
}
#endif

#endif /* PVACC_ELECTRICAL_H */
