/* fuzz_weather.c - the EPW reader on arbitrary files (the input, written to a
 * temporary file) and the sun's position on arbitrary dates and places. */
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include "fuzz_input.h"
#include "pvacc_weather.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static pvacc_context *ctx;
    static char path[64];
    if (!ctx && pvacc_context_create(&ctx) != PVACC_OK) return 0;
    if (!path[0]) snprintf(path, sizeof path, "/tmp/pvacc_fuzz_weather_%d.epw", (int)getpid());
    fuzz_input in = {data, size};
    int year = 1900 + fuzz_u8(&in) % 210, month = fuzz_u8(&in) % 14, day = fuzz_u8(&in) % 33;
    double hour = fuzz_coordinate(&in, 0) * 4 + 12, lat = fuzz_coordinate(&in, in.size & 1) * 25;
    double lon = fuzz_coordinate(&in, in.size & 2) * 50, altitude, azimuth;
    pvacc_sun_position(year, month, day, hour, lat, lon, &altitude, &azimuth);
    /* one hour's Perez sky at arbitrary (often absurd) inputs: refused or finite */
    pvacc_sky *perez;
    double sky_alt = fuzz_coordinate(&in, 0) * 30, dhi = fuzz_coordinate(&in, 1) * 300;
    double dni = fuzz_coordinate(&in, 2) * 900;
    if (pvacc_sky_create_perez(ctx, sky_alt, azimuth, dhi, dni, 1 + fuzz_u8(&in) % 366, &perez) == PVACC_OK) {
        double e = pvacc_sky_reference_irradiance(perez);
        if (!(e > 0) || e != e) abort();
        pvacc_sky_radiance(perez, 0.3, -0.2, 0.9);
        pvacc_sky_destroy(perez);
    }
    FILE *f = fopen(path, "wb");
    if (!f) return 0;
    fwrite(in.data, 1, in.size, f);
    fclose(f);
    pvacc_weather *w;
    if (pvacc_weather_read_epw(ctx, path, &w) == PVACC_OK) {
        pvacc_weather_info info;
        pvacc_weather_get_info(w, &info);
        double *ghi = malloc(sizeof *ghi * (info.hour_count + 1));
        int32_t *hours = malloc(sizeof *hours * (info.hour_count + 1));
        pvacc_weather_get_hours(w, NULL, NULL, NULL, hours, ghi, NULL, NULL);
        free(ghi), free(hours);
        /* a few of its hours as one sky (cheap: 3 hours at most) */
        pvacc_weather_sky_options options;
        pvacc_weather_sky_options_init(&options);
        pvacc_sky *sky;
        uint32_t first = info.hour_count ? fuzz_u8(&in) % info.hour_count : 0;
        if (pvacc_sky_create_weather(ctx, w, first, 1 + fuzz_u8(&in) % 3, &options, &sky) == PVACC_OK) {
            pvacc_weather_sky_info sky_info;
            pvacc_sky_get_weather_info(sky, &sky_info);
            float *shares = malloc(sizeof *shares * (sky_info.patch_count + 1) * sky_info.hour_count);
            uint32_t *sun_hours = malloc(sizeof *sun_hours * (sky_info.sun_count + 1));
            pvacc_sky_get_patch_shares(sky, shares);
            pvacc_sky_get_sun_hours(sky, sun_hours);
            free(shares), free(sun_hours);
            pvacc_sky_destroy(sky);
        }
        pvacc_weather_destroy(w);
    }
    return 0;
}
