/* sky.c - sky luminance models (uniform, CIE General Sky 1-15, Moon & Spencer,
 * tabulated), the ground, the sun beam, and their deterministic integrals. */
#include "sky.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "azimuth_columns.h"
#include "perez.h"
#include "quadrature.h"

typedef enum pv_sky_kind {
    PV_SKY_UNIFORM,
    PV_SKY_CIE,
    PV_SKY_MOON_SPENCER,
    PV_SKY_TABULATED,
    PV_SKY_PEREZ
} pv_sky_kind;

/* ISO 15469:2004 / CIE S 011/E:2003 gradation (a, b) and indicatrix (c, d, e). */
static const double cie_parameters[15][5] = {
    {4.0, -0.70, 0, -1.0, 0},      {4.0, -0.70, 2, -1.5, 0.15},   {1.1, -0.80, 0, -1.0, 0},
    {1.1, -0.80, 2, -1.5, 0.15},   {0.0, -1.00, 0, -1.0, 0},      {0.0, -1.00, 2, -1.5, 0.15},
    {0.0, -1.00, 5, -2.5, 0.30},   {0.0, -1.00, 10, -3.0, 0.45},  {-1.0, -0.55, 2, -1.5, 0.15},
    {-1.0, -0.55, 5, -2.5, 0.30},  {-1.0, -0.55, 10, -3.0, 0.45}, {-1.0, -0.32, 10, -3.0, 0.45},
    {-1.0, -0.32, 16, -3.0, 0.30}, {-1.0, -0.15, 16, -3.0, 0.30}, {-1.0, -0.15, 24, -2.8, 0.15},
};

/* Hemisphere rule for E_open: 4 * (4*8)^2 = 4096 nodes, sun aligned. */
#define PV_OPEN_PANELS 4
#define PV_OPEN_ORDER 8
/* Rule for E_ref: 4 * (8*16)^2 = 65536 nodes. */
#define PV_REF_PANELS 8
#define PV_REF_ORDER 16

struct pvacc_sky {
    pvacc_context *context;
    pv_sky_kind kind;
    int cie_type;
    double a, b, c, d, e;
    double sun[3];           /* CIE sun direction (unit) */
    double cie_norm;         /* 1 / (f(Zs) phi(0)) */
    double cie_exp_horizon;  /* exp(d pi / 2), the indicatrix's constant term */
    double albedo;
    double level;            /* uniform sky: its radiance */
    pvacc_perez_parameters perez;
    double perez_scale;      /* Perez sky: radiance = perez_scale * lv */
    double perez_horizontal; /* integral of lv cos Z, by pv_perez_horizontal */
    pv_beam beam;
    float *map;              /* tabulated radiance */
    uint32_t map_width, map_height;
    int map_lower_black;     /* the map's lower half is all zero */
    double *map_row_cos;     /* cos Z of the rows' edges, height + 1, from 1 down to -1: uniform in Z,
                              * or (weather) graded towards the horizon */
    uint32_t *map_row_of_z;  /* PV_ROW_LOOKUP + 1 entries: the row at z = 1 - 2 k / PV_ROW_LOOKUP */
    pv_azimuth_columns map_columns;
    int16_t *pixel_patch;    /* weather: each upper-half pixel's sky patch */
    /* The suns: the beam, or the suns of a weather period (owned arrays). */
    pv_sun_set suns;
    double beam_direction[3], beam_irradiance;
    double *weather_sun_directions, *weather_sun_irradiance;
    uint32_t *weather_sun_hours, *weather_sun_order;
    /* Weather period: per patch (and the ground, last), each hour's share of
     * the patch's cumulative radiance. */
    float *patch_shares;
    uint32_t patch_count, share_hours;
    /* Derived, recomputed by update_derived(): */
    double diffuse_horizontal; /* integral of L cos over the sky (upper) */
    double ground_radiance;    /* model skies: constant radiance below the horizon */
    double reference;          /* E_ref */
    double max_radiance;
    pv_direction_node *open_nodes; /* weight already multiplied by L */
    size_t open_node_count;
    pv_direction_node *lower_nodes; /* tabulated: the lower hemisphere, weight * L */
    size_t lower_node_count;
    float table[PV_SKY_TABLE_ROWS * PV_SKY_TABLE_COLS];
    int horizon_brightening; /* the table's row just above the horizon outshines the one above it */
    double peak_direction[PV_SKY_PEAKS][3];
    float peak_value[PV_SKY_PEAKS];
    uint32_t peak_count;
};

const pv_beam *pv_sky_beam(const pvacc_sky *sky) { return &sky->beam; }
double pv_sky_reference(const pvacc_sky *sky) { return sky->reference; }
double pv_sky_max_radiance(const pvacc_sky *sky) { return sky->max_radiance; }
const pv_sun_set *pv_sky_suns(const pvacc_sky *sky) { return &sky->suns; }
int pv_sky_ground_is_black(const pvacc_sky *sky)
{
    return sky->kind == PV_SKY_TABULATED ? sky->map_lower_black : sky->ground_radiance == 0;
}
int pv_sky_brightens_at_horizon(const pvacc_sky *sky) { return sky->horizon_brightening; }
uint32_t pv_sky_peaks(const pvacc_sky *sky, const double (**directions)[3], const float **values)
{
    *directions = sky->peak_direction, *values = sky->peak_value;
    return sky->peak_count;
}

