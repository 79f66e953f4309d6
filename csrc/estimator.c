/* estimator.c - Monte Carlo estimate of the accessibility of light at a point.
 *
 * Directions come in batches (replicates) of batch_size from a density q; each
 * batch yields an unbiased estimate of Acc, and the standard error comes from
 * the spread of the batch means (for Owen-scrambled Sobol batches this is the
 * randomised-QMC error estimate).  The cosine-weighted warp is shared by all
 * samplers: the sky-importance sampler only reshapes (u, v) on the unit square
 * with a piecewise-constant table of the sky radiance, so q = cos/pi * p(u, v)
 * and each sample contributes pi * L * V / p(u, v) / E_ref. */
#include "estimator.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "sampling.h"
#include "sky.h"

#define PV_PACKET 8

/* Rays from one point, filled across batches: each lane remembers the batch
 * (its slot in the group being traced) that its value belongs to. */
typedef struct pv_packet {
    struct RTCRay8 rays;
    _Alignas(32) int valid[PV_PACKET]; /* Embree loads the mask with aligned vector loads */
    double value[PV_PACKET];
    uint32_t slot[PV_PACKET];
    uint32_t uncertain_slot[PV_PACKET]; /* where an uncertain ray's light is also summed, or NO_SLOT */
    uint32_t sun_slot[PV_PACKET];       /* where a sun ray's light is also summed, or NO_SLOT */
    uint32_t bin[PV_PACKET];   /* tally bin of the ray */
    int count;
} pv_packet;


static void packet_reset(pv_packet *packet, const float origin[3])
{
    for (int k = 0; k < PV_PACKET; ++k) {
        packet->rays.org_x[k] = origin[0];
        packet->rays.org_y[k] = origin[1];
        packet->rays.org_z[k] = origin[2];
        packet->rays.tnear[k] = 0.0f;
        packet->rays.tfar[k] = INFINITY;
        packet->rays.time[k] = 0.0f;
        packet->rays.mask[k] = 0xFFFFFFFFu;
        packet->rays.id[k] = (unsigned)k;
        packet->rays.flags[k] = 0;
        packet->valid[k] = 0;
    }
    packet->count = 0;
}

#define NO_SLOT UINT32_MAX

/* A batch's sums: its estimate, then the light of its uncertain rays that were
 * not blocked, hemisphere and sun apart: what sampling could have got wrong.
 * A ray is certain when the bounds prove it open and the light around it is
 * smooth (its cell wholly above or below the horizon; a sun disc clear of the
 * horizon and of the face's plane): no rare event can hide there. */
enum {
    SUM_ALL = 0,
    SUM_UNCERTAIN_SKY = PV_GROUP,
    SUM_UNCERTAIN_SUN = 2 * PV_GROUP,
    SUM_SUN = 3 * PV_GROUP, /* the sun's part of the estimate: sizes the sun's share of the rays */
    SUM_SLOTS = 4 * PV_GROUP
};

/* open: the bounds prove the ray unoccluded; it keeps its lane (so that values
 * are summed in the same order as if it were traced) but is not traced.
 * uncertain_base: SUM_UNCERTAIN_SKY or SUM_UNCERTAIN_SUN, or NO_SLOT for a
 * certain ray. */
static void packet_add(pv_packet *packet, const float origin[3], const double d[3], double value, uint32_t slot,
                       uint32_t uncertain_base, int sun, uint32_t bin, int open)
{
    int k = packet->count++;
    packet->bin[k] = bin;
    packet->uncertain_slot[k] = uncertain_base == NO_SLOT ? NO_SLOT : uncertain_base + slot;
    packet->sun_slot[k] = sun ? SUM_SUN + slot : NO_SLOT;
    packet->rays.org_x[k] = origin[0];
    packet->rays.org_y[k] = origin[1];
    packet->rays.org_z[k] = origin[2];
    packet->slot[k] = slot;
    packet->rays.dir_x[k] = (float)d[0];
    packet->rays.dir_y[k] = (float)d[1];
    packet->rays.dir_z[k] = (float)d[2];
    packet->rays.tfar[k] = INFINITY;
    packet->valid[k] = open ? 0 : -1;
    packet->value[k] = value;
}

/* Grows an array to count elements, keeping it as it was if realloc fails
 * (then ok becomes 0): the worker's buffers grow several at a time. */
#define PV_GROW(array, count, ok)                                           \
    do {                                                                    \
        void *grown_ = realloc((array), (size_t)(count) * sizeof *(array)); \
        if (grown_) (array) = grown_;                                       \
        else (ok) = 0;                                                      \
    } while (0)

static void tally_push(pv_worker_state *s, uint32_t bin, double value, uint32_t batch)
{
    if (s->tally_count == s->tally_capacity) {
        size_t capacity = s->tally_capacity ? 2 * s->tally_capacity : 1024;
        int ok = 1;
        PV_GROW(s->tally_bin, capacity, ok);
        PV_GROW(s->tally_batch, capacity, ok);
        PV_GROW(s->tally_value, capacity, ok);
        if (!ok) {
            s->out_of_memory = 1;
            return;
        }
        s->tally_capacity = capacity;
    }
    s->tally_bin[s->tally_count] = bin;
    s->tally_batch[s->tally_count] = batch;
    s->tally_value[s->tally_count++] = value;
}

void pv_worker_state_free(pv_worker_state *state)
{
    free(state->sun_cdf), free(state->sun_guide);
    state->sun_guide = NULL;
    free(state->sun_weight), free(state->sun_exact_part), free(state->sun_sectors);
    free(state->sun_ring_lo), free(state->sun_ring_hi);
    free(state->exact_suns), free(state->exact_sun_value);
    free(state->exact_out_cell), free(state->exact_out_bin), free(state->exact_out_value);
    state->sun_weight = state->sun_exact_part = state->exact_sun_value = state->exact_out_value = NULL;
    state->sun_sectors = NULL, state->sun_ring_lo = state->sun_ring_hi = NULL;
    state->exact_suns = state->exact_out_cell = state->exact_out_bin = NULL;
    state->exact_out_count = state->exact_out_capacity = 0, state->sun_cdf_capacity = 0;
    free(state->tally_bin);
    free(state->tally_batch);
    free(state->tally_value);
    free(state->tile_shift);
    free(state->tile_values);
    free(state->tile_tally_bin), free(state->tile_tally_value), free(state->tally_scratch);
    state->tile_tally_bin = NULL, state->tile_tally_value = state->tally_scratch = NULL;
    free(state->tile_record_bin), free(state->tile_record_batch), free(state->tile_record_value);
    state->tile_record_bin = state->tile_record_batch = NULL, state->tile_record_value = NULL;
    state->tile_tally_count = state->tile_tally_capacity = state->tally_scratch_bins = state->tile_record_count = 0;
    state->sun_cdf = NULL, state->tally_bin = state->tally_batch = NULL, state->tally_value = NULL;
    state->tile_shift = state->tile_values = NULL;
    state->tile_capacity = 0;
}

/* Traces the packet and adds the values of unoccluded rays to their batches. */
static void packet_flush(const pv_estimator *e, pv_worker_state *s, pv_packet *packet, double *sums)
{
    if (!packet->count) return;
    int traced = 0;
    for (int k = 0; k < packet->count; ++k) traced |= packet->valid[k];
    if (traced) { /* Embree leaves invalid lanes (open sky) as they are: unoccluded */
        pv_occluded_args args;
        pv_occluded_args_init(&args);
        PV_OCCLUDED8(packet->valid, e->scene, &args, &packet->rays);
    }
    for (int k = 0; k < packet->count; ++k) {
        if (packet->rays.tfar[k] >= 0) {
            sums[packet->slot[k]] += packet->value[k];
            if (packet->uncertain_slot[k] != NO_SLOT) sums[packet->uncertain_slot[k]] += packet->value[k];
            if (packet->sun_slot[k] != NO_SLOT) sums[packet->sun_slot[k]] += packet->value[k];
            if (s->tally_on) tally_push(s, packet->bin[k], packet->value[k], s->tally_batch_base + packet->slot[k]);
        }
        packet->valid[k] = 0;
    }
    packet->count = 0;
}

/* World z in a point's frame: z = r A cos(phi - phi*) + sqrt(1 - r^2) n_z,
 * with r = sqrt(u); A and phi* once per frame. */
typedef struct z_frame {
    double amplitude, peak, n_z;
} z_frame;

static z_frame z_frame_of(const double t[3], const double b[3], const double n[3])
{
    z_frame f = {hypot(t[2], b[2]), atan2(b[2], t[2]), n[2]};
    return f;
}

/* The highest world z reached inside the cell u in [u0, u1], phi in [p0, p1]
 * of the cosine-warped square, and the (r, phi) where it is reached:
 * maximise over phi on the arc, then over r (concave in r when n_z >= 0,
 * else an endpoint). */
static double frame_highest_z(const z_frame *f, double u0, double u1, double p0, double p1, double *out_r,
                              double *out_phi)
{
    const double amplitude = f->amplitude, peak = f->peak;
    double best_phi = p0, best_cos = cos(p0 - peak);
    double shifted = peak - floor((peak - p0) / (2 * M_PI)) * 2 * M_PI; /* peak mapped into [p0, p0 + 2 pi) */
    if (shifted <= p1) {
        best_phi = shifted, best_cos = 1;
    } else if (cos(p1 - peak) > best_cos) {
        best_phi = p1, best_cos = cos(p1 - peak);
    }
    double c = amplitude * best_cos, r0 = sqrt(u0), r1 = sqrt(u1);
    double candidates[3] = {r0, r1, r0};
    if (f->n_z >= 0 && c > 0) {
        double r_star = c / hypot(c, f->n_z);
        if (r_star > r0 && r_star < r1) candidates[2] = r_star;
    }
    double best = -2, best_r = r0;
    for (int k = 0; k < 3; ++k) {
        double r = candidates[k], z = r * c + sqrt(fmax(0.0, 1 - r * r)) * f->n_z;
        if (z > best) best = z, best_r = r;
    }
    *out_r = best_r, *out_phi = best_phi;
    return best;
}

/* The same, with the direction where it is reached (world space). */
static double highest_z(double u0, double u1, double p0, double p1, const double t[3], const double b[3],
                        const double n[3], double out[3])
{
    const z_frame f = z_frame_of(t, b, n);
    double best_r, best_phi, best = frame_highest_z(&f, u0, u1, p0, p1, &best_r, &best_phi);
    double local[3] = {best_r * cos(best_phi), best_r * sin(best_phi), sqrt(fmax(0.0, 1 - best_r * best_r))};
    pv_to_world(local, t, b, n, out);
    return best;
}

/* The lowest world z inside the same cell, and its direction: the highest
 * of the frame turned upside down. */
static double lowest_z(double u0, double u1, double p0, double p1, const double t[3], const double b[3],
                       const double n[3], double out[3])
{
    const double t_[3] = {-t[0], -t[1], -t[2]}, b_[3] = {-b[0], -b[1], -b[2]}, n_[3] = {-n[0], -n[1], -n[2]};
    double z = -highest_z(u0, u1, p0, p1, t_, b_, n_, out);
    out[0] = -out[0], out[1] = -out[1], out[2] = -out[2];
    return z;
}

/* The last run of a table of n (a power of two) running sums c[0 .. n]
 * that x has reached: the largest j < n with c[j] <= x, by halving (no
 * dependent branch per run).  As c does not decrease, this is where a scan
 * that steps on while x >= c[j + 1] stops. */
static int run_reached(const double *c, int n, double x)
{
    int j = 0;
    for (int half = n / 2; half >= 1; half /= 2) j += x >= c[j + half] ? half : 0;
    return j;
}

/* Builds the per-point density over (ring, sector) cells of the cosine-warped
 * square from the sky's radiance table: the brightest of each cell's centre,
 * corners and highest direction, and, under a sky brighter towards the
 * horizon, its lowest (lifted to just above the horizon when the cell crosses
 * it: a bright band along the horizon, such as some hours' Perez skies, would
 * otherwise fall between the probes of the cells it crosses and be sampled
 * as rarely as dark sky: heavy-tailed weights, sigma under-reported), mixed
 * with a uniform density over the cells that can see any light.  Over a black ground, a cell entirely below the
 * horizon has zero radiance everywhere and gets probability 0; every other
 * cell keeps a share of the uniform density, so the estimator stays unbiased
 * and its weights bounded (no rare, huge samples). */
