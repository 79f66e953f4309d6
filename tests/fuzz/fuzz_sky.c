/* fuzz_sky.c - every sky constructor, albedo and sun beam, and the sky's
 * queries (radiance, reference and open irradiance) on arbitrary values. */
#include "fuzz_input.h"
#include "pvacc.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_input in = {data, size};
    static pvacc_context *ctx; /* one Embree device for the whole run */
    if (!ctx && pvacc_context_create(&ctx) != PVACC_OK) return 0;
    const int raw = fuzz_u8(&in) & 1;
    pvacc_sky *sky = NULL;
    switch (fuzz_u8(&in) % 4) {
    case 0:
        pvacc_sky_create_uniform(ctx, &sky);
        break;
    case 1: {
        int type = (int)fuzz_u32(&in);
        if (!raw) type = type % 17;
        double altitude = raw ? fuzz_f64(&in) : fuzz_u8(&in) * 0.375 - 2, azimuth = fuzz_coordinate(&in, raw) * 90;
        pvacc_sky_create_cie(ctx, type, altitude, azimuth, &sky);
        break;
    }
    case 2:
        pvacc_sky_create_moon_spencer(ctx, &sky);
        break;
    default: {
        uint32_t w = fuzz_u8(&in) % 9, h = fuzz_u8(&in) % 9;
        float map[64];
        for (uint32_t k = 0; k < w * h; ++k) map[k] = raw ? fuzz_f32(&in) : fuzz_u8(&in) / 16.0f;
        pvacc_sky_create_tabulated(ctx, w * h ? map : NULL, w, h, &sky);
    }
    }
    if (!sky) {
        return 0;
    }
    pvacc_sky_set_ground_albedo(sky, raw ? fuzz_f64(&in) : fuzz_u8(&in) / 200.0);
    if (fuzz_u8(&in) & 1) {
        double altitude = raw ? fuzz_f64(&in) : fuzz_u8(&in) * 0.375 - 2, azimuth = fuzz_coordinate(&in, raw) * 90;
        double ratio = raw ? fuzz_f64(&in) : fuzz_u8(&in) / 8.0;
        pvacc_sky_set_sun_beam(sky, altitude, azimuth, ratio);
    }
    volatile double sink = pvacc_sky_reference_irradiance(sky);
    for (int k = 0; k < 4; ++k) {
        double x = fuzz_coordinate(&in, raw), y = fuzz_coordinate(&in, raw), z = fuzz_coordinate(&in, raw);
        sink += pvacc_sky_radiance(sky, x, y, z);
        sink += pvacc_sky_open_accessibility(sky, x, y, z);
    }
    (void)sink;
    pvacc_sky_destroy(sky);
    return 0;
}
