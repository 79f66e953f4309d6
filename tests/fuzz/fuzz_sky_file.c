/* fuzz_sky_file.c - the weather sky file reader (pvacc_sky_read_weather) on
 * arbitrary files (the input, written to a temporary file): refused, or a sky
 * whose queries are finite and which writes back to the same bytes. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "pvacc_weather.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static pvacc_context *ctx;
    static char path[64], again[80];
    if (!ctx && pvacc_context_create(&ctx) != PVACC_OK) return 0;
    if (!path[0]) {
        snprintf(path, sizeof path, "/tmp/pvacc_fuzz_sky_%d.bin", (int)getpid());
        snprintf(again, sizeof again, "%s.again", path);
    }
    FILE *f = fopen(path, "wb");
    if (!f) return 0;
    fwrite(data, 1, size, f);
    fclose(f);
    pvacc_sky *sky;
    if (pvacc_sky_read_weather(ctx, path, &sky) != PVACC_OK) return 0;
    pvacc_weather_sky_info info;
    if (pvacc_sky_get_weather_info(sky, &info) != PVACC_OK) abort();
    double e = pvacc_sky_reference_irradiance(sky), l = pvacc_sky_radiance(sky, 0.3, -0.2, 0.9);
    double open = pvacc_sky_open_accessibility(sky, 0, 1, 0.2);
    if (!(e > 0) || l != l || l < 0 || open != open) abort();
    /* what was read writes back to the same bytes */
    if (pvacc_sky_write_weather(sky, again) == PVACC_OK) {
        f = fopen(again, "rb");
        uint8_t *back = malloc(size + 1);
        size_t n = f ? fread(back, 1, size + 1, f) : 0;
        if (f) fclose(f);
        if (n != size || memcmp(back, data, size) != 0) abort();
        free(back);
    }
    pvacc_sky_destroy(sky);
    return 0;
}