static void build_table(const pv_estimator *e, pv_worker_state *s, const double t[3], const double b[3],
                        const double n[3])
{
    enum { R = PV_TABLE_RINGS, S = PV_TABLE_SECTORS };
    float corner[(R + 1) * S];
    double local[3], d[3];
    const int black_ground = pv_sky_ground_is_black(e->sky), low_probes = pv_sky_brightens_at_horizon(e->sky);
    for (int i = 0; i <= R; ++i)
        for (int j = 0; j < S; ++j) {
            pv_cosine_local(fmin((double)i / R, 1.0), (double)j / S, local);
            pv_to_world(local, t, b, n, d);
            corner[i * S + j] = pv_sky_table_lookup(e->sky, d);
        }
    double total = 0;
    int lit = 0;
    for (int i = 0; i < R; ++i)
        for (int j = 0; j < S; ++j) {
            double top = highest_z((double)i / R, (double)(i + 1) / R, 2 * M_PI * j / S, 2 * M_PI * (j + 1) / S, t,
                                   b, n, d);
            if (black_ground && top <= 0) { /* nothing but black ground in this cell */
                s->cell_probability[i * S + j] = -1;
                continue;
            }
            double value = pv_sky_table_lookup(e->sky, d), low[3], bottom = 1;
            if (low_probes) bottom = lowest_z((double)i / R, (double)(i + 1) / R, 2 * M_PI * j / S, 2 * M_PI * (j + 1) / S,
                                     t, b, n, low);
            if (bottom < 0 && top > 0) { /* where the chord from the lowest to the highest crosses z = 0+ */
                double f = (1e-6 - bottom) / (top - bottom), h[3], length;
                for (int k = 0; k < 3; ++k) h[k] = low[k] + f * (d[k] - low[k]);
                length = sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]);
                if (length > 0) {
                    for (int k = 0; k < 3; ++k) h[k] /= length;
                    h[2] = fmax(h[2], 1e-9);
                    value = fmax(value, pv_sky_table_lookup(e->sky, h));
                }
            } else if (low_probes) {
                value = fmax(value, pv_sky_table_lookup(e->sky, low));
            }
            pv_cosine_local((i + 0.5) / R, (j + 0.5) / S, local);
            pv_to_world(local, t, b, n, d);
            value = fmax(value, pv_sky_table_lookup(e->sky, d));
            int j1 = (j + 1) % S;
            const float c4[4] = {corner[i * S + j], corner[i * S + j1], corner[(i + 1) * S + j],
                                 corner[(i + 1) * S + j1]};
            for (int k = 0; k < 4; ++k) value = fmax(value, c4[k]);
            s->cell_probability[i * S + j] = value;
            total += value;
            lit++;
        }
    /* the sky's small bright peaks, which the probes can miss: each lifts the
     * cell that holds it (a map's sun of a few pixels) */
    const double(*peak)[3];
    const float *peak_value;
    const uint32_t peaks = pv_sky_peaks(e->sky, &peak, &peak_value);
    for (uint32_t k = 0; k < peaks; ++k) {
        const double *p = peak[k];
        const double x = p[0] * t[0] + p[1] * t[1] + p[2] * t[2], y = p[0] * b[0] + p[1] * b[1] + p[2] * b[2];
        if (!(p[0] * n[0] + p[1] * n[1] + p[2] * n[2] > 0)) continue; /* behind the face */
        double azimuth = atan2(y, x);
        azimuth += azimuth < 0 ? 2 * M_PI : 0;
        int i = (int)((x * x + y * y) * R), j = (int)(azimuth * (S / (2 * M_PI)));
        i = i < 0 ? 0 : i >= R ? R - 1 : i, j = j < 0 ? 0 : j >= S ? S - 1 : j;
        double *cell = &s->cell_probability[i * S + j];
        if (*cell >= 0 && peak_value[k] > *cell) total += peak_value[k] - *cell, *cell = peak_value[k];
    }
    for (int i = 0; i < R; ++i) {
        double ring = 0;
        for (int j = 0; j < S; ++j) {
            double *p = &s->cell_probability[i * S + j];
            if (!lit) /* no light at all: any density will do, nothing is traced */
                *p = 1.0 / (R * S);
            else if (*p < 0)
                *p = 0;
            else
                *p = total > 0 ? (1 - PV_DEFENSIVE_MIX) * *p / total + PV_DEFENSIVE_MIX / lit : 1.0 / lit;
            ring += *p;
        }
        s->ring_probability[i] = ring;
    }
    double rings = 0;
    for (int i = 0; i < R; ++i) {
        double *runs = &s->cell_cumulative[i * (S + 1)], cumulative = 0;
        for (int j = 0; j < S; ++j) runs[j] = cumulative, cumulative += s->cell_probability[i * S + j];
        runs[S] = cumulative;
        s->ring_cumulative[i] = rings;
        rings += s->ring_probability[i];
    }
    s->ring_cumulative[R] = rings;
    /* for x >= g / G, the search cannot end before the run that g / G reaches
     * (y = v ring with v >= g / S is at least (g / S) ring: rounding is monotone) */
    for (int g = 0; g < 2 * R; ++g) s->ring_guide[g] = (uint8_t)run_reached(s->ring_cumulative, R, (double)g / (2 * R));
    for (int i = 0; i < R; ++i)
        for (int g = 0; g < S; ++g)
            s->sector_guide[i * S + g] = (uint8_t)run_reached(&s->cell_cumulative[i * (S + 1)], S,
                                                              (double)g / S * s->ring_probability[i]);
}

static double clamp_unit(double x) { return x < 0 ? 0 : x > 1 ? 1 : x; }

/* Maps (u, v) through the table of R x S cells (the rings' running sums,
 * then each ring's running sums of its cells, both summed in order from
 * zero); returns the density p(u, v) on the square. */
static double warp_by_table(const pv_worker_state *s, double *u, double *v)
{
    enum { R = PV_TABLE_RINGS, S = PV_TABLE_SECTORS };
    const double *rings = s->ring_cumulative, x = *u;
    /* guides (per normal, build_table) start each search a step or two from
     * its end: where run_reached would stop, without its chain of loads */
    int i = s->ring_guide[(int)(x * (2 * R)) & (2 * R - 1)];
    while (i < R - 1 && x >= rings[i + 1]) i++;
    double cumulative = rings[i];
    while (s->ring_probability[i] == 0) cumulative -= s->ring_probability[--i]; /* rounding at the end */
    double ring = s->ring_probability[i];
    double within = clamp_unit((x - cumulative) / ring);
    double y = *v * ring;
    const double *cells = &s->cell_probability[i * S], *runs = &s->cell_cumulative[i * (S + 1)];
    int j = s->sector_guide[i * S + ((int)(*v * S) & (S - 1))];
    while (j < S - 1 && y >= runs[j + 1]) j++;
    cumulative = runs[j];
    while (cells[j] == 0) cumulative -= cells[--j];
    double across = clamp_unit((y - cumulative) / cells[j]);
    *u = (i + within) / R < 1 ? (i + within) / R : 1.0;
    *v = (j + across) / S;
    return cells[j] * (R * S);
}

/* The fine table's warp: the ring on the rings' running sums, then the
 * sector within the ring on its running sums (the same mapping as
 * warp_by_table, on the fine table's 32 x 64 cells). */
_Static_assert(PV_OPEN_RINGS <= 32, "fine_guides_built holds a bit per ring");
static double warp_fine(pv_worker_state *s, double *u, double *v)
{
    enum { R = PV_OPEN_RINGS, S = PV_OPEN_SECTORS };
    const double *rings = s->fine_ring_cumulative; /* R + 1, rings[0] = 0, rings[R] = 1 */
    double x = *u;
    /* a guide table gives the ring where a run of x starts: one or two steps
     * from there */
    int i = s->fine_ring_guide[(int)(x * (2 * R)) & (2 * R - 1)];
    while (i < R - 1 && x >= rings[i + 1]) i++;
    while (rings[i + 1] - rings[i] <= 0 && i > 0) i--; /* rounding at the end */
    while (rings[i + 1] - rings[i] <= 0 && i < R - 1) i++;
    double ring = rings[i + 1] - rings[i];
    double within = clamp_unit((x - rings[i]) / ring);
    const double *cells = s->fine_cumulative + i * (S + 1); /* S + 1 per ring, normalised to the ring */
    /* the sector where a run of y starts, from the ring's guide (the last
     * sector whose running share is <= g / S: built once per classification,
     * when a sample first falls in the ring); then the same sector that
     * halving would find, the last with cells[j] <= y (halving cost a third
     * of this function on the district of bench/district.py) */
    uint8_t *guide = s->fine_sector_guide + i * S;
    if (!((s->fine_guides_built >> i) & 1)) {
        for (int g = 0, k = 0; g < S; ++g) {
            while (k < S - 1 && cells[k + 1] <= (double)g / S) k++;
            guide[g] = (uint8_t)k;
        }
        s->fine_guides_built |= 1u << i;
    }
    double y = *v;
    int j = guide[(int)(y * S) & (S - 1)];
    while (j < S - 1 && y >= cells[j + 1]) j++;
    while (cells[j + 1] - cells[j] <= 0 && j > 0) j--;
    while (cells[j + 1] - cells[j] <= 0 && j < S - 1) j++;
    double cell = cells[j + 1] - cells[j];
    double across = clamp_unit((y - cells[j]) / cell);
    *u = (i + within) / R < 1 ? (i + within) / R : 1.0;
    *v = (j + across) / S;
    return ring * cell * (R * S);
}

/* The fine cell holding (u, v) of the square: its ring and sector. */
static void cell_at(double u, double v, int *ring, int *sector)
{
    int i = (int)(u * PV_OPEN_RINGS), j = (int)(v * PV_OPEN_SECTORS);
    *ring = i < 0 ? 0 : i >= PV_OPEN_RINGS ? PV_OPEN_RINGS - 1 : i;
    *sector = j < 0 ? 0 : j >= PV_OPEN_SECTORS ? PV_OPEN_SECTORS - 1 : j;
}

/* Whether the fine cell holding (u, v) of the square is open sky. */
static int open_at(const pv_worker_state *s, double u, double v)
{
    int i, j;
    cell_at(u, v, &i, &j);
    return !((s->closed[i] >> j) & 1);
}

/* Whether the fine cell at (u, v) lies wholly above or wholly below the
 * horizon: the sky's own step there cannot fall inside it. */
static int smooth_at(const pv_worker_state *s, double u, double v)
{
    int i, j;
    cell_at(u, v, &i, &j);
    return (int)(((s->above[i] | s->below[i]) >> j) & 1);
}

/* Whether a sun's whole disc lies above the horizon and in front of the face:
 * neither cuts it. */
static int disc_clear(const double sun[3], const double n[3])
{
    const double edge = sin(PV_SUN_HALF_ANGLE) + 1e-9;
    return sun[2] > edge && sun[0] * n[0] + sun[1] * n[1] + sun[2] * n[2] > edge;
}

/* Whether the fine cell of a world direction d, in the point's frame, is
 * open sky (open_at without the warp's coordinates). */
static int open_towards(const pv_estimator *e, const pv_worker_state *s, const double d[3], const double t[3],
                        const double b[3])
{
    double x = d[0] * t[0] + d[1] * t[1] + d[2] * t[2], y = d[0] * b[0] + d[1] * b[1] + d[2] * b[2];
    int i = (int)((x * x + y * y) * PV_OPEN_RINGS);
    i = i < 0 ? 0 : i >= PV_OPEN_RINGS ? PV_OPEN_RINGS - 1 : i;
    return !((s->closed[i] >> pv_open_grid_sector(e->grid, x, y)) & 1);
}

/* Where the rays of one point start: a fixed origin, or positions spread
 * uniformly over its footprint (a triangle chosen by area, then within it the
 * square-to-triangle map (1 - r) A + r (1 - t) B + r t C, r = sqrt(s), which
 * is area-preserving and keeps strata together). */
typedef struct pv_origins {
    float fixed[3];
    const pv_footprint *footprint; /* NULL: fixed */
    double lift[3];                /* the ray-origin offset, once per point: the
                                      bound of pv_ray_origin over the footprint */
    double reach;                  /* every origin lies within reach of the point */
    double height;                 /* and at least this far above its plane */
} pv_origins;

static void origins_init(pv_origins *o, const double relative[3], const double n[3], double size,
                         const pv_footprint *footprint)
{
    pv_ray_origin(relative, n, size, o->fixed);
    o->footprint = footprint && footprint->count ? footprint : NULL;
    double offset[3], magnitude = 0;
    for (int k = 0; k < 3; ++k) {
        offset[k] = o->fixed[k] - relative[k];
        magnitude = fmax(magnitude, fabs(relative[k]));
    }
    /* the float origin's rounding: half an ulp per coordinate, with margin */
    double rounding = FLT_EPSILON * (magnitude + size);
    o->reach = sqrt(offset[0] * offset[0] + offset[1] * offset[1] + offset[2] * offset[2]) + rounding;
    o->height = offset[0] * n[0] + offset[1] * n[1] + offset[2] * n[2] - rounding;
    if (!o->footprint) return;
    double far = 0;
    for (uint32_t k = 0; k < 9 * footprint->count; ++k) {
        double a = fabs(footprint->triangles[k]);
        magnitude = a > magnitude ? a : magnitude;
    }
    for (uint32_t k = 0; k < 3 * footprint->count; ++k) {
        const double *q = footprint->triangles + 3 * k;
        double dx = q[0] - relative[0], dy = q[1] - relative[1], dz = q[2] - relative[2];
        far = fmax(far, sqrt(dx * dx + dy * dy + dz * dz));
    }
    float zero[3];
    const double origin[3] = {0, 0, 0};
    pv_ray_origin(origin, n, magnitude + size, zero); /* the same rule, at the footprint's largest coordinate */
    for (int k = 0; k < 3; ++k) o->lift[k] = zero[k];
    rounding = FLT_EPSILON * (magnitude + size);
    double lift = sqrt((double)zero[0] * zero[0] + (double)zero[1] * zero[1] + (double)zero[2] * zero[2]);
    o->reach = far + lift + rounding;
    o->height = (zero[0] * n[0] + zero[1] * n[1] + zero[2] * n[2]) - rounding;
}

static const float *origin_at(const pv_origins *o, double s, double t, float out[3])
{
    const pv_footprint *f = o->footprint;
    if (!f) return o->fixed;
    uint32_t lo = 0, hi = f->count - 1; /* the first triangle whose running share exceeds s */
    while (lo < hi) {
        uint32_t mid = lo + (hi - lo) / 2;
        if (s < f->cumulative[mid]) hi = mid;
        else lo = mid + 1;
    }
    double start = lo ? f->cumulative[lo - 1] : 0, w = f->cumulative[lo] - start;
    double within = w > 0 ? (s - start) / w : 0;
    within = within < 0 ? 0 : within > 1 ? 1 : within;
    double r = sqrt(within), ra = 1 - r, rb = r * (1 - t), rc = r * t;
    const double *a = f->triangles + 9 * (size_t)lo, *b = a + 3, *c = a + 6;
    for (int m = 0; m < 3; ++m) out[m] = (float)(ra * a[m] + rb * b[m] + rc * c[m] + o->lift[m]);
    return out;
}

/* The position sample paired with direction sample k: an independent Owen-
 * scrambled Sobol net, its index shuffled (nested uniform permutation) so the
 * pairing is random while both stay stratified ("padding"). */
static void position_sample(uint32_t k, uint32_t size, uint64_t seed, double *s, double *t)
{
    uint32_t index = pv_owen_scramble(k, (uint32_t)(seed >> 17) ^ 0x2545f491u);
    if ((size & (size - 1)) == 0) index &= size - 1; /* a permutation of the batch */
    pv_owen_sobol2(index, seed, s, t);
}

