/* circuit.c - cells wired into bypass groups, modules, strings and one
 * maximum power point tracker: building and checking the circuit, and the
 * batch over many hours.  The solve itself is in mpp.c. */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "circuit.h"
#include "context.h"

pvacc_status pvacc_circuit_create(pvacc_context *ctx, double bypass_v, pvacc_circuit **out)
{
    if (!out) return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "circuit: NULL output");
    *out = NULL;
    if (!(isfinite(bypass_v) && bypass_v <= 0))
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "circuit: bypass_v = %g must be finite and <= 0", bypass_v);
    pvacc_circuit *c = calloc(1, sizeof *c);
    if (!c) return pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "circuit: out of memory");
    c->context = ctx;
    c->bypass_v = bypass_v;
    *out = c;
    return PVACC_OK;
}

void pvacc_circuit_destroy(pvacc_circuit *c)
{
    if (!c) return;
    free(c->models), free(c->model_params), free(c->modules), free(c->segments), free(c->string_modules);
    free(c->strings), free(c->pos_cell), free(c->pos_model), free(c->string_pos), free(c->sseg),
        free(c->string_sseg);
    free(c);
}

static int grow(void **p, uint32_t *cap, uint32_t need, size_t size)
{
    if (need <= *cap) return 1;
    uint32_t n = *cap ? *cap : 8;
    while (n < need) n *= 2;
    void *q = realloc(*p, (size_t)n * size);
    if (!q) return 0;
    *p = q;
    *cap = n;
    return 1;
}

pvacc_status pvacc_circuit_add_module(pvacc_circuit *c, const pvacc_cell_model *cell, uint32_t cell_count,
                                      const uint32_t *group_sizes, uint32_t group_count, uint32_t *out_module)
{
    if (!c) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_context *ctx = c->context;
    if (c->committed) return pv_fail(ctx, PVACC_ERROR_INVALID_STATE, "circuit: already committed");
    uint32_t index = c->module_count;
    pvacc_status st = pvacc_cell_model_check(ctx, cell);
    if (st) {
        char message[512];
        snprintf(message, sizeof message, "%s", pvacc_context_last_error(ctx));
        return pv_fail(ctx, st, "module %u: %s", index, message);
    }
    if (cell_count == 0) return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "module %u: no cells", index);
    if ((uint64_t)c->cell_count + cell_count > PVACC_MAX_CIRCUIT_CELLS)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "module %u: more than %u cells in the circuit", index,
                       PVACC_MAX_CIRCUIT_CELLS);
    if (group_count && !group_sizes)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "module %u: NULL bypass group sizes", index);
    if (group_count > cell_count)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "module %u: %u bypass groups for %u cells", index,
                       group_count, cell_count);
    uint64_t sum = 0;
    for (uint32_t g = 0; g < group_count; ++g) {
        if (group_sizes[g] == 0)
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "module %u: bypass group %u has no cells", index, g);
        sum += group_sizes[g];
    }
    if (group_count && sum != cell_count)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                       "module %u: bypass groups sum to %llu cells, the module has %u", index,
                       (unsigned long long)sum, cell_count);
    uint32_t nseg = group_count ? group_count : 1;
    if (!grow((void **)&c->models, &c->model_cap, c->model_count + 1, sizeof *c->models) ||
        !grow((void **)&c->model_params, &c->model_params_cap, c->model_count + 1, sizeof *c->model_params) ||
        !grow((void **)&c->modules, &c->module_cap, c->module_count + 1, sizeof *c->modules) ||
        !grow((void **)&c->segments, &c->segment_cap, c->segment_count + nseg, sizeof *c->segments))
        return pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "module %u: out of memory", index);
    /* one model per module (modules with the same parameters share nothing:
     * the cost is per cell, not per model) */
    uint32_t model = c->model_count++;
    c->model_params[model] = *cell;
    pv_cell_prepare(cell, &c->models[model]);
    pv_module *m = &c->modules[c->module_count++];
    m->first_cell = c->cell_count;
    m->cell_count = cell_count;
    m->first_segment = c->segment_count;
    m->segment_count = nseg;
    m->model = model;
    m->string = UINT32_MAX;
    uint32_t first = c->cell_count;
    for (uint32_t g = 0; g < nseg; ++g) {
        pv_segment *s = &c->segments[c->segment_count++];
        s->first = first;
        s->count = group_count ? group_sizes[g] : cell_count;
        s->group = group_count ? c->group_count++ : PV_NO_GROUP;
        first += s->count;
    }
    c->cell_count += cell_count;
    if (out_module) *out_module = index;
    return PVACC_OK;
}