/* The table's cells at least as bright as all eight neighbours and brighter
 * than one (a source of two cells is a plateau; azimuth wraps, the first and
 * last rows have neighbours on one side only), the brightest PV_SKY_PEAKS of
 * them, brightest first. */
static void find_peaks(pvacc_sky *sky)
{
    enum { ROWS = PV_SKY_TABLE_ROWS, COLS = PV_SKY_TABLE_COLS };
    sky->peak_count = 0;
    for (int row = 0; row < ROWS; ++row)
        for (int col = 0; col < COLS; ++col) {
            const float value = sky->table[row * COLS + col];
            int peak = value > 0, above_one = 0;
            for (int dr = -1; dr <= 1 && peak; ++dr)
                for (int dc = -1; dc <= 1 && peak; ++dc) {
                    const int r = row + dr, c = (col + dc + COLS) % COLS;
                    if (!(dr || dc) || r < 0 || r >= ROWS) continue;
                    const float other = sky->table[r * COLS + c];
                    if (!(value >= other)) peak = 0;
                    above_one |= value > other;
                }
            if (!peak || !above_one) continue;
            uint32_t at = sky->peak_count < PV_SKY_PEAKS ? sky->peak_count++ : PV_SKY_PEAKS;
            if (at == PV_SKY_PEAKS) { /* full: replaces the faintest, if brighter */
                if (!(value > sky->peak_value[PV_SKY_PEAKS - 1])) continue;
                at = PV_SKY_PEAKS - 1;
            }
            for (; at > 0 && sky->peak_value[at - 1] < value; --at) { /* kept in order, brightest first */
                sky->peak_value[at] = sky->peak_value[at - 1];
                memcpy(sky->peak_direction[at], sky->peak_direction[at - 1], sizeof sky->peak_direction[0]);
            }
            const double z = 1 - 2 * (row + 0.5) / ROWS, sz = sqrt(1 - z * z), az = 2 * M_PI * (col + 0.5) / COLS;
            sky->peak_value[at] = value;
            sky->peak_direction[at][0] = sz * sin(az), sky->peak_direction[at][1] = sz * cos(az);
            sky->peak_direction[at][2] = z;
        }
}
int pv_sky_is_piecewise_uniform(const pvacc_sky *sky)
{
    return sky->kind == PV_SKY_UNIFORM || (sky->kind == PV_SKY_CIE && sky->cie_type == 5);
}

static double azimuth_of(const double d[3])
{
    double az = atan2(d[0], d[1]);
    return az < 0 ? az + 2 * M_PI : az;
}

/* The map pixel of unit direction d: the row from a lookup of the rows' cos
 * edges (no acos per ray), the column from the column edges (no atan2 per ray;
 * atan2 only where a direction lies on an edge, so the column is the same). */
#define PV_ROW_LOOKUP 4096

static size_t map_pixel(const pvacc_sky *sky, const double d[3], uint32_t *out_row)
{
    const double z = d[2];
    /* the row at the lookup node above z, then down to z's row (a step or two at most) */
    int k = (int)((1 - z) * 0.5 * PV_ROW_LOOKUP);
    k = k < 0 ? 0 : k > PV_ROW_LOOKUP ? PV_ROW_LOOKUP : k;
    uint32_t lo = sky->map_row_of_z[k];
    while (lo + 1 < sky->map_height && z < sky->map_row_cos[lo + 1]) lo++;
    uint32_t col = pv_azimuth_column(&sky->map_columns, d[0], d[1]);
    if (col == UINT32_MAX) {
        col = (uint32_t)(azimuth_of(d) / (2 * M_PI) * sky->map_width);
        if (col >= sky->map_width) col = sky->map_width - 1;
    }
    *out_row = lo;
    return (size_t)lo * sky->map_width + col;
}

static double map_lookup(const pvacc_sky *sky, const double d[3])
{
    uint32_t row;
    return sky->map[map_pixel(sky, d, &row)];
}

double pv_sky_radiance_and_patch(const pvacc_sky *sky, const double d[3], int *patch)
{
    if (sky->kind != PV_SKY_TABULATED || !sky->pixel_patch) {
        *patch = -1;
        return pv_sky_radiance(sky, d);
    }
    uint32_t row;
    size_t pixel = map_pixel(sky, d, &row);
    *patch = row < sky->map_height / 2 ? sky->pixel_patch[pixel] : -1;
    return sky->map[pixel];
}

/* The rows' edges: row_cos (adopted) or, if NULL, rows uniform in Z. */
static int map_rows_init(pvacc_sky *sky, double *row_cos)
{
    sky->map_row_cos = row_cos ? row_cos : malloc(sizeof(double) * (sky->map_height + 1));
    if (!sky->map_row_cos) return 0;
    if (!row_cos)
        for (uint32_t r = 0; r <= sky->map_height; ++r) sky->map_row_cos[r] = cos(M_PI * r / sky->map_height);
    sky->map_row_cos[0] = 1, sky->map_row_cos[sky->map_height] = -1;
    sky->map_row_of_z = malloc(sizeof(uint32_t) * (PV_ROW_LOOKUP + 1));
    if (!sky->map_row_of_z || !pv_azimuth_columns_init(&sky->map_columns, sky->map_width)) return 0;
    uint32_t row = 0;
    for (int k = 0; k <= PV_ROW_LOOKUP; ++k) { /* the row holding z_k = 1 - 2k/N, or the one above it */
        double z = 1 - 2.0 * k / PV_ROW_LOOKUP;
        while (row + 1 < sky->map_height && z < sky->map_row_cos[row + 1]) row++;
        sky->map_row_of_z[k] = row;
    }
    return 1;
}

