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

#include <math.h>
#include <string.h>

#include "sampling.h"
#include "sky.h"

#define PV_PACKET 8

typedef struct pv_packet {
    struct RTCRay8 rays;
    _Alignas(32) int valid[PV_PACKET]; /* Embree loads the mask with aligned vector loads */
    double value[PV_PACKET];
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

static void packet_add(pv_packet *packet, const double d[3], double value)
{
    int k = packet->count++;
    packet->rays.dir_x[k] = (float)d[0];
    packet->rays.dir_y[k] = (float)d[1];
    packet->rays.dir_z[k] = (float)d[2];
    packet->rays.tfar[k] = INFINITY;
    packet->valid[k] = -1;
    packet->value[k] = value;
}

/* Traces the packet and returns the sum of the values of unoccluded rays. */
static double packet_flush(const pv_estimator *e, pv_packet *packet)
{
    if (!packet->count) return 0;
    pv_occluded_args args;
    pv_occluded_args_init(&args);
    PV_OCCLUDED8(packet->valid, e->scene, &args, &packet->rays);
    double sum = 0;
    for (int k = 0; k < packet->count; ++k) {
        if (packet->rays.tfar[k] >= 0) sum += packet->value[k];
        packet->valid[k] = 0;
    }
    packet->count = 0;
    return sum;
}

/* Builds the per-point density over (ring, sector) cells of the cosine-warped
 * square from the sky's radiance table: the brightest of each cell's centre
 * and corners, mixed with the uniform density. */
static void build_table(const pv_estimator *e, pv_worker_state *s, const double t[3], const double b[3],
                        const double n[3])
{
    enum { R = PV_TABLE_RINGS, S = PV_TABLE_SECTORS };
    float corner[(R + 1) * S];
    double local[3], d[3];
    for (int i = 0; i <= R; ++i)
        for (int j = 0; j < S; ++j) {
            pv_cosine_local(fmin((double)i / R, 1.0), (double)j / S, local);
            pv_to_world(local, t, b, n, d);
            corner[i * S + j] = pv_sky_table_lookup(e->sky, d);
        }
    double total = 0;
    for (int i = 0; i < R; ++i)
        for (int j = 0; j < S; ++j) {
            pv_cosine_local((i + 0.5) / R, (j + 0.5) / S, local);
            pv_to_world(local, t, b, n, d);
            double value = pv_sky_table_lookup(e->sky, d);
            int j1 = (j + 1) % S;
            const float c4[4] = {corner[i * S + j], corner[i * S + j1], corner[(i + 1) * S + j],
                                 corner[(i + 1) * S + j1]};
            for (int k = 0; k < 4; ++k)
                if (c4[k] > value) value = c4[k];
            s->cell_probability[i * S + j] = value;
            total += value;
        }
    const double uniform = 1.0 / (R * S);
    for (int i = 0; i < R; ++i) {
        double ring = 0;
        for (int j = 0; j < S; ++j) {
            double *p = &s->cell_probability[i * S + j];
            *p = total > 0 ? (1 - PV_DEFENSIVE_MIX) * *p / total + PV_DEFENSIVE_MIX * uniform : uniform;
            ring += *p;
        }
        s->ring_probability[i] = ring;
    }
}

/* Maps (u, v) through the table; returns the density p(u, v) on the square. */
static double warp_by_table(const pv_worker_state *s, double *u, double *v)
{
    enum { R = PV_TABLE_RINGS, S = PV_TABLE_SECTORS };
    double x = *u, cumulative = 0;
    int i = 0;
    while (i < R - 1 && x >= cumulative + s->ring_probability[i]) cumulative += s->ring_probability[i++];
    double ring = s->ring_probability[i];
    double within = fmin(fmax((x - cumulative) / ring, 0.0), 1.0);
    double y = *v * ring;
    cumulative = 0;
    int j = 0;
    const double *cells = &s->cell_probability[i * S];
    while (j < S - 1 && y >= cumulative + cells[j]) cumulative += cells[j++];
    double across = fmin(fmax((y - cumulative) / cells[j], 0.0), 1.0);
    *u = fmin((i + within) / R, 1.0);
    *v = (j + across) / S;
    return cells[j] * (R * S);
}

static double open_accessibility(const pv_estimator *e, const double n[3])
{
    const pv_beam *beam = pv_sky_beam(e->sky);
    double open = pv_sky_open_diffuse(e->sky, n);
    if (beam->enabled) open += beam->normal_irradiance * pv_beam_disc_cosine(beam, n);
    return open * e->inverse_reference;
}

/* One batch: batch_size hemisphere directions plus sun_samples disc rays. */
static double run_batch(const pv_estimator *e, pv_worker_state *s, pv_packet *packet, uint64_t point_seed,
                        uint32_t batch, const double t[3], const double b[3], const double n[3])
{
    const uint64_t batch_seed = pv_hash3(point_seed, batch, 0x5ca1ab1eull);
    double sum = 0;
    for (uint32_t k = 0; k < e->batch_size; ++k) {
        double u, v, density = 1.0;
        if (e->sampler == PVACC_SAMPLER_COSINE) {
            uint64_t bits = pv_hash3(batch_seed, k, 0x0ddba11ull);
            u = pv_unit(bits);
            v = pv_unit(pv_mix64(bits));
        } else {
            pv_owen_sobol2(k, batch_seed, &u, &v);
            if (e->sampler == PVACC_SAMPLER_SKY_IMPORTANCE) density = warp_by_table(s, &u, &v);
        }
        double local[3], d[3];
        pv_cosine_local(u, v, local);
        pv_to_world(local, t, b, n, d);
        double radiance = pv_sky_radiance(e->sky, d);
        if (radiance <= 0) { /* nothing to see that way: no ray */
            s->skipped++;
            continue;
        }
        if (d[2] > 0)
            s->sky_rays++;
        else
            s->ground_rays++;
        packet_add(packet, d, M_PI * radiance / density * e->inverse_reference);
        if (packet->count == PV_PACKET) sum += packet_flush(e, packet);
    }
    sum += packet_flush(e, packet);
    double estimate = sum / e->batch_size;

    const pv_beam *beam = pv_sky_beam(e->sky);
    if (e->sun_samples) {
        double st[3], sb[3];
        pv_basis(beam->direction, st, sb);
        const double cos_max = cos(PV_SUN_HALF_ANGLE);
        const uint64_t sun_seed = pv_hash3(point_seed, batch, 0x5011ull);
        double sun_sum = 0;
        for (uint32_t k = 0; k < e->sun_samples; ++k) {
            double u, v;
            pv_owen_sobol2(k, sun_seed, &u, &v);
            double cos_theta = 1 - u * (1 - cos_max), sin_theta = sqrt(fmax(0.0, 1 - cos_theta * cos_theta));
            double local[3] = {sin_theta * cos(2 * M_PI * v), sin_theta * sin(2 * M_PI * v), cos_theta}, d[3];
            pv_to_world(local, st, sb, beam->direction, d);
            double c = n[0] * d[0] + n[1] * d[1] + n[2] * d[2];
            if (c <= 0 || d[2] <= 0) { /* behind the face or below the horizon */
                s->skipped++;
                continue;
            }
            s->sun_rays++;
            packet_add(packet, d, beam->normal_irradiance * c * e->inverse_reference);
            if (packet->count == PV_PACKET) sun_sum += packet_flush(e, packet);
        }
        sun_sum += packet_flush(e, packet);
        estimate += sun_sum / e->sun_samples;
    }
    return estimate;
}

int pv_estimate_point(const pv_estimator *e, pv_worker_state *s, uint64_t index, const double position[3],
                      const double normal[3], double size, double target_stderr, const atomic_int *cancel,
                      pv_point_estimate *out)
{
    double length = sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]);
    double n[3] = {normal[0] / length, normal[1] / length, normal[2] / length}, t[3], b[3];
    pv_basis(n, t, b);

    if (!s->have_cache || memcmp(n, s->cached_normal, sizeof n) != 0) {
        s->cached_open = open_accessibility(e, n);
        if (e->sampler == PVACC_SAMPLER_SKY_IMPORTANCE) build_table(e, s, t, b, n);
        memcpy(s->cached_normal, n, sizeof n);
        s->have_cache = 1;
    }

    double relative[3];
    for (int k = 0; k < 3; ++k) relative[k] = position[k] - e->center[k];
    float origin[3];
    pv_ray_origin(relative, n, size > 0 ? size : e->half_extent, origin);
    pv_packet packet;
    packet_reset(&packet, origin);

    const uint64_t point_seed = pv_hash3(e->seed, index, 0x9e3779b9ull);
    /* Welford over batch means, in double: no drift at a million samples. */
    double mean = 0, m2 = 0;
    uint32_t batches = 0;
    for (;;) {
        if (atomic_load_explicit(cancel, memory_order_relaxed)) return 0;
        double x = run_batch(e, s, &packet, point_seed, batches, t, b, n);
        batches++;
        double delta = x - mean;
        mean += delta / batches;
        m2 += delta * (x - mean);
        if (batches >= e->max_batches) break;
        if (e->target_stderr > 0 && batches >= e->min_batches) {
            double variance_of_mean = m2 / (batches - 1) / batches;
            /* All batches alike does not prove convergence: a rare occluder may
             * not have been hit yet, so add the resolution of the sample count. */
            double resolution = mean / ((double)batches * e->batch_size);
            if (variance_of_mean + resolution * resolution <= target_stderr * target_stderr) break;
        }
    }
    double stderr_acc = batches > 1 ? sqrt(m2 / (batches - 1) / batches)
                                    : e->sample_bound / 2 / sqrt((double)e->batch_size);
    s->samples += (uint64_t)batches * e->batch_size;
    out->acc = mean;
    out->acc_stderr = stderr_acc;
    out->samples = batches * e->batch_size;
    if (s->cached_open > 0) {
        out->sf = mean / s->cached_open;
        out->sf_stderr = stderr_acc / s->cached_open;
    } else { /* no light reaches this orientation even unobstructed: nothing to lose */
        out->sf = 1;
        out->sf_stderr = 0;
    }
    return 1;
}