/* Per normal: the fine cells wholly above and wholly below the horizon
 * (every direction of a cell lies within its ring's radius of its centre). */
static void classify_horizon(const pv_estimator *e, pv_worker_state *s, const double t[3], const double b[3],
                             const double n[3])
{
    const pv_open_grid *g = e->grid;
    /* Most cells are found a ring at a time: centres at an elevation beyond
     * the ring's radius (and 1e-9), by a half space of directions; only the
     * band along the horizon is looked at cell by cell, by the cell's exact
     * extremes of z. */
    const double zenith[3] = {t[2], b[2], n[2]}, nadir[3] = {-t[2], -b[2], -n[2]};
    double level[PV_OPEN_RINGS];
    uint64_t sure_above[PV_OPEN_RINGS], sure_below[PV_OPEN_RINGS];
    for (int i = 0; i < PV_OPEN_RINGS; ++i)
        level[i] = g->ring_radius[i] + 1e-9 < M_PI / 2 ? sin(g->ring_radius[i] + 1e-9) : 2; /* 2: none */
    pv_open_grid_half_space(g, zenith, level, 0, sure_above);
    pv_open_grid_half_space(g, nadir, level, 0, sure_below);
    const double t_[3] = {-t[0], -t[1], -t[2]}, b_[3] = {-b[0], -b[1], -b[2]}, n_[3] = {-n[0], -n[1], -n[2]};
    const z_frame upright = z_frame_of(t, b, n), upside_down = z_frame_of(t_, b_, n_);
    for (int i = 0; i < PV_OPEN_RINGS; ++i) {
        uint64_t above = sure_above[i], below = sure_below[i];
        for (int j = 0; j < PV_OPEN_SECTORS; ++j) {
            if (((above | below) >> j) & 1) continue;
            const double u0 = (double)i / PV_OPEN_RINGS, u1 = (double)(i + 1) / PV_OPEN_RINGS;
            const double p0 = 2 * M_PI * j / PV_OPEN_SECTORS, p1 = 2 * M_PI * (j + 1) / PV_OPEN_SECTORS;
            double r, phi;
            const int up = -frame_highest_z(&upside_down, u0, u1, p0, p1, &r, &phi) >= 0; /* the lowest z */
            const int down = frame_highest_z(&upright, u0, u1, p0, p1, &r, &phi) <= 0;
            above |= (uint64_t)up << j;
            below |= (uint64_t)down << j;
        }
        s->above[i] = above, s->below[i] = below;
    }
}

/* The work a point's classification may take, per ray its estimate may
 * trace.  A ray costs 3 to 7 work units (100-250 ns); a classification that
 * leaves most of the hemisphere exact cuts the variance g-fold (7-9x on the
 * terrain of bench/bench_engine.c), which is worth (g - 1) rays per ray:
 * 32 units.  Measured there (1M triangles, classifications of ~13,800
 * units; speed at equal error against the engine without bounds,
 * docs/bench_engine.md): 0.76x at 64 samples, 0.73x at 256, 1.7x at 1024,
 * 2.7x at 4096; 8 units per ray gave up the terrain's classifications at
 * 1024 samples (0.77x there).  A classification that its next neighbours reuse
 * may cost what theirs would (about 4 of them: the ball reaches a few point
 * spacings).  After one runs out, the chunk's next points skip theirs. */
#define PV_CLASSIFY_WORK_PER_RAY 32
/* Fewer rays than this at stake, and nothing proven: no fine table (below). */
#define PV_FINE_MIN_RAYS 512
#define PV_CLASSIFY_REUSE 4
/* Fewer rays than this at stake: no quad's or fold's proof (pv_occluder_bounds_closed), whose ring queries
 * cost more than the samples they save (measured for the quads, before their proofs skipped the queries that
 * only close cells).  On the 1 m well's floor at 2 cm texels (bench/compare_builds.py, 9 runs):
 * draft (512 at stake) 0.93x as fast with it, though with 20 % fewer samples; final 1.10x; 1024 fixed
 * samples 0.96x as fast, at 1.6x less variance. */
#define PV_QUAD_MIN_RAYS 1024
/* What a sample costs, in work units (30 ns each): 130-170 ns with its ray
 * on the well's floor, 250-320 ns on the district of bench/. */
#define PV_RAY_WORK 6
/* The share of a ball's classification work that a point's own typically costs. */
#define PV_OWN_WORK_SHARE 0.7
/* How far a neighbour's sampled share may differ from a point's for its run
 * to size the point's. */
#define PV_NEIGHBOUR_SHARE_TOLERANCE 0.1
/* A tile member whose paired error bar is above this many times its target
 * runs on its own, its paired run as its pilot.  At 2 the members' share
 * above 1.5 and 2 x the target is about that of points on their own (the
 * dwelling at final: 1.6 % and 0.03 %, without tiles 1.4 % and 0.17 %); at
 * 1.5 the tiles cost 3 % more rays x error^2 there. */
#define PV_MEMBER_FALLBACK 2.0

/* The most rays the estimate of a point may trace. */
static uint64_t rays_at_stake(const pv_estimator *e, const pv_point_plan *plan)
{
    uint64_t directions = plan->fixed_samples ? plan->fixed_samples
                          : pv_plan_adaptive(e, plan) ? e->max_samples
                                                 : (uint64_t)e->max_batches * e->batch_size;
    return directions + (directions / e->batch_size + 1) * e->sun_samples;
}

/* Under a piecewise-uniform sky, the cells of ring i whose light is known
 * without a ray: open (not closed) and wholly above or below the horizon, or
 * in a half that has no light at all.  classify_horizon must have run. */
static uint64_t known_lit(const pv_estimator *e, const pv_worker_state *s, uint64_t closed, int i)
{
    const uint64_t above = s->above[i], below = s->below[i];
    return (~closed & (above | below)) | (e->lower_radiance <= 0 ? below : 0) | (e->upper_radiance <= 0 ? above : 0);
}

/* The suns (of a sky of at most PV_CLEAR_SUNS) whose discs the bounds prove
 * clear from the classification's ball: their rays need no trace and carry
 * no rare-event floor, however crowded the fine cell around the sun is (a
 * sunlit texel under the eaves, the sun a degree below the eave's edge).
 * Returns the work spent; all the suns together get at most `budget`. */
static uint64_t classify_suns(const pv_estimator *e, pv_worker_state *s, const double relative[3], const double n[3],
                              double radius, uint64_t budget)
{
    const pv_sun_set *suns = e->sun_samples ? pv_sky_suns(e->sky) : NULL;
    if (!suns || suns->count > PV_CLEAR_SUNS || s->over_budget) return 0;
    uint64_t spent = 0;
    for (uint32_t k = 0; k < suns->count && spent < budget; ++k) {
        const double *sun = suns->directions + 3 * k;
        if (!disc_clear(sun, n)) continue; /* below the horizon or behind the face, wholly or in part */
        uint64_t work = budget - spent;
        if (pv_occluder_bounds_cone_clear(e->bounds, relative, n, radius, s->open_clearance, sun, PV_SUN_HALF_ANGLE,
                                          &work))
            s->sun_clear |= 1u << k;
        spent += work;
    }
    return spent;
}

/* Per point: which cells the occluders can reach; under a piecewise-uniform
 * sky, the value of the cells known without sampling and the table that
 * samples the others (uniform over them, or the sky-importance table's
 * density restricted to them). */
static void classify_point(const pv_estimator *e, pv_worker_state *s, const double relative[3], const double t[3],
                           const double b[3], const double n[3], const pv_origins *origins, int for_neighbours,
                           double ball_reach, uint64_t rays)
{
    enum { R = PV_OPEN_RINGS, S = PV_OPEN_SECTORS };
    if (!e->bounds) {
        s->sun_clear = 0;
        s->any_open = s->use_fine = 0;
        s->exact_value = 0;
        s->share = 1;
        return;
    }
    if (s->open_valid) { /* a neighbour's classification, if it covers this point */
        double gap[3], distance;
        for (int k = 0; k < 3; ++k) gap[k] = relative[k] - s->open_anchor[k];
        distance = sqrt(gap[0] * gap[0] + gap[1] * gap[1] + gap[2] * gap[2]);
        double off_plane = fabs(gap[0] * n[0] + gap[1] * n[1] + gap[2] * n[2]);
        if (off_plane <= 0.125 * s->open_clearance && distance + origins->reach <= s->open_radius &&
            0.5 * origins->height - off_plane >= s->open_clearance)
            return;
    }
    s->classification_serial++; /* a new one: the suns split anew */
    s->any_open = s->use_fine = 0;
    s->exact_value = 0;
    s->share = 1;
    /* For this point and, if the next one shares its normal, its next
     * neighbours: a ball a few point spacings wide (cones a few degrees wider,
     * for far fewer queries).  On a curved surface, where no two points share
     * a normal, the ball holds only the point's own origins: a wider ball
     * would only close cells (near a rough surface, all of them) for nothing.
     * Where the ball costs more variance than it saves work, each point has
     * its own (choose_reuse). */
    const int reuse = for_neighbours && s->reuse_choice != PV_REUSE_OWN;
    const double radius = origins->reach + (reuse ? ball_reach : 0);
    s->open_valid = 1;
    memcpy(s->open_anchor, relative, sizeof s->open_anchor);
    s->open_radius = radius;
    s->open_clearance = 0.4 * origins->height;
    /* Cells where every ray is blocked carry no light under any sky; they are
     * solved (exact 0) only under the piecewise-uniform skies, whose open
     * cells are solved too: other skies keep their sampling as without bounds. */
    const uint64_t budget = PV_CLASSIFY_WORK_PER_RAY * rays * (reuse ? PV_CLASSIFY_REUSE : 1);
    uint64_t work = budget;
    uint32_t closed = R * S;
    s->sun_clear = 0;
    if (s->over_budget) { /* a point before it in the chunk ran out: so would this one, most likely */
        for (int i = 0; i < R; ++i) s->closed[i] = ~0ull, s->blocked[i] = 0;
    } else {
        closed = pv_occluder_bounds_closed(e->bounds, e->grid, relative, t, b, n, radius, s->open_clearance, s->closed,
                                           e->piecewise_uniform ? s->blocked : NULL, rays >= PV_QUAD_MIN_RAYS, &work);
        s->over_budget = work > budget;
        work += classify_suns(e, s, relative, n, radius, budget);
        if (reuse && !s->over_budget) s->ball_work = work > 0 ? work : 1;
    }
    s->any_open = closed < R * S;
    int blocked_any = 0;
    for (int i = 0; i < R && e->piecewise_uniform; ++i) blocked_any |= s->blocked[i] != 0;
    /* Nothing proven: sampled as without bounds, unless a piecewise-uniform
     * sky's dark half (below the horizon over a black ground) is worth a
     * table that samples only the rest.  It costs what some 60 rays do and
     * saves 30-50 % of the variance: on bench/bench_engine.c's terrain, at
     * equal error against no bounds, 0.60x at 256 samples with the table,
     * 0.76x without it; 0.52x and 0.77x at 64. */
    if (closed == R * S && !blocked_any && (!e->piecewise_uniform || rays < PV_FINE_MIN_RAYS)) return;
    if (!s->horizon_valid) {
        classify_horizon(e, s, t, b, n);
        s->horizon_valid = 1;
    }
    if (!e->piecewise_uniform) return;
    uint32_t exact = 0, sampled = 0;
    double value = 0, total = 0;
    for (int i = 0; i < R; ++i) {
        uint64_t above = s->above[i], below = s->below[i], lit = known_lit(e, s, s->closed[i], i);
        s->exact[i] = lit | s->blocked[i];
        exact += (uint32_t)__builtin_popcountll(s->exact[i]);
        lit &= ~s->blocked[i]; /* a blocked cell of the dark half adds nothing either way */
        value += __builtin_popcountll(lit & above) * e->upper_radiance +
                 __builtin_popcountll(lit & below) * e->lower_radiance;
    }
    if (!exact) return; /* nothing known: sampled as without bounds (rays skipped where open) */
    s->use_fine = 1;
    s->exact_value = M_PI * value / (R * S) * e->inverse_reference;
    for (int i = 0; i < R; ++i) {
        double ring = 0;
        for (int j = 0; j < S; ++j) {
            double w = 0;
            if (!((s->exact[i] >> j) & 1)) {
                w = e->sampler == PVACC_SAMPLER_SKY_IMPORTANCE
                        ? s->cell_probability[(i * PV_TABLE_RINGS / R) * PV_TABLE_SECTORS + j * PV_TABLE_SECTORS / S]
                        : 1.0;
                sampled++;
            }
            s->fine_probability[i * S + j] = w;
            ring += w;
        }
        s->fine_ring_probability[i] = ring;
        total += ring;
    }
    if (!(total > 0)) { /* what is left has no light at all */
        s->share = 0;
        return;
    }
    double running = 0;
    s->fine_ring_cumulative[0] = 0;
    for (int i = 0; i < R; ++i) {
        double ring = s->fine_ring_probability[i], within = 0, *c = s->fine_cumulative + i * (S + 1);
        c[0] = 0;
        for (int j = 0; j < S; ++j) {
            within += s->fine_probability[i * S + j];
            c[j + 1] = ring > 0 ? within / ring : (j + 1.0) / S;
        }
        c[S] = 1;
        running += ring / total;
        s->fine_ring_cumulative[i + 1] = running;
    }
    s->fine_ring_cumulative[R] = 1;
    /* a guide to the rings: for x = g / G, the last ring whose running sum is
     * <= x (each ring's guide to its sectors is built by warp_fine, for the
     * rings samples fall in) */
    s->fine_guides_built = 0;
    for (int g = 0, i = 0; g < 2 * R; ++g) {
        while (i < R - 1 && s->fine_ring_cumulative[i + 1] <= (double)g / (2 * R)) i++;
        s->fine_ring_guide[g] = (uint8_t)i;
    }
    s->share = (double)sampled / (R * S);
}