/* Radiance of the sky part for z > 0, relative to the zenith for model skies. */
static double sky_part(const pvacc_sky *sky, const double d[3])
{
    switch (sky->kind) {
    case PV_SKY_UNIFORM: return sky->level;
    case PV_SKY_PEREZ: {
        double cx = d[1] * sky->sun[2] - d[2] * sky->sun[1];
        double cy = d[2] * sky->sun[0] - d[0] * sky->sun[2];
        double cz = d[0] * sky->sun[1] - d[1] * sky->sun[0];
        double cos_gamma = d[0] * sky->sun[0] + d[1] * sky->sun[1] + d[2] * sky->sun[2];
        /* acos loses precision only near the sun, where atan2 takes over */
        double gamma = cos_gamma < 0.99 ? acos(fmax(cos_gamma, -1.0)) : atan2(sqrt(cx * cx + cy * cy + cz * cz), cos_gamma);
        return d[2] > 0 ? sky->perez_scale * pv_perez_relative(&sky->perez, fmin(d[2], 1.0), gamma, cos_gamma) : 0;
    }
    case PV_SKY_MOON_SPENCER: return (1 + 2 * fmin(d[2], 1.0)) / 3;
    case PV_SKY_TABULATED: return map_lookup(sky, d);
    case PV_SKY_CIE: {
        double cos_z = fmin(fmax(d[2], 0.0), 1.0);
        /* phi -> 1 at the horizon; b < 0 so exp(b / cos Z) -> 0 smoothly. */
        double phi = cos_z > 0 ? 1 + sky->a * exp(sky->b / cos_z) : 1;
        double cos_chi = d[0] * sky->sun[0] + d[1] * sky->sun[1] + d[2] * sky->sun[2], chi;
        if (fabs(cos_chi) < 0.99) {
            chi = acos(cos_chi); /* half the cost of atan2 (a per-ray call) */
        } else { /* near the sun or opposite it acos loses precision: atan2 keeps it */
            double cx = d[1] * sky->sun[2] - d[2] * sky->sun[1];
            double cy = d[2] * sky->sun[0] - d[0] * sky->sun[2];
            double cz = d[0] * sky->sun[1] - d[1] * sky->sun[0];
            chi = atan2(sqrt(cx * cx + cy * cy + cz * cz), cos_chi);
        }
        double f = 1 + sky->c * (exp(sky->d * chi) - sky->cie_exp_horizon) + sky->e * cos_chi * cos_chi;
        return f * phi * sky->cie_norm;
    }
    }
    return 0;
}

double pv_sky_radiance(const pvacc_sky *sky, const double d[3])
{
    if (sky->kind == PV_SKY_TABULATED) return map_lookup(sky, d);
    return d[2] > 0 ? sky_part(sky, d) : sky->ground_radiance;
}

float pv_sky_table_lookup(const pvacc_sky *sky, const double d[3])
{
    /* Rows of equal solid angle (uniform in z): no acos in the per-point loop. */
    int row = (int)((1 - d[2]) * 0.5 * PV_SKY_TABLE_ROWS);
    int col = (int)(azimuth_of(d) * (PV_SKY_TABLE_COLS / (2 * M_PI)));
    if (row < 0) row = 0;
    if (row >= PV_SKY_TABLE_ROWS) row = PV_SKY_TABLE_ROWS - 1;
    if (col >= PV_SKY_TABLE_COLS) col = PV_SKY_TABLE_COLS - 1;
    return sky->table[row * PV_SKY_TABLE_COLS + col];
}

double pv_sun_disc_cosine(const double s[3], const double n[3])
{
    enum { RINGS = 8, SECTORS = 16 };
    const double sin_half = sin(PV_SUN_HALF_ANGLE), ns = n[0] * s[0] + n[1] * s[1] + n[2] * s[2];
    /* The disc wholly in front of the face and above the horizon: the mean of
     * d over a spherical cap is s (1 + cos half angle) / 2. */
    if (ns >= sin_half && s[2] >= sin_half) return ns * 0.5 * (1 + cos(PV_SUN_HALF_ANGLE));
    if (ns <= -sin_half || s[2] <= -sin_half) return 0;
    double t[3], b[3];
    /* any basis around s */
    if (fabs(s[2]) < 0.9) {
        t[0] = s[1], t[1] = -s[0], t[2] = 0;
    } else {
        t[0] = 0, t[1] = s[2], t[2] = -s[1];
    }
    double l = sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]);
    for (int k = 0; k < 3; ++k) t[k] /= l;
    b[0] = s[1] * t[2] - s[2] * t[1], b[1] = s[2] * t[0] - s[0] * t[2], b[2] = s[0] * t[1] - s[1] * t[0];
    const double cos_max = cos(PV_SUN_HALF_ANGLE);
    double sum = 0;
    for (int i = 0; i < RINGS; ++i) { /* rings of equal solid angle */
        double cos_theta = 1 - (i + 0.5) / RINGS * (1 - cos_max), sin_theta = sqrt(1 - cos_theta * cos_theta);
        for (int j = 0; j < SECTORS; ++j) {
            double phi = 2 * M_PI * (j + 0.5) / SECTORS, d[3];
            for (int k = 0; k < 3; ++k) d[k] = cos_theta * s[k] + sin_theta * (cos(phi) * t[k] + sin(phi) * b[k]);
            double c = n[0] * d[0] + n[1] * d[1] + n[2] * d[2];
            if (c > 0 && d[2] > 0) sum += c;
        }
    }
    return sum / (RINGS * SECTORS);
}