pvacc_status pvacc_circuit_add_string(pvacc_circuit *c, const uint32_t *modules, uint32_t module_count)
{
    if (!c) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_context *ctx = c->context;
    if (c->committed) return pv_fail(ctx, PVACC_ERROR_INVALID_STATE, "circuit: already committed");
    uint32_t index = c->string_count;
    if (module_count == 0 || !modules)
        return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "string %u: no modules", index);
    for (uint32_t k = 0; k < module_count; ++k) {
        if (modules[k] >= c->module_count)
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "string %u: module %u does not exist (%u modules)",
                           index, modules[k], c->module_count);
        uint32_t other = c->modules[modules[k]].string;
        for (uint32_t j = 0; j < k && other == UINT32_MAX; ++j)
            if (modules[j] == modules[k]) other = index;
        if (other != UINT32_MAX)
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "string %u: module %u is already in string %u", index,
                           modules[k], other);
    }
    if (!grow((void **)&c->strings, &c->string_cap, c->string_count + 1, sizeof *c->strings) ||
        !grow((void **)&c->string_modules, &c->string_modules_cap, c->string_modules_count + module_count,
              sizeof *c->string_modules))
        return pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "string %u: out of memory", index);
    pv_string *s = &c->strings[c->string_count++];
    s->first_module = c->string_modules_count;
    s->module_count = module_count;
    for (uint32_t k = 0; k < module_count; ++k) {
        c->string_modules[c->string_modules_count++] = modules[k];
        c->modules[modules[k]].string = index;
    }
    return PVACC_OK;
}

pvacc_status pvacc_circuit_commit(pvacc_circuit *c)
{
    if (!c) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_context *ctx = c->context;
    if (c->committed) return pv_fail(ctx, PVACC_ERROR_INVALID_STATE, "circuit: already committed");
    if (c->string_count == 0) return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "circuit: no strings");
    for (uint32_t m = 0; m < c->module_count; ++m)
        if (c->modules[m].string == UINT32_MAX)
            return pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "circuit: module %u is in no string", m);
    uint32_t n = c->cell_count, S = c->string_count;
    c->pos_cell = malloc(n * sizeof *c->pos_cell);
    c->pos_model = malloc(n * sizeof *c->pos_model);
    c->string_pos = malloc((S + 1) * sizeof *c->string_pos);
    c->sseg = malloc(c->segment_count * sizeof *c->sseg);
    c->string_sseg = malloc((S + 1) * sizeof *c->string_sseg);
    if (!c->pos_cell || !c->pos_model || !c->string_pos || !c->sseg || !c->string_sseg)
        return pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "circuit: out of memory");
    uint32_t pos = 0, seg = 0;
    for (uint32_t s = 0; s < S; ++s) {
        c->string_pos[s] = pos;
        c->string_sseg[s] = seg;
        const pv_string *st = &c->strings[s];
        for (uint32_t k = 0; k < st->module_count; ++k) {
            const pv_module *m = &c->modules[c->string_modules[st->first_module + k]];
            for (uint32_t g = 0; g < m->segment_count; ++g) {
                const pv_segment *sg = &c->segments[m->first_segment + g];
                pv_segment *out = &c->sseg[seg++];
                out->first = pos + (sg->first - m->first_cell);
                out->count = sg->count;
                out->group = sg->group;
            }
            for (uint32_t j = 0; j < m->cell_count; ++j) {
                c->pos_cell[pos] = m->first_cell + j;
                c->pos_model[pos] = m->model;
                pos++;
            }
        }
    }
    c->string_pos[S] = pos;
    c->string_sseg[S] = seg;
    uint32_t max_cells = 0;
    for (uint32_t s = 0; s < S; ++s)
        if (c->string_pos[s + 1] - c->string_pos[s] > max_cells) max_cells = c->string_pos[s + 1] - c->string_pos[s];
    c->max_string_cells = max_cells;
    c->committed = 1;
    return PVACC_OK;
}