/* The cells a classification leaves to sampling under a piecewise-uniform
 * sky: neither known lit (known_lit) nor blocked. */
static uint32_t sampled_cells(const pv_estimator *e, const pv_worker_state *s, const uint64_t closed[PV_OPEN_RINGS],
                              const uint64_t blocked[PV_OPEN_RINGS])
{
    uint32_t count = 0;
    for (int i = 0; i < PV_OPEN_RINGS; ++i)
        count += (uint32_t)__builtin_popcountll(~(known_lit(e, s, closed[i], i) | blocked[i]));
    return count;
}

/* After the run of a chunk's first point that classified a ball for its
 * neighbours (under a piecewise-uniform sky, whose closed cells are sampled
 * and whose open and blocked ones are exact): whether the chunk's next points
 * should each have their own classification instead.  The ball widens each
 * near occluder's cone by asin(ball / distance), and the cells it closes cost
 * variance: on the floor of a 1 m well at 64 x 64 points and 1024 samples,
 * RMS sigma 0.00179 with each point's own classification against 0.00296 with
 * the ball (tests/c/test_well.c); on the dwelling at 5 cm texels (uniform
 * sky, preview) the ball is worth its variance (0.60x the time without it).  Own
 * classifications cost W_own - W_ball / m work units more per point, m the
 * points the ball serves (served: in an adaptive tile, the point and the plan's
 * ball_points, 10-70 on the district at 8 spacings; else PV_CLASSIFY_REUSE,
 * as measured before tiles); they save (1 - 1/g) of the samples a point draws
 * (sampled: there, a reference's run over 1 + pair_factor; a fixed count:
 * in error; a run sized by its error: in samples, as the chunk's next points
 * are sized by their neighbour's run, without a pilot), g the variance ratio,
 * taken as the ratio of sampled cells: the variance grows at least as fast as
 * the sampled share, the ball's extra cells being mostly all open or all
 * blocked (the measured ratio was 1.8 at preview, where the cells' was 2.0,
 * and 2.75 at 1024 samples, where it was 1.35).  The own classification is
 * made, as a measurement only, where it could pay at all if it costs
 * PV_OWN_WORK_SHARE of the ball's (0.71 on the dwelling, 0.99 on the well). */
static void choose_reuse(const pv_estimator *e, pv_worker_state *s, const double relative[3], const double t[3],
                         const double b[3], const double n[3], const pv_origins *origins, uint64_t sampled,
                         uint64_t rays, double served)
{
    enum { R = PV_OPEN_RINGS };
    const double ball_work = (double)s->ball_work;
    s->reuse_choice = PV_REUSE_BALL;
    if (!((PV_OWN_WORK_SHARE - 1.0 / served) * ball_work < PV_RAY_WORK * (double)sampled)) return;
    uint64_t closed[R], blocked[R], work = PV_CLASSIFY_WORK_PER_RAY * rays;
    pv_occluder_bounds_closed(e->bounds, e->grid, relative, t, b, n, origins->reach, s->open_clearance, closed,
                              blocked, rays >= PV_QUAD_MIN_RAYS, &work);
    if (!s->horizon_valid) {
        classify_horizon(e, s, t, b, n);
        s->horizon_valid = 1;
    }
    const uint32_t own_cells = sampled_cells(e, s, closed, blocked);
    const double ratio = (double)sampled_cells(e, s, s->closed, s->blocked) / (own_cells > 0 ? own_cells : 1);
    const double fewer = ratio > 1 ? (double)sampled * (1 - 1 / ratio) : 0;
    if ((double)work - ball_work / served < PV_RAY_WORK * fewer) {
        s->reuse_choice = PV_REUSE_OWN;
        s->open_valid = 0; /* the next point classifies its own */
    }
}

static double open_accessibility(const pv_estimator *e, const double n[3])
{
    return (pv_sky_open_diffuse(e->sky, n) + pv_suns_open(pv_sky_suns(e->sky), n)) * e->inverse_reference;
}

/* The clock hours' running weights at each group's end (pick_sun), from the
 * suns' running sums. */
static void sum_clock_hours(const pv_sun_set *suns, pv_worker_state *s)
{
    for (int h = 0; h < 24 && suns->by_clock_hour; ++h) {
        const uint32_t end = suns->clock_hour_end[h];
        s->sun_hour_cdf[h] = end ? s->sun_cdf[end - 1] : 0;
    }
}

/* The suns' sampling weights for normal n: irradiance times an upper bound of
 * max(0, n.d) over the disc, so that every sun that can light the face has a
 * positive probability; with their running sums (all sampled, until
 * split_suns says otherwise) and each one's light were its disc open.
 * Returns 0 if a buffer cannot grow. */
/* Where pick_sun's searches start (sun_find): for each of count equal steps
 * of the total weight, the first sun whose running weight exceeds it. */
static void build_sun_guide(pv_worker_state *s, uint32_t count)
{
    const double total = s->sun_weight_total;
    for (uint32_t g = 0, j = 0; g < count; ++g) {
        const double level = total * g / count;
        while (j < count - 1 && !(level < s->sun_cdf[j])) j++;
        s->sun_guide[g] = j;
    }
}

static int build_sun_weights(const pv_estimator *e, pv_worker_state *s, const double n[3])
{
    const pv_sun_set *suns = pv_sky_suns(e->sky);
    pv_exact_suns_flush(e, s); /* the points before had the last normal's exact suns */
    s->sun_weight_total = 0;
    s->sun_exact = 0, s->sun_share = 1, s->exact_sun_count = 0;
    s->split_stale = 1, s->sun_spans_valid = 0;
    if (!suns->count) return 1;
    if (s->sun_cdf_capacity < suns->count) {
        int ok = 1;
        PV_GROW(s->sun_cdf, suns->count, ok);
        PV_GROW(s->sun_guide, suns->count, ok);
        PV_GROW(s->sun_weight, suns->count, ok);
        PV_GROW(s->sun_exact_part, suns->count, ok);
        PV_GROW(s->exact_sun_value, suns->count, ok);
        PV_GROW(s->exact_suns, suns->count, ok);
        PV_GROW(s->sun_ring_lo, suns->count, ok);
        PV_GROW(s->sun_ring_hi, suns->count, ok);
        PV_GROW(s->sun_sectors, suns->count, ok);
        if (!ok) return 0;
        s->sun_cdf_capacity = suns->count;
    }
    const double margin = sin(PV_SUN_HALF_ANGLE) + 1e-9;
    const int split = suns->count > PV_CLEAR_SUNS && e->bounds;
    double total = 0;
    for (uint32_t j = 0; j < suns->count; ++j) { /* in the pick's order: by clock hour, if grouped */
        const uint32_t k = suns->by_clock_hour ? suns->by_clock_hour[j] : j;
        const double *d = suns->directions + 3 * k;
        double bound = n[0] * d[0] + n[1] * d[1] + n[2] * d[2] + margin;
        if (d[2] <= -margin) bound = 0; /* wholly below the horizon */
        const double w = suns->irradiance[k] * (bound > 0 ? fmin(bound, 1.0) : 0);
        total += w;
        s->sun_weight[j] = w;
        if (!split) s->sun_cdf[j] = total; /* split: split_suns builds the pick's sums before any pick */
        s->sun_exact_part[j] = split && w > 0 && disc_clear(d, n)
                                   ? suns->irradiance[k] * pv_sun_disc_cosine(d, n) * e->inverse_reference
                                   : 0;
    }
    s->sun_weight_total = total;
    if (!split) sum_clock_hours(suns, s), build_sun_guide(s, suns->count);
    return 1;
}

/* The fine cells each sun's disc can touch, in the point's frame (t, b, n),
 * for the suns that may be exact: the rings of u = sin^2 of its angle from
 * the normal +- the disc's radius, and the sectors of its two edges across
 * (a disc within a few degrees of the normal: every sector).  The radius is
 * widened by far more than rounding, so that no direction of the disc falls
 * in a cell left out (open_towards sorts the disc's rays alike). */
static void build_sun_spans(const pv_estimator *e, pv_worker_state *s, const double t[3], const double b[3],
                            const double n[3])
{
    enum { R = PV_OPEN_RINGS };
    const pv_sun_set *suns = pv_sky_suns(e->sky);
    const double alpha = PV_SUN_HALF_ANGLE + 1e-6, sin_alpha = sin(alpha), cos_alpha = cos(alpha);
    for (uint32_t j = 0; j < suns->count; ++j) {
        if (!(s->sun_exact_part[j] > 0)) continue;
        const uint32_t k = suns->by_clock_hour ? suns->by_clock_hour[j] : j;
        const double *d = suns->directions + 3 * k;
        const double x = d[0] * t[0] + d[1] * t[1] + d[2] * t[2], y = d[0] * b[0] + d[1] * b[1] + d[2] * b[2];
        const double z = d[0] * n[0] + d[1] * n[1] + d[2] * n[2], r = sqrt(x * x + y * y);
        const double low = r * cos_alpha - z * sin_alpha, high = r * cos_alpha + z * sin_alpha; /* sin(theta -+ alpha) */
        const int lo = low > 0 ? (int)(low * low * R) : 0, hi = high < 1 ? (int)(high * high * R) : R - 1;
        s->sun_ring_lo[j] = (uint8_t)(lo < R ? lo : R - 1);
        s->sun_ring_hi[j] = (uint8_t)(hi < R ? hi : R - 1);
        const double across = r > 0 ? sin_alpha / r : 2; /* sin of the disc's half width in azimuth */
        if (across > 0.04) { /* wider than half a sector (2.8 degrees): any sector */
            s->sun_sectors[j] = ~0ull;
            continue;
        }
        const double along = sqrt(1 - across * across);
        const int first = pv_open_grid_sector(e->grid, x * along + y * across, y * along - x * across);
        const int last = pv_open_grid_sector(e->grid, x * along - y * across, y * along + x * across);
        s->sun_sectors[j] = (1ull << first) | (1ull << last); /* the same or neighbours: the disc is narrower */
    }
    s->sun_spans_valid = 1;
}

/* The exact suns' tallies gathered for the points so far (exact_pending, the
 * sum of their weights) as records for the job's cells. */
void pv_exact_suns_flush(const pv_estimator *e, pv_worker_state *s)
{
    if (!(s->exact_pending > 0)) return;
    const size_t need = s->exact_out_count + s->exact_sun_count;
    if (need > s->exact_out_capacity) {
        size_t capacity = need > 2 * s->exact_out_capacity ? need : 2 * s->exact_out_capacity;
        int ok = 1;
        PV_GROW(s->exact_out_cell, capacity, ok);
        PV_GROW(s->exact_out_bin, capacity, ok);
        PV_GROW(s->exact_out_value, capacity, ok);
        if (!ok) {
            s->out_of_memory = 1;
            return;
        }
        s->exact_out_capacity = capacity;
    }
    for (uint32_t m = 0; m < s->exact_sun_count; ++m) {
        const size_t r = s->exact_out_count++;
        s->exact_out_cell[r] = s->exact_pending_cell;
        s->exact_out_bin[r] = e->patch_count + 1 + s->exact_suns[m];
        s->exact_out_value[r] = s->exact_pending * s->exact_sun_value[m];
    }
    s->exact_pending = 0;
}

/* After a classification (and a new normal): the suns whose discs lie wholly
 * in open cells are exact, their light known (sun_exact); the pick samples
 * only the others, by their weights.  A year's suns that the bounds prove
 * open need no ray and add no variance: only the suns the occluders may
 * reach are sampled, as densely as all of them were. */
static void split_suns(const pv_estimator *e, pv_worker_state *s, const double t[3], const double b[3],
                       const double n[3])
{
    const pv_sun_set *suns = pv_sky_suns(e->sky);
    if (suns->count <= PV_CLEAR_SUNS || !e->bounds) return;
    if (s->tally_on) pv_exact_suns_flush(e, s); /* the split the pending points had ends here */
    uint64_t any_closed = 0; /* none: every sun whose disc is clear of the horizon and the face is open */
    for (int i = 0; i < PV_OPEN_RINGS; ++i) any_closed |= s->closed[i];
    if (s->any_open && any_closed && !s->sun_spans_valid) build_sun_spans(e, s, t, b, n);
    double total = 0, all = 0, exact = 0;
    s->exact_sun_count = 0;
    for (uint32_t j = 0; j < suns->count; ++j) {
        double w = s->sun_weight[j];
        all += w;
        if (s->any_open && s->sun_exact_part[j] > 0) {
            uint64_t touched = 0;
            for (int i = s->sun_ring_lo[j]; any_closed && i <= s->sun_ring_hi[j]; ++i)
                touched |= s->closed[i] & s->sun_sectors[j];
            if (!touched) {
                exact += s->sun_exact_part[j], w = 0;
                s->exact_suns[s->exact_sun_count] = suns->by_clock_hour ? suns->by_clock_hour[j] : j;
                s->exact_sun_value[s->exact_sun_count++] = s->sun_exact_part[j];
            }
        }
        total += w;
        s->sun_cdf[j] = total;
    }
    sum_clock_hours(suns, s);
    s->sun_weight_total = total;
    build_sun_guide(s, suns->count);
    s->sun_exact = exact;
    s->sun_share = all > 0 ? total / all : 1;
}

/* cdf_find's end: from the first entry lo whose running weight exceeds x,
 * backed off rounding at the end to the last of positive weight. */
static uint32_t cdf_settle(const double *cdf, uint32_t first, uint32_t lo, double x, double *within, double *weight)
{
    double start = lo ? cdf[lo - 1] : 0, w = cdf[lo] - start;
    while (w <= 0 && lo > first) { /* rounding at the end: the last entry of positive weight */
        lo--;
        start = lo ? cdf[lo - 1] : 0, w = cdf[lo] - start;
    }
    double r = w > 0 ? (x - start) / w : 0;
    *within = r < 0 ? 0 : r >= 1 ? 0x1.fffffffffffffp-1 : r;
    *weight = w;
    return lo;
}