double pv_suns_open(const pv_sun_set *suns, const double n[3])
{
    double sum = 0;
    for (uint32_t k = 0; k < suns->count; ++k)
        if (suns->irradiance[k] > 0) sum += suns->irradiance[k] * pv_sun_disc_cosine(suns->directions + 3 * k, n);
    return sum;
}

static double sun_cos_zenith(const pvacc_sky *sky)
{
    if (sky->kind == PV_SKY_CIE || sky->kind == PV_SKY_PEREZ) return sky->sun[2];
    return 0.5;
}

static double sun_azimuth(const pvacc_sky *sky)
{
    return sky->kind == PV_SKY_CIE || sky->kind == PV_SKY_PEREZ ? azimuth_of(sky->sun) : 0.0;
}

/* Exact integral of a piecewise-constant map's upper half times cos Z. */
static double tabulated_horizontal(const pvacc_sky *sky)
{
    double total = 0, dphi = 2 * M_PI / sky->map_width;
    for (uint32_t row = 0; row < sky->map_height; ++row) {
        double c0 = sky->map_row_cos[row], c1 = fmax(sky->map_row_cos[row + 1], 0.0);
        if (c0 <= 0) break;
        double band = 0.5 * (c0 * c0 - c1 * c1) * dphi; /* int cos sin dZ dphi */
        double sum = 0;
        for (uint32_t col = 0; col < sky->map_width; ++col) sum += sky->map[(size_t)row * sky->map_width + col];
        total += sum * band;
    }
    return total;
}

/* Integral of a model sky's radiance times cos Z by the sun-aligned rule
 * (NaN if out of memory). */
static double model_horizontal(const pvacc_sky *sky)
{
    size_t count = 0;
    pv_direction_node *rule = pv_hemisphere_rule(sun_cos_zenith(sky), sun_azimuth(sky), PV_REF_PANELS,
                                                 PV_REF_ORDER, &count);
    if (!rule) return NAN;
    double sum = 0;
    for (size_t i = 0; i < count; ++i) sum += rule[i].weight * sky_part(sky, rule[i].d) * rule[i].d[2];
    free(rule);
    return sum;
}