pvacc_status pvacc_circuit_get_info(const pvacc_circuit *c, pvacc_circuit_info *info)
{
    if (!c || !info) return PVACC_ERROR_INVALID_ARGUMENT;
    info->cell_count = c->cell_count;
    info->group_count = c->group_count;
    info->module_count = c->module_count;
    info->string_count = c->string_count;
    return PVACC_OK;
}

static pvacc_status check_ready(const pvacc_circuit *c, const double *irradiance)
{
    if (!c) return PVACC_ERROR_INVALID_ARGUMENT;
    if (!c->committed) return pv_fail(c->context, PVACC_ERROR_INVALID_STATE, "circuit: not committed");
    if (!irradiance) return pv_fail(c->context, PVACC_ERROR_INVALID_ARGUMENT, "circuit: NULL irradiance");
    return PVACC_OK;
}

pvacc_status pvacc_circuit_solve(const pvacc_circuit *c, const double *irradiance, pvacc_circuit_result *r)
{
    pvacc_status st = check_ready(c, irradiance);
    if (st) return st;
    if (!r) return pv_fail(c->context, PVACC_ERROR_INVALID_ARGUMENT, "circuit: NULL result");
    if (r->peak_capacity && !r->peaks)
        return pv_fail(c->context, PVACC_ERROR_INVALID_ARGUMENT, "circuit: peak_capacity %u with NULL peaks",
                       r->peak_capacity);
    pv_work *w = pv_work_create(c);
    if (!w) return pv_fail(c->context, PVACC_ERROR_OUT_OF_MEMORY, "circuit: out of memory");
    st = pv_work_solve(w, irradiance, 0, r);
    pv_work_destroy(w);
    return st;
}

pvacc_status pvacc_circuit_string_voltage(const pvacc_circuit *c, const double *irradiance, uint32_t string_index,
                                          const double *currents, size_t count, double *voltages)
{
    pvacc_status st = check_ready(c, irradiance);
    if (st) return st;
    if (string_index >= c->string_count)
        return pv_fail(c->context, PVACC_ERROR_INVALID_ARGUMENT, "circuit: string %u does not exist (%u strings)",
                       string_index, c->string_count);
    if (count && (!currents || !voltages)) return pv_fail(c->context, PVACC_ERROR_INVALID_ARGUMENT, "circuit: NULL array");
    for (size_t k = 0; k < count; ++k)
        if (!isfinite(currents[k]))
            return pv_fail(c->context, PVACC_ERROR_INVALID_ARGUMENT, "currents[%zu] = %g is not finite", k,
                           currents[k]);
    pv_work *w = pv_work_create(c);
    if (!w) return pv_fail(c->context, PVACC_ERROR_OUT_OF_MEMORY, "circuit: out of memory");
    st = pv_work_load(w, irradiance, 0);
    for (size_t k = 0; k < count && !st; ++k) voltages[k] = pv_string_voltage(w, string_index, currents[k], NULL);
    pv_work_destroy(w);
    return st;
}

pvacc_status pvacc_circuit_current(const pvacc_circuit *c, const double *irradiance, const double *voltages,
                                   size_t count, double *currents)
{
    pvacc_status st = check_ready(c, irradiance);
    if (st) return st;
    if (count && (!currents || !voltages)) return pv_fail(c->context, PVACC_ERROR_INVALID_ARGUMENT, "circuit: NULL array");
    for (size_t k = 0; k < count; ++k)
        if (!isfinite(voltages[k]))
            return pv_fail(c->context, PVACC_ERROR_INVALID_ARGUMENT, "voltages[%zu] = %g is not finite", k,
                           voltages[k]);
    pv_work *w = pv_work_create(c);
    if (!w) return pv_fail(c->context, PVACC_ERROR_OUT_OF_MEMORY, "circuit: out of memory");
    st = pv_work_load(w, irradiance, 0);
    if (!st) st = pv_work_tables(w);
    for (size_t k = 0; k < count && !st; ++k) {
        double total = 0;
        for (uint32_t s = 0; s < c->string_count; ++s) total += pv_string_current(w, s, voltages[k], NULL);
        currents[k] = total;
    }
    pv_work_destroy(w);
    return st;
}

/* ------------------------------------------------------------------ batch */

typedef struct batch_run {
    const pvacc_circuit *circuit;
    const pvacc_circuit_batch *batch;
    atomic_size_t next;
    atomic_int status;
} batch_run;