/* The entry of cdf[first .. end) (end > first, running weights) where x
 * falls, backed off rounding at the end to the last of positive weight;
 * returns it with x rescaled to [0, 1) within its weight (*within) and that
 * weight. */
static uint32_t cdf_find(const double *cdf, uint32_t first, uint32_t end, double x, double *within, double *weight)
{
    uint32_t lo = first, hi = end - 1;
    while (lo < hi) { /* the first entry whose running weight exceeds x */
        uint32_t mid = lo + (hi - lo) / 2;
        if (x < cdf[mid]) hi = mid;
        else lo = mid + 1;
    }
    return cdf_settle(cdf, first, lo, x, within, weight);
}

/* cdf_find on the suns' running weights (count of them), the search started
 * from the guide one step below x (rounding), the same entry found: every
 * sun before the guide's has a running weight at or below x.  A year's
 * 4 400 suns took 12 halvings a ray (6 % of the dwelling's annual bake). */
static uint32_t sun_find(const pv_worker_state *s, uint32_t count, uint32_t first, uint32_t end, double x,
                         double *within, double *weight)
{
    const double steps = s->sun_weight_total > 0 ? x / s->sun_weight_total * count : 0;
    const uint32_t g = steps >= 2 ? (steps < count ? (uint32_t)steps - 1 : count - 1) : 0;
    uint32_t lo = s->sun_guide[g];
    if (lo < first) lo = first;
    if (lo > end - 1) lo = end - 1;
    while (lo < end - 1 && !(x < s->sun_cdf[lo])) lo++;
    return cdf_settle(s->sun_cdf, first, lo, x, within, weight);
}

/* Picks a sun for (u, v) in [0, 1)^2 by its weight; returns its index, u
 * and v rescaled to [0, 1) within what they chose (the disc's ring and
 * azimuth draw on them), and total / weight.  Suns grouped by clock hour
 * (weather) take u for the hour (the groups' weights) and v for the day
 * within it, so that stratified (u, v) cover the sun path in both of its
 * dimensions: a texel shaded on winter mornings sees its shadow's edge in
 * a few strata instead of in every day's sunrise.  Other suns take u alone. */
static uint32_t pick_sun(const pv_sun_set *suns, const pv_worker_state *s, double *u, double *v,
                         double *inverse_probability)
{
    if (suns->count == 1) {
        *inverse_probability = 1;
        return 0;
    }
    double within, w;
    if (!suns->by_clock_hour) {
        uint32_t which = sun_find(s, suns->count, 0, suns->count, *u * s->sun_weight_total, u, &w);
        *inverse_probability = s->sun_weight_total / w;
        return which;
    }
    double group; /* the hour, by the groups' running weights; then the day within it */
    const uint32_t h = cdf_find(s->sun_hour_cdf, 0, 24, *u * s->sun_weight_total, u, &group);
    const uint32_t first = h ? suns->clock_hour_end[h - 1] : 0, end = suns->clock_hour_end[h];
    const double group_start = h ? s->sun_hour_cdf[h - 1] : 0;
    uint32_t j = sun_find(s, suns->count, first, end, group_start + *v * group, &within, &w);
    *v = within;
    *inverse_probability = s->sun_weight_total / w;
    return suns->by_clock_hour[j];
}

/* Sun rays in a batch of size hemisphere directions: the setting's count, and
 * one per PV_SUN_SHARE directions in larger batches, so that the sun's own
 * resolution (one ray's share of its light: the rare-event floor of a sun
 * whose disc every ray found clear) keeps up with the hemisphere's as runs
 * grow.  Measured on the dwelling (bench/tails.py): one per 2 gives texel
 * error bars that match the seed-to-seed spread at final; one per 8 left them
 * 1.25x too large and sized runs up to meet them. */
#define PV_SUN_SHARE 2

static uint32_t sun_rays_per_batch(const pv_estimator *e, uint32_t size)
{
    if (!e->sun_samples) return 0;
    return size / PV_SUN_SHARE > e->sun_samples ? size / PV_SUN_SHARE : e->sun_samples;
}

/* A fixed count's sun rays where some suns are exact (split_suns): only the
 * others are sampled, as densely as before: the rule's count times their
 * share of the suns' weight (the rays that fell on the exact suns were not
 * traced, yet added variance).  Adaptive runs choose their own count, at
 * least this one (allocate_sun_rays). */
static uint32_t fixed_sun_rays(const pv_estimator *e, const pv_worker_state *s, uint32_t size)
{
    const uint32_t rule = sun_rays_per_batch(e, size);
    if (!rule || !(s->sun_share < 1)) return rule;
    const double sampled = ceil(rule * s->sun_share);
    return sampled >= 1 ? (uint32_t)sampled : 1;
}

/* Queues one batch: size hemisphere directions plus sun_rays disc rays, each
 * ray carrying its share of the batch's estimate into sums[slot] (and, if it is
 * uncertain, into the uncertain sums of its part).  Adds to unblocked[0]
 * (hemisphere) and [1] (sun) the light of the uncertain rays had none been
 * blocked: the size of what a missed event could change (pv_estimate_point). */
static void queue_batch(const pv_estimator *e, pv_worker_state *s, pv_packet *packet, double *sums, uint32_t slot,
                        uint64_t point_seed, uint32_t batch, uint32_t size, uint32_t sun_rays, const double t[3],
                        const double b[3], const double n[3], const pv_origins *origins, double unblocked[2])
{
    const uint64_t batch_seed = pv_hash3(point_seed, batch, 0x5ca1ab1eull);
    const uint64_t position_seed = pv_hash3(point_seed, batch, 0x9051710aull);
    float origin_buffer[3];
    const double scale = M_PI * e->inverse_reference / size;
    for (uint32_t k = 0; k < size; ++k) {
        double u, v, density = 1.0;
        if (e->sampler == PVACC_SAMPLER_COSINE) {
            uint64_t bits = pv_hash3(batch_seed, k, 0x0ddba11ull);
            u = pv_unit(bits);
            v = pv_unit(pv_mix64(bits));
        } else {
            pv_owen_sobol2(k, batch_seed, &u, &v);
            if (s->use_fine)
                density = warp_fine(s, &u, &v);
            else if (e->sampler == PVACC_SAMPLER_SKY_IMPORTANCE)
                density = warp_by_table(s, &u, &v);
        }
        double local[3], d[3];
        pv_cosine_local(u, v, local);
        pv_to_world(local, t, b, n, d);
        int patch = -1;
        double radiance = e->piecewise_uniform ? (d[2] > 0 ? e->upper_radiance : e->lower_radiance)
                          : e->tally       ? pv_sky_radiance_and_patch(e->sky, d, &patch)
                                           : pv_sky_radiance(e->sky, d);
        if (radiance <= 0) { /* nothing to see that way: no ray */
            s->skipped++;
            continue;
        }
        const int open = s->any_open && open_at(s, u, v);
        if (open)
            s->open_samples++;
        else if (d[2] > 0)
            s->sky_rays++;
        else
            s->ground_rays++;
        double ps = 0, pt = 0;
        if (origins->footprint) position_sample(k, size, position_seed, &ps, &pt);
        uint32_t bin = patch >= 0 ? (uint32_t)patch : e->patch_count; /* a patch, or the ground */
        const double weight = scale * radiance / density;
        const int certain = open && smooth_at(s, u, v);
        if (!certain) unblocked[0] += weight;
        packet_add(packet, origin_at(origins, ps, pt, origin_buffer), d, weight, slot,
                   certain ? NO_SLOT : SUM_UNCERTAIN_SKY, 0, bin, open);
        if (packet->count == PV_PACKET) packet_flush(e, s, packet, sums);
    }
    if (!sun_rays) return;
    const pv_sun_set *suns = pv_sky_suns(e->sky);
    if (!(s->sun_weight_total > 0)) { /* no sun can light this face */
        s->skipped += sun_rays;
        return;
    }
    const double cos_max = cos(PV_SUN_HALF_ANGLE), sun_scale = e->inverse_reference / sun_rays;
    const uint64_t sun_seed = pv_hash3(point_seed, batch, 0x5011ull);
    const uint64_t sun_position_seed = pv_hash3(point_seed, batch, 0x5011a7ull);
    double st[3] = {0}, sb[3] = {0};
    uint32_t basis_of = UINT32_MAX; /* the sun whose basis st, sb (and clear) hold: one sun needs them once */
    int clear = 0;
    for (uint32_t k = 0; k < sun_rays; ++k) {
        double u, v, inverse_probability;
        pv_owen_sobol2(k, sun_seed, &u, &v);
        /* (u, v) pick the sun and, rescaled, the ring and azimuth within its disc */
        uint32_t which = pick_sun(suns, s, &u, &v, &inverse_probability);
        const double *sun = suns->directions + 3 * which;
        if (which != basis_of) {
            pv_basis(sun, st, sb);
            clear = disc_clear(sun, n);
            basis_of = which;
        }
        double cos_theta = 1 - u * (1 - cos_max), sin_theta = sqrt(fmax(0.0, 1 - cos_theta * cos_theta));
        double around_cos, around_sin; /* of the azimuth around the sun */
        pv_turn_cos_sin(v, &around_cos, &around_sin);
        double local[3] = {sin_theta * around_cos, sin_theta * around_sin, cos_theta}, d[3];
        pv_to_world(local, st, sb, sun, d);
        double c = n[0] * d[0] + n[1] * d[1] + n[2] * d[2];
        if (c <= 0 || d[2] <= 0) { /* behind the face or below the horizon */
            s->skipped++;
            continue;
        }
        const int open = (which < PV_CLEAR_SUNS && ((s->sun_clear >> which) & 1)) ||
                         (s->any_open && open_towards(e, s, d, t, b));
        if (open)
            s->open_samples++;
        else
            s->sun_rays++;
        double ps = 0, pt = 0;
        if (origins->footprint) position_sample(k, sun_rays, sun_position_seed, &ps, &pt);
        const double weight = sun_scale * suns->irradiance[which] * inverse_probability * c;
        const int certain = open && clear;
        if (!certain) unblocked[1] += weight;
        packet_add(packet, origin_at(origins, ps, pt, origin_buffer), d, weight, slot,
                   certain ? NO_SLOT : SUM_UNCERTAIN_SUN, 1,
                   e->patch_count + 1 + which, open);
        if (packet->count == PV_PACKET) packet_flush(e, s, packet, sums);
    }
}



/* What one ray going the other way could change, for the hemisphere and the
 * sun rays apart (each resolves its own light in its own rays): the seen
 * light (a missed occluder) and the blocked light (a missed opening: all the
 * samples of a well floor's point can hit the walls while the cells along the
 * rim still see some sky).  Only uncertain rays count (SUM_UNCERTAIN_SKY):
 * where the bounds prove a direction open and the sky is smooth around it,
 * no occluder and no step of the sky can have been missed.  rays_per_direction: sun
 * rays per hemisphere direction.  Returns the squares summed over both parts,
 * for N hemisphere directions in all: seen2 / N^2 and blocked2 / N^2 are the
 * variances of one pseudo-event of each kind.  Both size the run; both bound
 * its error bar. */
/* One part's (0 hemisphere, 1 sun) seen and blocked uncertain light per batch. */
static void part_events(const batch_stats *stats, int part, double *seen, double *blocked)
{
    *seen = fabs(stats->seen[part]);
    *blocked = fmax(0.0, stats->unblocked[part] - *seen);
}

static void rare_events(const batch_stats *stats, double rays_per_direction, double *seen2, double *blocked2)
{
    double seen_sky, blocked_sky, seen_sun, blocked_sun;
    part_events(stats, 0, &seen_sky, &blocked_sky);
    part_events(stats, 1, &seen_sun, &blocked_sun);
    double per_sun = rays_per_direction > 0 ? 1 / rays_per_direction : 0;
    *seen2 = seen_sky * seen_sky + seen_sun * seen_sun * per_sun * per_sun;
    *blocked2 = blocked_sky * blocked_sky + blocked_sun * blocked_sun * per_sun * per_sun;
}

/* The fewest hemisphere directions N with v/N + x^2/N^2 <= t2: v the
 * per-direction variance seen by the pilot, x/N one rare event's size at
 * rays_per_direction sun rays per direction (rare_events), x^2 scaled by
 * floor_scale (a paired tile's reference: the share of its members' rare
 * events that their own rays must resolve). */
static double samples_needed(const batch_stats *stats, double v, double t2, double rays_per_direction,
                             double floor_scale)
{
    double seen2, blocked2;
    rare_events(stats, rays_per_direction, &seen2, &blocked2);
    double x2 = floor_scale * fmax(seen2, blocked2);
    return (v + sqrt(v * v + 4 * t2 * x2)) / (2 * t2);
}

/* Runs batches first .. first + count - 1 of size directions and sun_rays sun
 * rays each into fresh statistics (the batch index keys the random numbers). */
static int run_batches(const pv_estimator *e, pv_worker_state *s, pv_packet *packet, uint64_t point_seed,
                       uint32_t first, uint32_t count, uint32_t size, uint32_t sun_rays, const double t[3],
                       const double b[3], const double n[3], const pv_origins *origins, const atomic_int *cancel,
                       batch_stats *out, double *batch_values)
{
    memset(out, 0, sizeof *out);
    out->size = size;
    out->sun_rays = sun_rays;
    const uint64_t hemisphere_before = s->sky_rays + s->ground_rays, sun_before = s->sun_rays;
    for (uint32_t group = 0; group < count; group += PV_GROUP) {
        if (atomic_load_explicit(cancel, memory_order_relaxed)) return 0;
        uint32_t in_group = count - group < PV_GROUP ? count - group : PV_GROUP;
        s->tally_batch_base = first + group; /* the batch of a record: this plus its slot */
        double sums[SUM_SLOTS] = {0};
        double unblocked[2] = {0, 0};
        for (uint32_t k = 0; k < in_group; ++k)
            queue_batch(e, s, packet, sums, k, point_seed, first + group + k, size, sun_rays, t, b, n, origins,
                        unblocked);
        packet_flush(e, s, packet, sums);
        for (int part = 0; part < 2; ++part)
            out->unblocked[part] += (unblocked[part] - in_group * out->unblocked[part]) / (out->count + in_group);
        for (uint32_t k = 0; k < in_group; ++k) {
            double x = sums[SUM_ALL + k];
            if (batch_values) batch_values[group + k] = x;
            out->count++;
            double delta = x - out->mean;
            out->mean += delta / out->count;
            out->m2 += delta * (x - out->mean);
            for (int part = 0; part < 2; ++part) {
                double uncertain = sums[(part ? SUM_UNCERTAIN_SUN : SUM_UNCERTAIN_SKY) + k];
                out->seen[part] += (uncertain - out->seen[part]) / out->count;
                double y = part ? sums[SUM_SUN + k] : x - sums[SUM_SUN + k];
                double d = y - out->part_mean[part];
                out->part_mean[part] += d / out->count;
                out->part_m2[part] += d * (y - out->part_mean[part]);
            }
        }
    }
    out->traced[0] = s->sky_rays + s->ground_rays - hemisphere_before;
    out->traced[1] = s->sun_rays - sun_before;
    return 1;
}