/* Recomputes E_ref, the ground, the node sets and the importance table. */
static pvacc_status update_derived(pvacc_sky *sky)
{
    if (sky->kind == PV_SKY_TABULATED) {
        sky->diffuse_horizontal = tabulated_horizontal(sky);
    } else if (sky->kind == PV_SKY_UNIFORM) {
        sky->diffuse_horizontal = M_PI * sky->level;
    } else if (sky->kind == PV_SKY_PEREZ) { /* its own rule, split where lv is clamped */
        sky->diffuse_horizontal = sky->perez_scale * sky->perez_horizontal;
    } else {
        sky->diffuse_horizontal = model_horizontal(sky);
        if (!(sky->diffuse_horizontal >= 0)) return pv_fail(sky->context, PVACC_ERROR_OUT_OF_MEMORY, "sky: out of memory");
    }
    if (!sky->weather_sun_directions) { /* the suns are the beam, if any */
        memcpy(sky->beam_direction, sky->beam.direction, sizeof sky->beam_direction);
        sky->beam_irradiance = sky->beam.normal_irradiance;
        sky->suns.count = sky->beam.enabled ? 1 : 0;
        sky->suns.directions = sky->beam_direction;
        sky->suns.irradiance = &sky->beam_irradiance;
        sky->suns.hours = NULL;
    }
    sky->suns.total = 0;
    for (uint32_t k = 0; k < sky->suns.count; ++k) sky->suns.total += sky->suns.irradiance[k];
    const double up[3] = {0, 0, 1};
    sky->reference = sky->diffuse_horizontal + pv_suns_open(&sky->suns, up);
    sky->ground_radiance = sky->kind == PV_SKY_TABULATED ? 0 : sky->albedo * sky->reference / M_PI;

    /* Node set for E_open over the sky (and the lower half of a map). */
    free(sky->open_nodes);
    free(sky->lower_nodes);
    sky->open_nodes = sky->lower_nodes = NULL;
    sky->open_node_count = sky->lower_node_count = 0;
    if (!pv_sky_is_piecewise_uniform(sky)) {
        sky->open_nodes = pv_hemisphere_rule(sun_cos_zenith(sky), sun_azimuth(sky), PV_OPEN_PANELS,
                                             PV_OPEN_ORDER, &sky->open_node_count);
        if (!sky->open_nodes) return pv_fail(sky->context, PVACC_ERROR_OUT_OF_MEMORY, "sky: out of memory");
        for (size_t i = 0; i < sky->open_node_count; ++i)
            sky->open_nodes[i].weight *= sky_part(sky, sky->open_nodes[i].d);
        if (sky->kind == PV_SKY_TABULATED) {
            sky->lower_nodes = pv_hemisphere_rule(0.5, 0, PV_OPEN_PANELS, PV_OPEN_ORDER, &sky->lower_node_count);
            if (!sky->lower_nodes) return pv_fail(sky->context, PVACC_ERROR_OUT_OF_MEMORY, "sky: out of memory");
            for (size_t i = 0; i < sky->lower_node_count; ++i) {
                sky->lower_nodes[i].d[2] = -sky->lower_nodes[i].d[2];
                sky->lower_nodes[i].weight *= map_lookup(sky, sky->lower_nodes[i].d);
            }
        }
    }

    /* Importance table: radiance at cell centres (and the brightest corner, so
     * that small bright features are not missed). */
    sky->max_radiance = sky->ground_radiance;
    for (int row = 0; row < PV_SKY_TABLE_ROWS; ++row)
        for (int col = 0; col < PV_SKY_TABLE_COLS; ++col) {
            double best = 0;
            for (int probe = 0; probe < 5; ++probe) {
                double fr = probe == 0 ? 0.5 : (probe & 1 ? 0.02 : 0.98), fc = probe == 0 ? 0.5 : (probe & 2 ? 0.02 : 0.98);
                double z = 1 - 2 * (row + fr) / PV_SKY_TABLE_ROWS, s = sqrt(fmax(0.0, 1 - z * z));
                double az = 2 * M_PI * (col + fc) / PV_SKY_TABLE_COLS;
                double d[3] = {s * sin(az), s * cos(az), z};
                double value = pv_sky_radiance(sky, d);
                if (value > best) best = value;
            }
            sky->table[row * PV_SKY_TABLE_COLS + col] = (float)best;
            if (best > sky->max_radiance) sky->max_radiance = best;
        }
    sky->horizon_brightening = 0;
    for (int col = 0; col < PV_SKY_TABLE_COLS; ++col) {
        const int above = PV_SKY_TABLE_ROWS / 2 - 1; /* 0 < z <= 2 / rows */
        if (sky->table[above * PV_SKY_TABLE_COLS + col] > sky->table[(above - 1) * PV_SKY_TABLE_COLS + col])
            sky->horizon_brightening = 1;
    }
    if (sky->kind == PV_SKY_CIE) { /* the peak itself, at the sun */
        double peak = sky_part(sky, sky->sun);
        if (peak > sky->max_radiance) sky->max_radiance = peak;
    }
    if (sky->kind == PV_SKY_TABULATED) /* a small bright source must not fall between probes */
        for (uint32_t row = 0; row < sky->map_height; ++row)
            for (uint32_t col = 0; col < sky->map_width; ++col) {
                float value = sky->map[(size_t)row * sky->map_width + col];
                double zenith = 0.5 * (acos(sky->map_row_cos[row]) + acos(sky->map_row_cos[row + 1]));
                double az = 2 * M_PI * (col + 0.5) / sky->map_width;
                double d[3] = {sin(zenith) * sin(az), sin(zenith) * cos(az), cos(zenith)};
                int r = (int)((1 - d[2]) * 0.5 * PV_SKY_TABLE_ROWS), c = (int)(az / (2 * M_PI) * PV_SKY_TABLE_COLS);
                if (r >= PV_SKY_TABLE_ROWS) r = PV_SKY_TABLE_ROWS - 1;
                if (c >= PV_SKY_TABLE_COLS) c = PV_SKY_TABLE_COLS - 1;
                float *cell = &sky->table[r * PV_SKY_TABLE_COLS + c];
                if (value > *cell) *cell = value;
                if (value > sky->max_radiance) sky->max_radiance = value;
            }
    find_peaks(sky);
    return PVACC_OK;
}

double pv_sky_open_diffuse(const pvacc_sky *sky, const double n[3])
{
    double ground_part = sky->ground_radiance * M_PI * 0.5 * (1 - n[2]);
    if (pv_sky_is_piecewise_uniform(sky))
        return (sky->kind == PV_SKY_UNIFORM ? sky->level : 1.0) * M_PI * 0.5 * (1 + n[2]) + ground_part;
    double sum = 0;
    for (size_t i = 0; i < sky->open_node_count; ++i) {
        const pv_direction_node *node = &sky->open_nodes[i];
        double c = n[0] * node->d[0] + n[1] * node->d[1] + n[2] * node->d[2];
        if (c > 0) sum += node->weight * c;
    }
    for (size_t i = 0; i < sky->lower_node_count; ++i) {
        const pv_direction_node *node = &sky->lower_nodes[i];
        double c = n[0] * node->d[0] + n[1] * node->d[1] + n[2] * node->d[2];
        if (c > 0) sum += node->weight * c;
    }
    return sum + ground_part;
}

static pvacc_status new_sky(pvacc_context *context, pv_sky_kind kind, pvacc_sky **out_sky)
{
    *out_sky = NULL;
    pvacc_sky *sky = calloc(1, sizeof *sky);
    if (!sky) return pv_fail(context, PVACC_ERROR_OUT_OF_MEMORY, "sky: out of memory");
    sky->context = context;
    sky->kind = kind;
    sky->level = 1;
    *out_sky = sky;
    return PVACC_OK;
}

static pvacc_status finish(pvacc_sky *sky, pvacc_sky **out_sky)
{
    pvacc_status status = update_derived(sky);
    if (status != PVACC_OK) {
        pvacc_sky_destroy(sky);
        *out_sky = NULL;
    }
    return status;
}

static void direction_from_angles(double altitude_deg, double azimuth_deg, double d[3])
{
    double alt = altitude_deg * M_PI / 180, az = azimuth_deg * M_PI / 180;
    d[0] = cos(alt) * sin(az);
    d[1] = cos(alt) * cos(az);
    d[2] = sin(alt);
}