static void *batch_worker(void *arg)
{
    batch_run *run = arg;
    const pvacc_circuit *c = run->circuit;
    const pvacc_circuit_batch *b = run->batch;
    pv_work *w = pv_work_create(c);
    double *uniform = malloc((size_t)c->cell_count * sizeof *uniform);
    if (!w || !uniform) {
        int expected = PVACC_OK;
        atomic_compare_exchange_strong(&run->status, &expected, PVACC_ERROR_OUT_OF_MEMORY);
        pv_fail(c->context, PVACC_ERROR_OUT_OF_MEMORY, "circuit batch: out of memory");
        pv_work_destroy(w);
        free(uniform);
        return NULL;
    }
    size_t n = c->cell_count;
    for (;;) {
        if (atomic_load(&run->status) != PVACC_OK) break;
        size_t h = atomic_fetch_add(&run->next, 1);
        if (h >= b->hour_count) break;
        const double *g = b->irradiance + h * n;
        pvacc_circuit_result r = {0};
        r.peak_capacity = b->peaks ? b->peak_capacity : 0;
        r.peaks = b->peaks ? b->peaks + h * b->peak_capacity : NULL;
        r.cell_v = b->cell_v ? b->cell_v + h * n : NULL;
        r.cell_i = b->cell_i ? b->cell_i + h * n : NULL;
        r.group_bypassed = b->group_bypassed ? b->group_bypassed + h * c->group_count : NULL;
        pvacc_status st = pv_work_solve(w, g, h, &r);
        if (!st && b->p_uniform_w) {
            double mean = 0;
            for (size_t k = 0; k < n; ++k) mean += g[k];
            mean /= (double)n;
            for (size_t k = 0; k < n; ++k) uniform[k] = mean;
            pvacc_circuit_result u = {0};
            st = pv_work_solve(w, uniform, h, &u);
            b->p_uniform_w[h] = u.mpp.p_w;
        }
        if (st) {
            int expected = PVACC_OK;
            atomic_compare_exchange_strong(&run->status, &expected, (int)st);
            break;
        }
        if (b->p_mp_w) b->p_mp_w[h] = r.mpp.p_w;
        if (b->i_mp_a) b->i_mp_a[h] = r.mpp.i_a;
        if (b->v_mp_v) b->v_mp_v[h] = r.mpp.v_v;
        if (b->peak_count) b->peak_count[h] = r.peak_count;
    }
    pv_work_destroy(w);
    free(uniform);
    return NULL;
}

pvacc_status pvacc_circuit_solve_hours(const pvacc_circuit *c, const pvacc_circuit_batch *b)
{
    if (!c || !b) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_status st = check_ready(c, b->irradiance);
    if (st) return st;
    if (b->peaks && !b->peak_capacity)
        return pv_fail(c->context, PVACC_ERROR_INVALID_ARGUMENT, "circuit batch: peaks with peak_capacity 0");
    if (b->threads > PVACC_MAX_THREADS)
        return pv_fail(c->context, PVACC_ERROR_INVALID_ARGUMENT, "circuit batch: threads %u must be <= %u",
                       b->threads, PVACC_MAX_THREADS);
    if (b->hour_count == 0) return PVACC_OK;
    uint32_t threads = b->threads;
    if (!threads) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        threads = n > 0 ? (uint32_t)(n < (long)PVACC_MAX_THREADS ? n : PVACC_MAX_THREADS) : 1;
    }
    if (threads > b->hour_count) threads = (uint32_t)b->hour_count;
    batch_run run = {.circuit = c, .batch = b};
    atomic_init(&run.next, 0);
    atomic_init(&run.status, PVACC_OK);
    if (threads == 1) {
        batch_worker(&run);
        return (pvacc_status)atomic_load(&run.status);
    }
    pthread_t *ids = calloc(threads, sizeof *ids);
    if (!ids) return pv_fail(c->context, PVACC_ERROR_OUT_OF_MEMORY, "circuit batch: out of memory");
    uint32_t started = 0;
    while (started < threads && pthread_create(&ids[started], NULL, batch_worker, &run) == 0) started++;
    if (started == 0) {
        free(ids);
        return pv_fail(c->context, PVACC_ERROR_THREAD, "circuit batch: could not start a thread");
    }
    for (uint32_t t = 0; t < started; ++t) pthread_join(ids[t], NULL);
    free(ids);
    return (pvacc_status)atomic_load(&run.status);
}