/* Room for a tile's batch values at count batches. */
static int tile_reserve(pv_worker_state *s, uint32_t count)
{
    if (count <= s->tile_capacity) return 1;
    int ok = 1;
    PV_GROW(s->tile_shift, count, ok);
    PV_GROW(s->tile_values, (size_t)count * PV_TILE_MEMBERS, ok);
    if (!ok) return 0;
    s->tile_capacity = count;
    return 1;
}

/* The mean and the sum of squared deviations of n batch values (Welford, in
 * their order: the same sums as run_batches keeps while they come). */
static void batch_spread(const double *x, uint32_t n, double *mean, double *m2)
{
    *mean = *m2 = 0;
    for (uint32_t k = 0; k < n; ++k) {
        double d = x[k] - *mean;
        *mean += d / (k + 1);
        *m2 += d * (x[k] - *mean);
    }
}

/* The covariance part of the variance of the weighted sum of members
 * first .. members - 1 of the tile that are in cell c, when they ran
 * different numbers of the tile's batches: per pair, the means over k_i and
 * k_j batches share the first K = min(k_i, k_j), so that their covariance is
 * K c_ij / (k_i k_j), c_ij the covariance of one batch's values estimated
 * over those K. */
static double uneven_covariance(const pv_worker_state *s, uint32_t first, uint32_t members, uint32_t c)
{
    const uint32_t stride = s->tile_batches;
    double excess = 0;
    for (uint32_t i = first; i < members; ++i) {
        if (s->tile_cell[i] != c) continue;
        for (uint32_t j = i + 1; j < members; ++j) {
            const uint32_t ki = s->tile_count[i], kj = s->tile_count[j], shared = ki < kj ? ki : kj;
            if (s->tile_cell[j] != c || shared < 2) continue;
            const double *xi = s->tile_values + (size_t)i * stride, *xj = s->tile_values + (size_t)j * stride;
            double mi = 0, mj = 0, sum = 0;
            for (uint32_t k = 0; k < shared; ++k) mi += xi[k], mj += xj[k];
            mi /= shared, mj /= shared;
            for (uint32_t k = 0; k < shared; ++k) sum += (xi[k] - mi) * (xj[k] - mj);
            excess += 2 * s->tile_weight[i] * s->tile_weight[j] * sum / (shared - 1) * shared / ((double)ki * kj);
        }
    }
    return excess;
}

void pv_tile_finish(pv_worker_state *s)
{
    if (!s->tile_valid) return;
    s->tile_valid = 0;
    s->tile_last_valid = 0;
    const uint32_t members = s->tile_members, count = s->tile_batches;
    if (members < 2 || count < 2) return;
    int uneven = 0;
    for (uint32_t i = 0; i < members; ++i) uneven |= s->tile_count[i] != count;
    int done[PV_TILE_MEMBERS] = {0};
    for (uint32_t a = 0; a < members; ++a) {
        if (done[a]) continue;
        /* the members of a's cell: the spread of their weighted sum over the
         * batches, less that of each alone (Welford, in a fixed order) */
        double own = 0, mean = 0, m2 = 0;
        uint32_t in_cell = 0;
        for (uint32_t i = a; i < members; ++i) {
            if (s->tile_cell[i] != s->tile_cell[a]) continue;
            done[i] = 1, in_cell++;
            double mi, m2i;
            batch_spread(s->tile_values + (size_t)i * count, count, &mi, &m2i);
            own += s->tile_weight[i] * s->tile_weight[i] * m2i;
        }
        if (in_cell < 2) continue;
        if (uneven) {
            s->excess_index[s->excess_count] = s->tile_index[a];
            s->excess_value[s->excess_count++] = uneven_covariance(s, a, members, s->tile_cell[a]);
            continue;
        }
        for (uint32_t k = 0; k < count; ++k) {
            double sum = 0;
            for (uint32_t i = a; i < members; ++i)
                if (s->tile_cell[i] == s->tile_cell[a])
                    sum += s->tile_weight[i] * s->tile_values[(size_t)i * count + k];
            double d = sum - mean;
            mean += d / (k + 1);
            m2 += d * (sum - mean);
        }
        s->excess_index[s->excess_count] = s->tile_index[a];
        s->excess_value[s->excess_count++] = (m2 - own) / ((double)count * (count - 1));
    }
}

/* The range a measured pair_rho may size the next reference's run
 * in: one member's noise or luck must not starve nor flood the next tile. */
#define PV_PAIR_RHO_MIN (1.0 / 32)
#define PV_PAIR_RHO_MAX 2.0

/* How much a tile's members and reference weigh in sizing the next
 * reference, against the tile before: halved tile by tile. */
#define PV_PAIR_DECAY 0.5
/* The ratio of a member's paired variance to its reference's own assumed
 * where no tile of the chunk has measured it yet: 1, a run as without
 * pairing (0.5 saved 2 % of the rays on the district's roofs at final and
 * left 7 % of the texels above 1.5 x their target instead of 3 %). */
#define PV_PAIR_RHO_PRIOR 1.0

/* The ratio of paired to own variance that sizes the next tile's reference:
 * as the chunk's tiles so far measured it, the later ones weighing more. */
static double pair_rho(const pv_worker_state *s)
{
    return s->pair_own_sum > 0 ? s->pair_paired_sum / s->pair_own_sum : PV_PAIR_RHO_PRIOR;
}

/* Whether the point of plan joins the current paired tile (rather than
 * starting one as its reference). */
static int joins_tile(const pv_worker_state *s, const pv_point_plan *plan, const double n[3])
{
    return !plan->tile_start && s->tile_valid && s->tile_members < PV_TILE_MEMBERS &&
           !memcmp(n, s->tile_normal, sizeof s->tile_normal);
}

/* A tile reference's tallies (its records [t0, t1) from its first run of
 * batches first .., [t1, t2) from its extra run of batches first + count ..,
 * w the extra samples' share): its own estimate weighs the runs (1 - w) and
 * w, so do its records; the shift its members add, w (extra - first) per
 * batch, becomes one (bin, value) pair per bin reached, and is kept record by
 * record with its batch for members that run only the first batches
 * (member_tallies).  Returns 0 if a buffer cannot grow. */
static int tile_tallies(const pv_estimator *e, pv_worker_state *s, size_t t0, size_t t1, size_t t2, double w,
                        uint32_t first, uint32_t count)
{
    const size_t bins = (size_t)e->patch_count + 1 + pv_sky_suns(e->sky)->count;
    if (s->tally_scratch_bins < bins) {
        free(s->tally_scratch);
        s->tally_scratch = calloc(bins, sizeof(double));
        s->tally_scratch_bins = s->tally_scratch ? bins : 0;
        if (!s->tally_scratch) return 0;
    }
    if (s->tile_tally_capacity < t2 - t0) { /* at most one pair per record */
        int ok = 1;
        PV_GROW(s->tile_tally_bin, t2 - t0, ok);
        PV_GROW(s->tile_tally_value, t2 - t0, ok);
        PV_GROW(s->tile_record_bin, t2 - t0, ok);
        PV_GROW(s->tile_record_batch, t2 - t0, ok);
        PV_GROW(s->tile_record_value, t2 - t0, ok);
        if (!ok) return 0;
        s->tile_tally_capacity = t2 - t0;
    }
    s->tile_tally_count = s->tile_record_count = 0;
    for (size_t k = t0; k < t2; ++k) {
        const uint32_t bin = s->tally_bin[k];
        const double value = s->tally_value[k], part = k < t1 ? -w * value : w * value;
        if (part != 0) {
            const size_t r = s->tile_record_count++;
            s->tile_record_bin[r] = bin, s->tile_record_value[r] = part;
            s->tile_record_batch[r] = s->tally_batch[k] - first - (k < t1 ? 0 : count);
        }
        if (s->tally_scratch[bin] == 0 && part != 0) s->tile_tally_bin[s->tile_tally_count++] = bin;
        s->tally_scratch[bin] += part;
        s->tally_value[k] = k < t1 ? (1 - w) * value : w * value;
    }
    size_t kept = 0; /* in the order first reached; a bin whose parts cancelled to 0 exactly is dropped */
    for (size_t j = 0; j < s->tile_tally_count; ++j) {
        const uint32_t bin = s->tile_tally_bin[j];
        if (s->tally_scratch[bin] != 0) {
            s->tile_tally_bin[kept] = bin, s->tile_tally_value[kept++] = s->tally_scratch[bin];
            s->tally_scratch[bin] = 0;
        }
    }
    s->tile_tally_count = kept;
    return 1;
}

/* A member's share of the tile's shift in its tally: the whole shift's
 * pairs, or for a member that ran only the first `count` batches, the
 * records of those batches gathered per bin. */
static void member_tallies(pv_worker_state *s, uint32_t count)
{
    if (count >= s->tile_batches) {
        for (size_t j = 0; j < s->tile_tally_count; ++j) tally_push(s, s->tile_tally_bin[j], s->tile_tally_value[j], 0);
        return;
    }
    const size_t start = s->tally_count;
    for (size_t r = 0; r < s->tile_record_count; ++r) {
        if (s->tile_record_batch[r] >= count) continue;
        const uint32_t bin = s->tile_record_bin[r];
        if (s->tally_scratch[bin] == 0) tally_push(s, bin, 0, 0); /* the bin's pair, summed below */
        s->tally_scratch[bin] += s->tile_record_value[r];
    }
    for (size_t j = start; j < s->tally_count; ++j) {
        s->tally_value[j] = s->tally_scratch[s->tally_bin[j]];
        s->tally_scratch[s->tally_bin[j]] = 0;
    }
}

/* A point of a paired tile (pv_tile_finish, estimator.h): batches first ..
 * first + count - 1 of size directions and sun sun rays (a member: the
 * tile's first count batches); the first point of
 * a tile (or one that cannot join it) starts a new one as its reference,
 * with pair_factor x size more per batch (extra_sun sun rays) under the next
 * count batch indices.  stats: the point's batches as run_batches gives them,
 * mean and spread from its paired batch values; own (may be NULL): the
 * point's statistics over its own samples alone (a reference's first size
 * per batch; a member's before the shift). */
static int run_paired(const pv_estimator *e, pv_worker_state *s, pv_packet *packet, const pv_point_plan *plan,
                      uint64_t point_seed, uint32_t first, uint32_t count, uint32_t size, uint32_t sun,
                      uint32_t extra_sun, const double t[3], const double b[3], const double n[3],
                      const pv_origins *origins, const atomic_int *cancel, batch_stats *stats, batch_stats *own,
                      uint64_t *traced)
{
    if (!tile_reserve(s, count)) {
        s->out_of_memory = 1;
        return 0;
    }
    const int member = joins_tile(s, plan, n) && count <= s->tile_batches && s->tile_size == size &&
                       s->tile_first == first && s->tile_sun == sun;
    double *values;
    if (member) {
        values = s->tile_values + (size_t)s->tile_members * s->tile_batches;
        if (!run_batches(e, s, packet, s->tile_seed, first, count, size, sun, t, b, n, origins, cancel, stats,
                         values))
            return 0;
        if (own) *own = *stats;
        for (uint32_t k = 0; k < count; ++k) values[k] += s->tile_shift[k];
        *traced = (uint64_t)count * size;
    } else {
        pv_tile_finish(s);
        values = s->tile_values;
        const uint32_t extra_size = e->pair_factor * size;
        batch_stats extra;
        const size_t t0 = s->tally_count;
        if (!run_batches(e, s, packet, point_seed, first, count, size, sun, t, b, n, origins, cancel, stats,
                         values))
            return 0;
        const size_t t1 = s->tally_count;
        if (!run_batches(e, s, packet, point_seed, first + count, count, extra_size, extra_sun, t, b, n, origins,
                         cancel, &extra, s->tile_shift))
            return 0;
        if (own) *own = *stats;
        s->tile_reference_variance = count > 1 ? stats->m2 / (count - 1) * size : 0;
        /* its batch values over all its samples; the shift the others add */
        const double w = (double)extra_size / (size + extra_size);
        if (s->tally_on && !tile_tallies(e, s, t0, t1, s->tally_count, w, first, count)) {
            s->out_of_memory = 1;
            return 0;
        }
        for (uint32_t k = 0; k < count; ++k) {
            double all = values[k] + w * (s->tile_shift[k] - values[k]);
            s->tile_shift[k] = all - values[k];
            values[k] = all;
        }
        for (int part = 0; part < 2; ++part) {
            stats->seen[part] += w * (extra.seen[part] - stats->seen[part]);
            stats->unblocked[part] += w * (extra.unblocked[part] - stats->unblocked[part]);
        }
        stats->size = size + extra_size;
        stats->sun_rays = sun + extra_sun;
        *traced = (uint64_t)count * (size + extra_size);
        s->tile_valid = 1;
        s->tile_seed = point_seed;
        s->tile_batches = count, s->tile_size = size, s->tile_members = 0;
        s->tile_first = first, s->tile_sun = sun;
        s->tile_share = s->share, s->tile_sun_clear = s->sun_clear, s->tile_sun_share = s->sun_share;
        s->pair_paired_sum *= PV_PAIR_DECAY, s->pair_own_sum *= PV_PAIR_DECAY;
        memcpy(s->tile_normal, n, sizeof s->tile_normal);
    }
    batch_spread(values, count, &stats->mean, &stats->m2);
    if (member && count > 1 && s->tile_reference_variance > 0) { /* how well pairing did: it sizes the next tile */
        s->pair_paired_sum += stats->m2 / (count - 1) * size;
        s->pair_own_sum += s->tile_reference_variance;
    }
    const uint32_t m = s->tile_members++;
    s->tile_weight[m] = plan->weight, s->tile_cell[m] = plan->cell, s->tile_index[m] = plan->index;
    s->tile_count[m] = count;
    return 1;
}