static pvacc_status check_sun(pvacc_context *context, const char *what, double altitude_deg, double azimuth_deg)
{
    if (!isfinite(altitude_deg) || !isfinite(azimuth_deg))
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "%s: sun altitude %g / azimuth %g is not finite",
                       what, altitude_deg, azimuth_deg);
    if (altitude_deg < 0)
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT,
                       "%s: sun altitude %g deg is below the horizon (the CIE standard covers 0..90 deg)",
                       what, altitude_deg);
    if (altitude_deg > 90)
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "%s: sun altitude %g deg is above 90 deg", what,
                       altitude_deg);
    return PVACC_OK;
}

pvacc_status pvacc_sky_create_uniform(pvacc_context *context, pvacc_sky **out_sky)
{
    if (!context || !out_sky) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_status status = new_sky(context, PV_SKY_UNIFORM, out_sky);
    return status != PVACC_OK ? status : finish(*out_sky, out_sky);
}

pvacc_status pvacc_sky_create_moon_spencer(pvacc_context *context, pvacc_sky **out_sky)
{
    if (!context || !out_sky) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_status status = new_sky(context, PV_SKY_MOON_SPENCER, out_sky);
    return status != PVACC_OK ? status : finish(*out_sky, out_sky);
}

pvacc_status pvacc_sky_create_cie(pvacc_context *context, int cie_type, double sun_altitude_deg,
                                  double sun_azimuth_deg, pvacc_sky **out_sky)
{
    if (!context || !out_sky) return PVACC_ERROR_INVALID_ARGUMENT;
    *out_sky = NULL;
    if (cie_type < 1 || cie_type > 15)
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "CIE sky: unknown sky type %d (valid: 1..15)",
                       cie_type);
    pvacc_status status = check_sun(context, "CIE sky", sun_altitude_deg, sun_azimuth_deg);
    if (status != PVACC_OK) return status;
    status = new_sky(context, PV_SKY_CIE, out_sky);
    if (status != PVACC_OK) return status;
    pvacc_sky *sky = *out_sky;
    const double *p = cie_parameters[cie_type - 1];
    sky->cie_type = cie_type;
    sky->a = p[0], sky->b = p[1], sky->c = p[2], sky->d = p[3], sky->e = p[4];
    direction_from_angles(sun_altitude_deg, sun_azimuth_deg, sky->sun);
    double zs = (90 - sun_altitude_deg) * M_PI / 180;
    sky->cie_exp_horizon = exp(sky->d * M_PI / 2);
    double f_zs = 1 + sky->c * (exp(sky->d * zs) - sky->cie_exp_horizon) + sky->e * cos(zs) * cos(zs);
    double phi0 = 1 + sky->a * exp(sky->b);
    sky->cie_norm = 1 / (f_zs * phi0);
    return finish(sky, out_sky);
}

pvacc_status pvacc_sky_create_tabulated(pvacc_context *context, const float *radiance, uint32_t width,
                                        uint32_t height, pvacc_sky **out_sky)
{
    if (!context || !out_sky) return PVACC_ERROR_INVALID_ARGUMENT;
    *out_sky = NULL;
    if (!radiance || width < 1 || height < 1)
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "tabulated sky: empty map (%u x %u)", width, height);
    if ((uint64_t)width * height > PVACC_MAX_SKY_MAP_TEXELS)
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT,
                       "tabulated sky: map of %u x %u is more than %u texels (PVACC_MAX_SKY_MAP_TEXELS)", width,
                       height, PVACC_MAX_SKY_MAP_TEXELS);
    for (size_t i = 0; i < (size_t)width * height; ++i)
        if (!isfinite(radiance[i]) || radiance[i] < 0)
            return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT,
                           "tabulated sky: pixel (row %zu, column %zu) has radiance %g (must be finite and >= 0)",
                           i / width, i % width, (double)radiance[i]);
    pvacc_status status = new_sky(context, PV_SKY_TABULATED, out_sky);
    if (status != PVACC_OK) return status;
    pvacc_sky *sky = *out_sky;
    sky->map = malloc(sizeof(float) * (size_t)width * height);
    if (!sky->map) {
        pvacc_sky_destroy(sky);
        *out_sky = NULL;
        return pv_fail(context, PVACC_ERROR_OUT_OF_MEMORY, "tabulated sky: out of memory");
    }
    memcpy(sky->map, radiance, sizeof(float) * (size_t)width * height);
    sky->map_width = width;
    sky->map_height = height;
    if (!map_rows_init(sky, NULL)) {
        pvacc_sky_destroy(sky);
        *out_sky = NULL;
        return pv_fail(context, PVACC_ERROR_OUT_OF_MEMORY, "tabulated sky: out of memory");
    }
    /* rows wholly below the horizon: black ground if all are zero */
    sky->map_lower_black = 1;
    for (size_t i = (size_t)((height + 1) / 2) * width; i < (size_t)width * height && sky->map_lower_black; ++i)
        if (radiance[i] != 0) sky->map_lower_black = 0;
    if (height % 2) { /* the middle row straddles the horizon: its lower half too */
        for (size_t i = (size_t)(height / 2) * width; i < (size_t)(height / 2 + 1) * width; ++i)
            if (radiance[i] != 0) sky->map_lower_black = 0;
    }
    status = finish(sky, out_sky);
    if (status == PVACC_OK && (*out_sky)->diffuse_horizontal <= 0) {
        pvacc_sky_destroy(*out_sky);
        *out_sky = NULL;
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT,
                       "tabulated sky: the upper half of the map is black (E_ref = 0, Acc undefined)");
    }
    return status;
}

