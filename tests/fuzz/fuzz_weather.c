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
        pvacc_weather_destroy(w);
    }
    return 0;
}