/* A point's error bar from its batches (stats), member_own a tile member's
 * own batches before the shift (NULL for any other point). */
typedef struct pv_error_bar {
    double batch_variance, rare_add, rare_floor, n_samples, stderr_acc;
} pv_error_bar;

static pv_error_bar error_bar(const pv_estimator *e, const batch_stats *stats, const batch_stats *member_own)
{
    pv_error_bar out;
    const uint32_t batches = stats->count;
    out.batch_variance = batches > 1 ? stats->m2 / (batches - 1) / batches : 0;
    const double spread = batches > 1 ? sqrt(out.batch_variance) : e->sample_bound / 2 / sqrt((double)stats->size);
    /* The spread of N samples under-reports rare events: when a few rays
     * decide the estimate (a thin sliver of horizon, a small occluder), the
     * count of such rays is Poisson with a small mean and its plain variance
     * collapses exactly when the estimate is off.  As in the Agresti-Coull
     * interval, add two pseudo-events of the seen light's size, (seen/N)^2
     * each, negligible once many rays carry the variance (a missed occluder).
     * When nearly every sample was blocked, the seen light is no measure: the
     * error bar is then at least two pseudo-events of the blocked light's
     * size (a missed opening). */
    out.n_samples = (double)batches * stats->size;
    double seen2, blocked2;
    rare_events(stats, (double)stats->sun_rays / stats->size, &seen2, &blocked2);
    if (member_own && member_own->m2 > 0) {
        /* A rare event this member's rays share with its reference's is
         * resolved by all the reference's samples (the shift); only the part
         * of its variance that pairing leaves is its own rays' to resolve. */
        const double unshared = fmin(1.0, stats->m2 / member_own->m2);
        seen2 *= unshared, blocked2 *= unshared;
    }
    out.rare_add = 2 * seen2 / (out.n_samples * out.n_samples);
    out.rare_floor = sqrt(2 * blocked2) / out.n_samples;
    out.stderr_acc = pv_stderr_from_parts(spread * spread, out.rare_add, out.rare_floor);
    return out;
}

/* Sun rays per batch of size directions for the run after the pilot: the
 * cheapest split between the hemisphere and the sun that meets the target.
 * With per-direction variance v_h and per-sun-ray variance v_s seen by the
 * pilot, r sun rays per direction need N = samples_needed(v_h + v_s / r, r)
 * directions (the rare-event floors included: few sun rays resolve the sun
 * coarsely) at the cost N (c_h + r c_s), each part's cost the share of its
 * samples that the pilot had to trace plus what an untraced sample costs.
 * Tried: 1 per batch up to 4x the fixed rule's count (sun_rays_per_batch);
 * where none meets the target within max_samples, the one that needs fewest. */
#define PV_UNTRACED_COST 0.05
#define PV_PILOT_SUN_RAYS 2

static uint32_t allocate_sun_rays(const pv_estimator *e, const pv_worker_state *s, const batch_stats *pilot,
                                  uint32_t size, double v_h, double v_s, double t2, double room, double floor_scale)
{
    const uint32_t rule = sun_rays_per_batch(e, size); /* the caller's pilot saw a sun: rule >= 1 */
    const double c_h = (double)pilot->traced[0] / ((double)pilot->count * pilot->size) + PV_UNTRACED_COST;
    const double c_s = (double)pilot->traced[1] / ((double)pilot->count * pilot->sun_rays) + PV_UNTRACED_COST;
    double seen, blocked;
    part_events(pilot, 1, &seen, &blocked);
    const double sun_floor = sqrt(floor_scale) * fmax(seen, blocked);
    /* In order of preference: the cheapest split that meets the target with
     * the floor in check; else, within max_samples, the one that leans least
     * on the floor (the most sun rays in all); else the one that needs the
     * fewest directions.  (Preferring the last to the second once sent runs
     * next to a sun the bounds cannot prove clear to max_samples with one sun
     * ray per batch: tests/c/test_job.c.) */
    /* A weather sky's thousands of suns are not tested one by one: a pilot
     * whose few sun rays all fell on open sky saw no sun variance, yet the
     * year's low suns may pass behind a chimney.  Its run keeps at least the
     * fixed rule's sun rays (those in open sky cost no trace), so that it
     * meets the shaded hours it could not know of: with 1 per batch a
     * dwelling's roof missed them in 0.05 % of its texels at final, by up to
     * 8 sigma (docs/tails_weather.md).  Where some suns are exact, the rule
     * counts only the rays that fall on the others (fixed_sun_rays): the
     * same density on the suns the occluders may reach (at draft 0.72x the
     * time of the whole rule on them, at final the same). */
    const uint32_t least = pv_sky_suns(e->sky)->count > PV_CLEAR_SUNS ? fixed_sun_rays(e, s, size) : 1;
    uint32_t best = 0, closest = 0, nearest = rule;
    double best_cost = INFINITY, most_unseen = 0, fewest = INFINITY;
    for (uint32_t k = least; k <= 4 * rule; k += k < 4 ? 1 : k / 4) { /* 1 2 3 4 5 6 7 8 10 12 14 16 20 ... */
        double r = (double)k / size;
        double directions = samples_needed(pilot, v_h + v_s / r, t2, r, floor_scale);
        if (directions > room) { /* out of reach within max_samples */
            if (directions < fewest) fewest = directions, nearest = k;
            continue;
        }
        /* The floor bounds what few rays could miss; it is not the spread.
         * Kept under half the target's variance, so that the error bar stays
         * what the samples show (tests/python/test_calibration.py: a split
         * that leans on the floor reports sigmas 1.3x the spread). */
        double unseen = directions * r;
        if (2 * sun_floor * sun_floor > t2 / 2 * unseen * unseen) {
            if (unseen > most_unseen) most_unseen = unseen, closest = k;
            continue;
        }
        double cost = directions * (c_h + r * c_s);
        if (cost < best_cost) best_cost = cost, best = k;
    }
    return best ? best : closest ? closest : nearest;
}

/* How much more variance per direction a run of batches of size directions
 * has than the neighbour's run of batches of sized ones that sizes it: a
 * stratified batch's variance falls with its size, as size^-0.5 at a sharp
 * edge of visibility (a batch mean's error as size^-0.75) and more slowly
 * elsewhere (docs/accuracy.md: error slopes -0.64 to -0.85), so the growth
 * sqrt(sized / size) errs on the side of more samples.  A pilot's batches are
 * never larger than the run's: 1. */
static double variance_growth(int by_neighbour, uint32_t sized, uint32_t size)
{
    return by_neighbour && size < sized ? sqrt((double)sized / size) : 1.0;
}

