/* azimuth_columns.h - the column of an equirectangular map that a direction's
 * azimuth falls in, without atan2 on the per-ray path.
 *
 * Columns are equal slices of azimuth, measured from +y towards +x (the map's
 * convention): column c spans [2 pi c / W, 2 pi (c + 1) / W).  A pseudo-angle
 * (no transcendental call) picks a start column from a table; the exact sign
 * of sin(azimuth - edge) against the stored edges walks it to the right one.
 * When a direction lies within 1e-12 of an edge (or of the pole), the caller's
 * atan2 formula decides instead, so the column is always the one that formula
 * gives, bit for bit. */
#ifndef PVACC_AZIMUTH_COLUMNS_H
#define PVACC_AZIMUTH_COLUMNS_H

#include <stdint.h>

typedef struct pv_azimuth_columns {
    uint32_t columns;     /* W */
    uint32_t bins;        /* pseudo-angle bins over [0, 4) */
    double *edge;         /* 2 (W + 1): sin and cos of column c's lower edge */
    uint32_t *start;      /* bins + 1: a column at or below any direction in the bin */
} pv_azimuth_columns;

/* Returns 0 when out of memory (the struct is then left freeable). */
int pv_azimuth_columns_init(pv_azimuth_columns *columns, uint32_t width);
void pv_azimuth_columns_free(pv_azimuth_columns *columns);

/* The column of (x, y), or UINT32_MAX when (x, y) is too near an edge or the
 * pole to decide without atan2. */
static inline uint32_t pv_azimuth_column(const pv_azimuth_columns *columns, double x, double y)
{
    const double ax = x < 0 ? -x : x, ay = y < 0 ? -y : y, sum = ax + ay;
    if (!(sum > 1e-9)) return UINT32_MAX;
    /* diamond angle in [0, 4), monotone in azimuth */
    double p;
    if (x >= 0)
        p = y > 0 ? x / sum : 1 + ay / sum;
    else
        p = y < 0 ? 2 + ax / sum : 3 + y / sum;
    uint32_t bin = (uint32_t)(p * (columns->bins * 0.25));
    if (bin > columns->bins) bin = columns->bins;
    uint32_t c = columns->start[bin];
    const double *e = columns->edge;
    const double margin = 1e-12;
    for (;;) {
        if (c + 1 >= columns->columns) break;
        /* r sin(azimuth - edge) for the next column's lower edge */
        double s = x * e[2 * (c + 1) + 1] - y * e[2 * (c + 1)];
        if (s > margin) {
            c++;
            continue;
        }
        if (s > -margin) return UINT32_MAX;
        break;
    }
    /* azimuth >= edge c: the start table's promise, proven here (column 0's
     * edge is also the full turn, which a direction just below it must not pass) */
    double s0 = x * e[2 * c + 1] - y * e[2 * c];
    if (columns->columns > 1 && !(s0 > margin)) return UINT32_MAX;
    return c;
}

#endif