void pvacc_sky_destroy(pvacc_sky *sky)
{
    if (!sky) return;
    free(sky->map);
    free(sky->map_row_cos);
    free(sky->map_row_of_z);
    pv_azimuth_columns_free(&sky->map_columns);
    free(sky->pixel_patch);
    free(sky->weather_sun_directions);
    free(sky->weather_sun_irradiance);
    free(sky->weather_sun_hours);
    free(sky->weather_sun_order);
    free(sky->patch_shares);
    free(sky->open_nodes);
    free(sky->lower_nodes);
    free(sky);
}

pvacc_status pvacc_sky_set_ground_albedo(pvacc_sky *sky, double albedo)
{
    if (!sky) return PVACC_ERROR_INVALID_ARGUMENT;
    if (!(albedo >= 0 && albedo <= 1))
        return pv_fail(sky->context, PVACC_ERROR_INVALID_ARGUMENT, "ground albedo %g is outside [0, 1]", albedo);
    if (sky->kind == PV_SKY_TABULATED && albedo != 0)
        return pv_fail(sky->context, PVACC_ERROR_INVALID_ARGUMENT,
                       "ground albedo: a tabulated sky carries its own ground (its lower half)");
    sky->albedo = albedo;
    return update_derived(sky);
}

pvacc_status pvacc_sky_set_sun_beam(pvacc_sky *sky, double sun_altitude_deg, double sun_azimuth_deg,
                                    double direct_normal_over_diffuse_horizontal)
{
    if (!sky) return PVACC_ERROR_INVALID_ARGUMENT;
    if (sky->weather_sun_directions || sky->kind == PV_SKY_PEREZ)
        return pv_fail(sky->context, PVACC_ERROR_INVALID_ARGUMENT,
                       "sun beam: a Perez or weather sky carries its own sun (DNI)");
    double ratio = direct_normal_over_diffuse_horizontal;
    if (!(ratio >= 0) || !isfinite(ratio))
        return pv_fail(sky->context, PVACC_ERROR_INVALID_ARGUMENT,
                       "sun beam: direct normal / diffuse horizontal ratio %g must be finite and >= 0", ratio);
    if (ratio == 0) {
        memset(&sky->beam, 0, sizeof sky->beam);
        return update_derived(sky);
    }
    pvacc_status status = check_sun(sky->context, "sun beam", sun_altitude_deg, sun_azimuth_deg);
    if (status != PVACC_OK) return status;
    sky->beam.enabled = 1;
    direction_from_angles(sun_altitude_deg, sun_azimuth_deg, sky->beam.direction);
    /* diffuse_horizontal does not depend on the beam: it is already known. */
    sky->beam.normal_irradiance = ratio * sky->diffuse_horizontal;
    return update_derived(sky);
}

double pvacc_sky_radiance(const pvacc_sky *sky, double x, double y, double z)
{
    if (!sky) return NAN;
    double length = sqrt(x * x + y * y + z * z);
    if (!(length > 0)) return NAN;
    double d[3] = {x / length, y / length, z / length};
    return pv_sky_radiance(sky, d);
}

double pvacc_sky_reference_irradiance(const pvacc_sky *sky) { return sky ? sky->reference : NAN; }

double pvacc_sky_open_accessibility(const pvacc_sky *sky, double nx, double ny, double nz)
{
    if (!sky) return NAN;
    double length = sqrt(nx * nx + ny * ny + nz * nz);
    if (!(length > 0)) return NAN;
    double n[3] = {nx / length, ny / length, nz / length};
    return (pv_sky_open_diffuse(sky, n) + pv_suns_open(&sky->suns, n)) / sky->reference;
}

pvacc_status pvacc_sky_create_perez(pvacc_context *context, double sun_altitude_deg, double sun_azimuth_deg,
                                    double dhi, double dni, int day_of_year, pvacc_sky **out_sky)
{
    if (!context || !out_sky) return PVACC_ERROR_INVALID_ARGUMENT;
    *out_sky = NULL;
    if (!isfinite(sun_altitude_deg) || !isfinite(sun_azimuth_deg) || fabs(sun_altitude_deg) > 90)
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT,
                       "Perez sky: sun altitude %g / azimuth %g deg (altitude must be in -90..90)", sun_altitude_deg,
                       sun_azimuth_deg);
    if (!(dhi >= 0 && dhi <= PVACC_MAX_IRRADIANCE) || !(dni >= 0 && dni <= PVACC_MAX_IRRADIANCE))
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT,
                       "Perez sky: DHI %g and DNI %g must be in 0..%g W/m2 (PVACC_MAX_IRRADIANCE)", dhi, dni,
                       PVACC_MAX_IRRADIANCE);
    if (day_of_year < 1 || day_of_year > 366)
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "Perez sky: day of the year %d is not in 1..366",
                       day_of_year);
    const int sun_up = sun_altitude_deg > 0;
    if (!(dhi > 0) && !(sun_up && dni > 0))
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT,
                       "Perez sky: no light (DHI %g, DNI %g, sun altitude %g deg): Acc is undefined", dhi, dni,
                       sun_altitude_deg);
    pvacc_status status = new_sky(context, PV_SKY_UNIFORM, out_sky);
    if (status != PVACC_OK) return status;
    pvacc_sky *sky = *out_sky;
    sky->level = dhi / M_PI; /* the fallback: a uniform sky of horizontal irradiance DHI */
    if (sun_up && dhi > 0) {
        sky->kind = PV_SKY_PEREZ;
        direction_from_angles(sun_altitude_deg, sun_azimuth_deg, sky->sun);
        pv_perez_parameters((90 - sun_altitude_deg) * M_PI / 180, dhi, dni, day_of_year, &sky->perez);
        sky->perez_scale = 1;
        double horizontal = pv_perez_horizontal(&sky->perez, sky->sun); /* of lv itself */
        sky->perez_horizontal = horizontal;
        if (horizontal > 0 && isfinite(horizontal))
            sky->perez_scale = dhi / horizontal;
        else
            sky->kind = PV_SKY_UNIFORM;
    }
    if (sun_up && dni > 0) {
        sky->beam.enabled = 1;
        direction_from_angles(sun_altitude_deg, sun_azimuth_deg, sky->beam.direction);
        sky->beam.normal_irradiance = dni;
    }
    return finish(sky, out_sky);
}