int pv_estimate_point(const pv_estimator *e, pv_worker_state *s, const pv_point_plan *plan,
                      const double position[3], const double normal[3], double size, const pv_footprint *footprint,
                      const atomic_int *cancel, pv_point_estimate *out)
{
    double length = sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]);
    double n[3] = {normal[0] / length, normal[1] / length, normal[2] / length}, t[3], b[3];
    pv_basis(n, t, b);

    if (!s->have_cache || memcmp(n, s->cached_normal, sizeof n) != 0) {
        s->cached_open = open_accessibility(e, n);
        if (e->sampler == PVACC_SAMPLER_SKY_IMPORTANCE) build_table(e, s, t, b, n);
        s->horizon_valid = 0; /* classify_horizon, when a classification needs it */
        s->open_valid = 0; /* a classification holds for one normal */
        s->reuse_choice = PV_REUSE_UNDECIDED; /* and so does the choice to share it */
        s->neighbour_valid = 0; /* and a neighbour's run sizes only runs of its orientation */
        if (!build_sun_weights(e, s, n)) {
            s->out_of_memory = 1;
            return 0;
        }
        memcpy(s->cached_normal, n, sizeof n);
        s->have_cache = 1;
    }

    double relative[3];
    for (int k = 0; k < 3; ++k) relative[k] = position[k] - e->center[k];
    pv_origins origins;
    origins_init(&origins, relative, n, size > 0 ? size : e->half_extent, footprint);
    const uint64_t rays = rays_at_stake(e, plan);
    s->ball_work = 0;
    classify_point(e, s, relative, t, b, n, &origins, plan->next_shares_normal, pv_ball_reach(e, plan), rays);
    pv_packet packet;
    packet_reset(&packet, origins.fixed);

    const uint64_t point_seed = pv_hash3(e->seed ^ pv_mix64(plan->stream), plan->index, 0x9e3779b9ull);
    const double target_stderr = plan->target_stderr;
    const int adaptive = pv_plan_adaptive(e, plan);
    uint32_t first_size = e->batch_size, first_count = adaptive ? e->min_batches : e->max_batches;
    if (plan->fixed_samples) {
        /* an extreme's fresh estimate: 16 or more batches, as large as
         * stratification rewards (its error bar is its own, never pooled:
         * 15 degrees of freedom whatever the main pass's batches) */
        first_size = e->batch_size;
        while (first_size * 2 <= e->batch_cap && first_size * 2ull * PV_MIN_BATCHES <= plan->fixed_samples)
            first_size *= 2;
        first_count = (uint32_t)((plan->fixed_samples + first_size - 1) / first_size);
    }
    s->tally_on = e->tally && plan->stream == 0;
    s->tally_count = 0;
    if (s->split_stale || s->split_serial != s->classification_serial) {
        split_suns(e, s, t, b, n);
        s->split_stale = 0;
        s->split_serial = s->classification_serial;
    }
    if (s->tally_on && s->exact_sun_count) { /* the exact suns' tallies, gathered per cell and split */
        if (s->exact_pending > 0 && s->exact_pending_cell != plan->cell) pv_exact_suns_flush(e, s);
        s->exact_pending_cell = plan->cell;
        s->exact_pending += plan->weight;
    }
    if (s->use_fine && !(s->share > 0)) { /* every cell is known: no sample, no error */
        out->acc = s->exact_value + s->sun_exact;
        out->acc_stderr = 0;
        out->samples = 0;
        out->batch_variance = out->rare_add = out->rare_floor = 0;
        out->batches = out->batch_samples = 0;
        out->sizer = UINT64_MAX;
        out->tally_scale = 1;
        out->open = s->cached_open;
        return 1;
    }
    if (adaptive && s->use_fine) {
        /* The pilot samples only the unknown cells, as densely as it would
         * sample the whole hemisphere: its share of the pilot. */
        double pilot = fmax(e->batches, ceil((double)first_count * first_size * s->share));
        first_size = pv_batch_size((uint32_t)pilot, e->batches, e->batch_cap);
        first_count = (uint32_t)ceil(pilot / first_size);
    }
    batch_stats stats;
    /* A point next to the last one, of the same orientation and open sky (suns included),
     * is sized by that point's whole run instead of a pilot of its own: the
     * size then owes nothing to this point's samples (so the estimate from
     * them is unbiased and its error bar honest), it rests on many more
     * samples than a pilot, and the pilot's rays are saved. */
    double gap2 = 0;
    for (int k = 0; k < 3; ++k) gap2 += (relative[k] - s->neighbour_position[k]) * (relative[k] - s->neighbour_position[k]);
    /* (points that each have their own classification sample slightly
     * different shares: the neighbour's variance is rescaled to this share) */
    const double share_ratio = s->neighbour_share > 0 ? s->share / s->neighbour_share : 0;
    int by_neighbour = adaptive && plan->stream == 0 && s->neighbour_valid &&
                       fabs(share_ratio - 1) <= PV_NEIGHBOUR_SHARE_TOLERANCE &&
                       s->neighbour_sun_clear == s->sun_clear &&
                       fabs(s->sun_share - s->neighbour_sun_share) <= PV_NEIGHBOUR_SHARE_TOLERANCE * s->neighbour_sun_share &&
                       gap2 <= e->neighbourhood * e->neighbourhood;
    uint64_t traced = 0, pilot_traced = 0; /* samples drawn, pilot included; the pilot's */
    int paired = pv_plan_paired(e, plan);
    /* An adaptive tile's member takes its reference's run (no pilot of its
     * own) if it samples alike: the same suns proven clear, the same share
     * of the hemisphere within 10 % (a table of its own maps the shared
     * random numbers elsewhere, and the run sized for the tile would leave
     * it far above its target).  Else it runs on its own, as without tiles. */
    int tile_member = paired && adaptive && joins_tile(s, plan, n) && s->sun_clear == s->tile_sun_clear &&
                      fabs(s->share / s->tile_share - 1) <= PV_NEIGHBOUR_SHARE_TOLERANCE &&
                      fabs(s->sun_share - s->tile_sun_share) <= PV_NEIGHBOUR_SHARE_TOLERANCE * s->tile_sun_share;
    if (adaptive && !tile_member && plan->tile_start != 1) paired = 0;
    uint64_t sizer = tile_member ? s->tile_index[0] : by_neighbour ? s->neighbour_index : UINT64_MAX;
    batch_stats member_own; /* a member's own batches, before the shift: its rare-event terms */
    if (tile_member) {
        /* The reference sized the tile's run for its members as the tiles
         * before paired; each member after the first runs only as many of
         * its batches as the member before it needed (its paired variance
         * and rare-event floors, at the tile's batch size): a tile's run is
         * one point's guess, and its neighbours along the tile know better.
         * The count owes nothing to this member's own samples, so its
         * estimate stays unbiased.  Measured at final: 0.71x the samples per
         * texel on the calculator, 0.89x on the dwelling (docs/tails.md: 335
         * against 378), 0.79x on the dwelling's annual bake. */
        uint32_t count = s->tile_batches;
        if (s->tile_last_valid) {
            const batch_stats *last = &s->tile_last;
            const double v = last->m2 / (last->count - 1) * last->size;
            const double needed = samples_needed(last, v, target_stderr * target_stderr,
                                                 (double)last->sun_rays / last->size, 1.0);
            const double batches = fmax(e->batches, ceil(needed / s->tile_size));
            if (batches < count) count = (uint32_t)batches, sizer = s->tile_last_index;
        }
        if (!run_paired(e, s, &packet, plan, point_seed, s->tile_first, count, s->tile_size, s->tile_sun, 0, t, b,
                        n, &origins, cancel, &stats, &member_own, &traced))
            return 0;
        if (error_bar(e, &stats, &member_own).stderr_acc > PV_MEMBER_FALLBACK * target_stderr &&
            (double)e->max_samples - (double)traced >= (double)e->batches * e->batch_size) {
            /* The tile's run left this member far above its target (its
             * variance unlike the tile's, or a whole rare-event floor): it
             * leaves the tile, and its paired run only sizes a run of its own
             * random numbers, as a pilot does (the estimate owes nothing to
             * the samples that chose it, so it stays unbiased).  Only with
             * room for that run under max_samples: a member whose shared run
             * took the cap keeps it. */
            s->tile_members--;
            stats = member_own;
            tile_member = paired = 0, by_neighbour = 0, sizer = UINT64_MAX;
        } else {
            s->tile_last = stats, s->tile_last_valid = stats.count > 1, s->tile_last_index = plan->index;
            if (s->tally_on) member_tallies(s, count); /* its tally: its own rays' and its batches' shift */
        }
    } else if (by_neighbour) {
        stats = s->neighbour;
    } else if (paired && !adaptive) {
        /* a member takes its tile's sun rays (its own share's count may differ a little) */
        const uint32_t sun = joins_tile(s, plan, n) ? s->tile_sun : fixed_sun_rays(e, s, first_size);
        if (!run_paired(e, s, &packet, plan, point_seed, 0, first_count, first_size, sun,
                        fixed_sun_rays(e, s, e->pair_factor * first_size), t, b, n, &origins, cancel, &stats, NULL,
                        &traced))
            return 0;
    } else {
        /* An adaptive pilot needs the sun's part only to see its spread and
         * its floors: a few rays per batch (the run after it picks its own count). */
        uint32_t first_sun = adaptive ? sun_rays_per_batch(e, first_size) : fixed_sun_rays(e, s, first_size);
        if (adaptive && first_sun > PV_PILOT_SUN_RAYS) first_sun = PV_PILOT_SUN_RAYS;
        if (!run_batches(e, s, &packet, point_seed, 0, first_count, first_size, first_sun, t, b, n, &origins, cancel,
                         &stats, NULL))
            return 0;
        traced = (uint64_t)stats.count * stats.size;
        if (adaptive) pilot_traced = traced;
    }
    if (adaptive && !tile_member) {
        /* Two-stage adaptive sampling.  Stopping as soon as the running error
         * looks small biases the estimate (points that happen to miss their
         * occluders early stop early, high) and the error bar (it is smallest
         * exactly when it is underestimated).  So the pilot (or the
         * neighbour's run, stats either way) only sizes the run:
         * the fewest samples N with v/N + (mean/N)^2 <= target^2, v the
         * per-sample variance it saw and mean/N the resolution of N
         * samples (all-equal batches do not prove that a small occluder is
         * absent).  The estimate and its error then come from N fresh samples
         * alone, in e->batches (16) or more batches as large as stratification rewards.
         * Under a sun the pilot also splits the rays between the hemisphere
         * and the sun (allocate_sun_rays): the fresh run's variance per
         * direction is then v_h + v_s / r, its parts seen apart. */
        double v = stats.count > 1 ? stats.m2 / (stats.count - 1) * stats.size : 0;
        if (by_neighbour) v *= share_ratio * share_ratio; /* the estimate is share x a mean over the sampled cells */
        double t2 = target_stderr * target_stderr, room = (double)e->max_samples - (double)traced;
        /* A tile's reference sizes the run its members share: for their
         * paired variance, pair_rho x its own as the last tiles' members had
         * it, its rare-event floors scaled alike (a member's are, by what
         * pairing leaves of its variance), and its own samples are
         * (1 + pair_factor) x the run.  But a member whose batches are all
         * equal (open sky) keeps its floors whole, as nothing says which of
         * its possible events its reference shares: a reference that saw no
         * spread sizes for whole floors (scaled, 15 % of the calculator's
         * texels at draft came out above twice the target, on the
         * reference's shortest run; 0.6 % without tiles).  A member still
         * left far above its target runs on its own (PV_MEMBER_FALLBACK).
         * max_samples caps the run (what each member gets), not the
         * reference's own: capping those would leave a member at a cap over
         * 1 + pair_factor of an unpaired point's samples. */
        const double pair_scale =
            paired ? fmin(PV_PAIR_RHO_MAX, fmax(fmax(PV_PAIR_RHO_MIN, plan->pair_rho_floor), pair_rho(s))) : 1.0;
        const double floor_scale = stats.m2 > 0 ? pair_scale : fmax(pair_scale, 1.0);
        const int sun = e->sun_samples && stats.sun_rays && stats.count > 1;
        const double v_h = sun ? stats.part_m2[0] / (stats.count - 1) * stats.size : 0;
        const double v_s = sun ? stats.part_m2[1] / (stats.count - 1) * stats.sun_rays : 0;
        uint32_t fresh_size = stats.size, sun_rays = stats.sun_rays;
        double needed = 0;
        for (int pass = 0;; ++pass) { /* the split and the batch size depend on each other: settle twice */
            double r = (double)sun_rays / fresh_size;
            double grow = pair_scale * variance_growth(by_neighbour, stats.size, fresh_size);
            needed = fmin(room, samples_needed(&stats, grow * (pass && sun ? v_h + v_s / r : v), t2, r, floor_scale));
            if (pass == 2) break;
            fresh_size = e->batch_size;
            while (fresh_size * 2 <= e->batch_cap && fresh_size * 2.0 * e->batches <= needed) fresh_size *= 2;
            grow = pair_scale * variance_growth(by_neighbour, stats.size, fresh_size);
            sun_rays = sun ? allocate_sun_rays(e, s, &stats, fresh_size, grow * v_h, grow * v_s, t2, room, floor_scale)
                           : sun_rays_per_batch(e, fresh_size);
        }
        /* (room < 0 when the pilot alone took more than max_samples, e.g. a
         * tile reference's under a small cap: no fresh run, the pilot stands) */
        uint32_t fresh = (uint32_t)fmin(fmax(ceil(needed / fresh_size), 0.0), 4e9);
        if (fresh < e->batches) fresh = e->batches;
        if ((double)fresh * fresh_size > room) fresh = room > 0 ? (uint32_t)(room / fresh_size) : 0;
        if (by_neighbour && fresh < 2) fresh = 2; /* the neighbour's batches are not this point's */
        if (fresh >= 2) {
            s->tally_count = 0; /* the pilot only sized the run */
            batch_stats own = stats;
            if (paired) {
                uint64_t run_traced;
                if (!run_paired(e, s, &packet, plan, point_seed, first_count, fresh, fresh_size, sun_rays,
                                e->pair_factor * sun_rays, t, b, n, &origins, cancel, &stats, &own, &run_traced))
                    return 0;
                traced += run_traced;
            } else {
                if (!run_batches(e, s, &packet, point_seed, first_count, fresh, fresh_size, sun_rays, t, b, n,
                                 &origins, cancel, &stats, NULL))
                    return 0;
                traced += (uint64_t)fresh * fresh_size;
                own = stats;
            }
            if (plan->stream == 0) { /* it sizes the next point's run (a reference's: by its own samples) */
                s->neighbour = own;
                s->neighbour_valid = 1;
                s->neighbour_share = s->share;
                s->neighbour_sun_clear = s->sun_clear;
                s->neighbour_sun_share = s->sun_share;
                s->neighbour_index = plan->index;
                memcpy(s->neighbour_position, relative, sizeof relative);
            }
        }
    }
    double mean = stats.mean;
    const uint32_t batches = stats.count;
    const pv_error_bar bar = error_bar(e, &stats, tile_member ? &member_own : NULL);
    s->samples += traced;
    /* (in a tile, also a point whose neighbour differs in normal: the
     * chunk's next tile may reuse its ball; a reference draws 1 + pair_factor
     * times what a point of the chunk draws) */
    const int tile_rules = pv_plan_tile_rules(e, plan);
    if (e->piecewise_uniform && (tile_rules || plan->next_shares_normal) && s->reuse_choice == PV_REUSE_UNDECIDED &&
        s->ball_work)
        choose_reuse(e, s, relative, t, b, n, &origins,
                     (traced - pilot_traced) / (tile_rules && plan->tile_start == 1 ? 1 + e->pair_factor : 1), rays,
                     tile_rules ? 1.0 + plan->ball_points : PV_CLASSIFY_REUSE);
    mean += s->exact_value + s->sun_exact; /* the sampled cells' and suns' estimate plus the known ones */
    out->acc = mean;
    out->acc_stderr = bar.stderr_acc;
    out->samples = traced > UINT32_MAX ? UINT32_MAX : (uint32_t)traced;
    out->tally_scale = 1.0 / batches;
    out->batch_variance = bar.batch_variance;
    out->rare_add = bar.rare_add, out->rare_floor = bar.rare_floor;
    out->batches = batches;
    out->batch_samples = bar.n_samples > UINT32_MAX ? UINT32_MAX : (uint32_t)bar.n_samples;
    out->sizer = sizer;
    out->open = s->cached_open;
    return 1;
}

size_t pv_share_point(const double *cumulative, size_t lo, size_t hi, double x)
{
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (x < cumulative[mid]) hi = mid;
        else lo = mid + 1;
    }
    return lo;
}

void pv_estimate_cell_sun(const pv_estimator *e, const pv_point_source *source, const pv_cell_points *cell,
                          uint32_t which, uint32_t rays, uint64_t seed, double *mean, double *stderr)
{
    *mean = *stderr = 0;
    const pv_sun_set *suns = pv_sky_suns(e->sky);
    if (!cell->count || which >= suns->count || !rays) return;
    const double *sun = suns->directions + 3 * which, cos_max = cos(PV_SUN_HALF_ANGLE);
    const double scale = suns->irradiance[which] * e->inverse_reference;
    double st[3], sb[3];
    pv_basis(sun, st, sb);
    const double shift = pv_unit(pv_hash3(seed, which, 0x5117ull));
    /* each ray's stratum's range of points, where the pass made them for this many rays (the same point) */
    const size_t *strata = cell->stratum_first && cell->strata == rays ? cell->stratum_first : NULL;
    double sum = 0, sum2 = 0;
    pv_occluded_args args;
    pv_occluded_args_init(&args);
    for (uint32_t k = 0; k < rays; ++k) {
        uint64_t bits = pv_hash3(seed, which, k);
        /* the point: stratified by weight share */
        double x = (k + shift) / rays;
        size_t i = cell->points[strata ? pv_share_point(cell->cumulative, strata[k], strata[k + 1], x)
                                       : pv_share_point(cell->cumulative, 0, cell->count - 1, x)];
        const double *n = source->normals + 3 * i;
        /* the direction: uniform on the disc */
        double u = pv_unit(bits), v = pv_unit(pv_mix64(bits));
        double cos_theta = 1 - u * (1 - cos_max), sin_theta = sqrt(fmax(0.0, 1 - cos_theta * cos_theta));
        double around_cos, around_sin; /* of the azimuth around the sun */
        pv_turn_cos_sin(v, &around_cos, &around_sin);
        double local[3] = {sin_theta * around_cos, sin_theta * around_sin, cos_theta}, d[3];
        pv_to_world(local, st, sb, sun, d);
        double c = n[0] * d[0] + n[1] * d[1] + n[2] * d[2];
        if (c <= 0 || d[2] <= 0) continue;
        /* the position: uniform in the point's footprint */
        pv_footprint footprint, *fp = NULL;
        if (source->footprint_first) {
            uint64_t first = source->footprint_first[i];
            footprint.triangles = source->footprint_triangles + 9 * first;
            footprint.cumulative = source->footprint_cumulative + first;
            footprint.count = (uint32_t)(source->footprint_first[i + 1] - first);
            fp = &footprint;
        }
        double relative[3];
        for (int m = 0; m < 3; ++m) relative[m] = source->positions[3 * i + m] - e->center[m];
        pv_origins origins;
        double size = source->sizes[i];
        origins_init(&origins, relative, n, size > 0 ? size : e->half_extent, fp);
        float buffer[3];
        uint64_t position_bits = pv_mix64(bits ^ 0x9051710aull);
        const float *o = origin_at(&origins, pv_unit(position_bits), pv_unit(pv_mix64(position_bits)), buffer);
        struct RTCRay ray;
        ray.org_x = o[0], ray.org_y = o[1], ray.org_z = o[2];
        ray.dir_x = (float)d[0], ray.dir_y = (float)d[1], ray.dir_z = (float)d[2];
        ray.tnear = 0, ray.tfar = INFINITY, ray.time = 0, ray.mask = 0xFFFFFFFFu, ray.id = 0, ray.flags = 0;
        PV_OCCLUDED1(e->scene, &args, &ray);
        if (ray.tfar >= 0) {
            double value = scale * c;
            sum += value;
            sum2 += value * value;
        }
    }
    *mean = sum / rays;
    double variance = rays > 1 ? fmax(0.0, (sum2 - sum * sum / rays) / (rays - 1)) : 0;
    *stderr = sqrt(variance / rays);
}
