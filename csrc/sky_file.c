/* sky_file.c - a weather period's sky written to a file and read back, so
 * that a later bake on the same period skips building it.  The file is the
 * sky's arrays after a small header (magic, format version, byte order); every
 * value is checked on reading, since a cache file may be stale or damaged. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sky.h"

#define PV_SKY_FILE_MAGIC "PVACC-WEATHER-SKY"
#define PV_SKY_FILE_VERSION 1u
#define PV_SKY_FILE_BYTE_ORDER 0x01020304u

typedef struct pv_sky_file_header {
    char magic[24];
    uint32_t version, byte_order;
    uint32_t width, height, sun_count, patch_count, share_hours, reserved;
} pv_sky_file_header;

static int put(FILE *f, const void *data, size_t size, size_t count)
{
    return count == 0 || fwrite(data, size, count, f) == count;
}

pvacc_status pvacc_sky_write_weather(const pvacc_sky *sky, const char *path)
{
    if (!sky || !path) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_context *context = pv_sky_context(sky);
    pv_cumulative_parts parts;
    if (!pv_sky_cumulative_parts(sky, &parts))
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "sky file %s: only a weather sky can be written", path);
    FILE *f = fopen(path, "wb");
    if (!f) return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "sky file %s: cannot be created", path);
    pv_sky_file_header h;
    memset(&h, 0, sizeof h);
    memcpy(h.magic, PV_SKY_FILE_MAGIC, sizeof PV_SKY_FILE_MAGIC);
    h.version = PV_SKY_FILE_VERSION, h.byte_order = PV_SKY_FILE_BYTE_ORDER;
    h.width = parts.width, h.height = parts.height, h.sun_count = parts.suns->count;
    h.patch_count = parts.patch_count, h.share_hours = parts.share_hours;
    const size_t pixels = (size_t)parts.width * parts.height, n = parts.suns->count;
    int ok = put(f, &h, sizeof h, 1) && put(f, parts.row_cos, sizeof(double), parts.height + 1) &&
             put(f, parts.map, sizeof(float), pixels) &&
             put(f, parts.pixel_patch, sizeof(int16_t), (size_t)parts.height / 2 * parts.width) &&
             put(f, parts.suns->directions, sizeof(double), 3 * n) && put(f, parts.suns->irradiance, sizeof(double), n) &&
             put(f, parts.suns->hours, sizeof(uint32_t), n) &&
             put(f, parts.shares, sizeof(float), (size_t)(parts.patch_count + 1) * parts.share_hours);
    if (fclose(f) != 0) ok = 0;
    if (!ok) {
        remove(path);
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "sky file %s: could not be written (disk full?)", path);
    }
    return PVACC_OK;
}

/* Reads count items into a new array; NULL (and *ok = 0) if the file ends first. */
static void *take(FILE *f, size_t size, size_t count, int *ok)
{
    void *data = malloc(count ? size * count : 1);
    if (!data || (count && fread(data, size, count, f) != count)) {
        free(data);
        *ok = 0;
        return NULL;
    }
    return data;
}

pvacc_status pvacc_sky_read_weather(pvacc_context *context, const char *path, pvacc_sky **out_sky)
{
    if (!context || !path || !out_sky) return PVACC_ERROR_INVALID_ARGUMENT;
    *out_sky = NULL;
    FILE *f = fopen(path, "rb");
    if (!f) return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "sky file %s: cannot be opened", path);
    pv_sky_file_header h;
    char magic[sizeof h.magic] = PV_SKY_FILE_MAGIC; /* zero-padded */
    const char *fault = NULL;
    if (fread(&h, sizeof h, 1, f) != 1 || memcmp(h.magic, magic, sizeof magic) != 0)
        fault = "not a pvacc weather sky";
    else if (h.byte_order != PV_SKY_FILE_BYTE_ORDER)
        fault = "written on a machine of another byte order";
    else if (h.version != PV_SKY_FILE_VERSION)
        fault = "of another format version";
    else if (h.width < 1 || h.height < 2 || h.height % 2 || (uint64_t)h.width * h.height > PVACC_MAX_SKY_MAP_TEXELS ||
             h.patch_count != PVACC_SKY_PATCHES || h.share_hours < 1 || h.share_hours > 1000000 ||
             h.sun_count > h.share_hours || h.reserved != 0)
        fault = "its sizes are out of range";
    if (fault) {
        fclose(f);
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "sky file %s: %s", path, fault);
    }
    const size_t pixels = (size_t)h.width * h.height, n = h.sun_count;
    const size_t share_count = (size_t)(h.patch_count + 1) * h.share_hours;
    int ok = 1;
    double *row_cos = take(f, sizeof(double), h.height + 1, &ok);
    float *map = ok ? take(f, sizeof(float), pixels, &ok) : NULL;
    int16_t *pixel_patch = ok ? take(f, sizeof(int16_t), (size_t)h.height / 2 * h.width, &ok) : NULL;
    double *directions = ok ? take(f, sizeof(double), 3 * n, &ok) : NULL;
    double *irradiance = ok ? take(f, sizeof(double), n, &ok) : NULL;
    uint32_t *hours = ok ? take(f, sizeof(uint32_t), n, &ok) : NULL;
    float *shares = ok ? take(f, sizeof(float), share_count, &ok) : NULL;
    if (ok && fgetc(f) != EOF) ok = 0, fault = "longer than its header says";
    fclose(f);
    if (!ok && !fault) fault = "truncated";
    /* every value in range: the rows' edges descending from 1 to -1, radiance finite and >= 0, ... */
    if (!fault && !(row_cos[0] == 1 && row_cos[h.height] == -1)) fault = "its rows do not span the sphere";
    for (uint32_t r = 0; !fault && r < h.height; ++r)
        if (!(row_cos[r + 1] < row_cos[r])) fault = "its rows are not in order";
    for (size_t i = 0; !fault && i < pixels; ++i)
        if (!(map[i] >= 0 && isfinite(map[i]))) fault = "a radiance is negative or not finite";
    for (size_t i = 0; !fault && i < (size_t)h.height / 2 * h.width; ++i)
        if (pixel_patch[i] < 0 || pixel_patch[i] >= (int16_t)h.patch_count) fault = "a pixel's patch is out of range";
    for (size_t k = 0; !fault && k < n; ++k) {
        const double *d = directions + 3 * k;
        if (!(fabs(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - 1) < 1e-9 && d[2] > 0))
            fault = "a sun's direction is not a unit vector above the horizon";
        else if (!(irradiance[k] >= 0 && irradiance[k] <= PVACC_MAX_IRRADIANCE) || hours[k] >= h.share_hours)
            fault = "a sun's irradiance or hour is out of range";
    }
    for (size_t i = 0; !fault && i < share_count; ++i)
        if (!(shares[i] >= 0 && shares[i] <= 1.0001f)) fault = "a patch share is out of range";
    if (fault) {
        free(row_cos), free(map), free(pixel_patch), free(directions), free(irradiance), free(hours), free(shares);
        return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "sky file %s: %s",
                       path, fault);
    }
    return pv_sky_adopt_cumulative(context, map, h.width, h.height, h.sun_count, directions, irradiance, hours, shares,
                                   h.patch_count, h.share_hours, pixel_patch, row_cos, out_sky);
}
