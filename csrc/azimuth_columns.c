/* azimuth_columns.c - the tables behind pv_azimuth_column. */
#include "azimuth_columns.h"

#include <math.h>
#include <stdlib.h>

/* Eight bins a column: the walk from a bin's start takes a step or two. */
#define PV_BINS_PER_COLUMN 8

int pv_azimuth_columns_init(pv_azimuth_columns *columns, uint32_t width)
{
    columns->columns = width;
    columns->bins = PV_BINS_PER_COLUMN * width;
    columns->edge = malloc(sizeof(double) * 2 * ((size_t)width + 1));
    columns->start = malloc(sizeof(uint32_t) * ((size_t)columns->bins + 1));
    if (!columns->edge || !columns->start) return 0;
    for (uint32_t c = 0; c <= width; ++c) {
        double theta = 2 * M_PI * c / width;
        columns->edge[2 * c] = sin(theta), columns->edge[2 * c + 1] = cos(theta);
    }
    for (uint32_t b = 0; b <= columns->bins; ++b) {
        /* the bin's lowest azimuth: invert the diamond angle of its lower edge */
        double p = 4.0 * b / columns->bins;
        int quadrant = p >= 4 ? 3 : (int)p;
        double t = p - quadrant, x, y;
        switch (quadrant) {
        case 0: x = t, y = 1 - t; break;
        case 1: x = 1 - t, y = -t; break;
        case 2: x = -t, y = -(1 - t); break;
        default: x = -(1 - t), y = t; break;
        }
        double azimuth = atan2(x, y);
        if (azimuth < 0 || (quadrant == 3 && azimuth == 0)) azimuth += 2 * M_PI; /* p = 4: a full turn */
        /* a column's margin below: the walk goes up, never down */
        double c = floor(azimuth / (2 * M_PI) * width) - 1;
        columns->start[b] = c < 0 ? 0 : c > width - 1 ? width - 1 : (uint32_t)c;
    }
    return 1;
}

void pv_azimuth_columns_free(pv_azimuth_columns *columns)
{
    free(columns->edge);
    free(columns->start);
    columns->edge = NULL, columns->start = NULL;
}