/* The weather suns' order by clock hour (pv_sun_set.by_clock_hour): a
 * counting sort of their hours mod 24 (the clock hour, as a period starts at
 * a midnight), stable, so that each group keeps time order. */
static int group_by_clock_hour(pvacc_sky *sky)
{
    pv_sun_set *suns = &sky->suns;
    sky->weather_sun_order = malloc(suns->count * sizeof(uint32_t));
    if (!sky->weather_sun_order) return 0;
    uint32_t start[24] = {0};
    for (uint32_t k = 0; k < suns->count; ++k) suns->clock_hour_end[suns->hours[k] % 24]++;
    for (uint32_t h = 0, end = 0; h < 24; ++h) start[h] = end, end += suns->clock_hour_end[h], suns->clock_hour_end[h] = end;
    for (uint32_t k = 0; k < suns->count; ++k) sky->weather_sun_order[start[suns->hours[k] % 24]++] = k;
    suns->by_clock_hour = sky->weather_sun_order;
    return 1;
}

pvacc_status pv_sky_adopt_cumulative(pvacc_context *context, float *map, uint32_t width, uint32_t height,
                                     uint32_t sun_count, double *sun_directions, double *sun_irradiance,
                                     uint32_t *sun_hours, float *patch_shares, uint32_t patch_count,
                                     uint32_t share_hours, int16_t *pixel_patch, double *row_cos,
                                     pvacc_sky **out_sky)
{
    pvacc_status status = new_sky(context, PV_SKY_TABULATED, out_sky);
    if (status != PVACC_OK) {
        free(map), free(sun_directions), free(sun_irradiance), free(sun_hours), free(patch_shares);
        free(pixel_patch), free(row_cos);
        return status;
    }
    pvacc_sky *sky = *out_sky;
    sky->map = map;
    sky->map_width = width;
    sky->map_height = height;
    sky->pixel_patch = pixel_patch;
    if (!map_rows_init(sky, row_cos)) {
        free(sun_directions), free(sun_irradiance), free(sun_hours), free(patch_shares);
        pvacc_sky_destroy(sky);
        *out_sky = NULL;
        return pv_fail(context, PVACC_ERROR_OUT_OF_MEMORY, "weather sky: out of memory");
    }
    sky->map_lower_black = 1;
    for (size_t i = (size_t)(height / 2) * width; i < (size_t)width * height && sky->map_lower_black; ++i)
        if (map[i] != 0) sky->map_lower_black = 0;
    sky->weather_sun_directions = sun_directions;
    sky->weather_sun_irradiance = sun_irradiance;
    sky->weather_sun_hours = sun_hours;
    sky->suns.count = sun_count;
    sky->suns.directions = sun_directions;
    sky->suns.irradiance = sun_irradiance;
    sky->suns.hours = sun_hours;
    if (sun_count && !group_by_clock_hour(sky)) {
        free(patch_shares);
        pvacc_sky_destroy(sky);
        *out_sky = NULL;
        return pv_fail(context, PVACC_ERROR_OUT_OF_MEMORY, "weather sky: out of memory");
    }
    sky->patch_shares = patch_shares;
    sky->patch_count = patch_count;
    sky->share_hours = share_hours;
    status = finish(sky, out_sky);
    if (status == PVACC_OK && !((*out_sky)->reference > 0)) {
        pvacc_sky_destroy(*out_sky);
        *out_sky = NULL;
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT,
                       "weather sky: the period has no light (no diffuse and no sun hours): Acc is undefined");
    }
    return status;
}

pvacc_context *pv_sky_context(const pvacc_sky *sky) { return sky->context; }

int pv_sky_cumulative_parts(const pvacc_sky *sky, pv_cumulative_parts *out)
{
    if (!sky->patch_shares || !sky->pixel_patch || sky->kind != PV_SKY_TABULATED) return 0;
    out->map = sky->map;
    out->width = sky->map_width, out->height = sky->map_height;
    out->row_cos = sky->map_row_cos;
    out->pixel_patch = sky->pixel_patch;
    out->suns = &sky->suns;
    out->shares = sky->patch_shares;
    out->patch_count = sky->patch_count, out->share_hours = sky->share_hours;
    return 1;
}

const float *pv_sky_patch_shares(const pvacc_sky *sky, uint32_t *patch_count, uint32_t *share_hours)
{
    *patch_count = sky->patch_count;
    *share_hours = sky->share_hours;
    return sky->patch_shares;
}

double pv_sky_diffuse_horizontal(const pvacc_sky *sky) { return sky->diffuse_horizontal; }
