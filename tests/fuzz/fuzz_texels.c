/* fuzz_texels.c - the texel functions (rasterize, extra samples, fragments,
 * dilate) on arbitrary UV layouts and small images. */
#include <stdlib.h>

#include "fuzz_input.h"
#include "pvacc_texels.h"

enum { MAX_SIDE = 24, MAX_TRIANGLES = 16 };

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_input in = {data, size};
    const uint8_t mode = fuzz_u8(&in);
    const int raw = mode & 1;
    uint32_t width = fuzz_u8(&in) % (MAX_SIDE + 1), height = fuzz_u8(&in) % (MAX_SIDE + 1);
    uint32_t nt = fuzz_u8(&in) % (MAX_TRIANGLES + 1);
    float uvs[6 * MAX_TRIANGLES];
    for (uint32_t k = 0; k < 6 * nt; ++k)
        uvs[k] = raw ? fuzz_f32(&in) : (float)(((int)fuzz_u8(&in) - 64) / 128.0);
    size_t texels = (size_t)width * height;
    int32_t *owner = malloc(sizeof *owner * (texels ? texels : 1));
    float *bary = malloc(sizeof *bary * 3 * (texels ? texels : 1));
    for (size_t k = 0; k < texels; ++k) owner[k] = -1;
    pvacc_texel_overlap overlap;
    if (pvacc_texels_rasterize(width, height, nt ? uvs : NULL, nt, owner, (mode & 2) ? NULL : bary, &overlap) ==
        PVACC_OK) {
        uint32_t groups[MAX_TRIANGLES], group_count = 1 + fuzz_u8(&in) % MAX_TRIANGLES;
        for (uint32_t t = 0; t < nt; ++t) groups[t] = fuzz_u8(&in) % (group_count + 1); /* +1: out of range */
        uint32_t group_texels[MAX_TRIANGLES], extra_triangle[MAX_TRIANGLES], extra_texel[MAX_TRIANGLES];
        float extra_bary[3 * MAX_TRIANGLES];
        size_t extra = 0;
        int own_groups = mode & 4;
        pvacc_texels_extra_samples(width, height, uvs, nt, own_groups ? NULL : groups,
                                   own_groups ? nt : group_count, owner, group_texels, extra_triangle, extra_bary,
                                   extra_texel, &extra);
    }
    pvacc_texel_fragments *fragments;
    if (pvacc_texels_fragments_create(width, height, nt ? uvs : NULL, nt, &fragments) == PVACC_OK) {
        pvacc_texel_fragments_info info;
        pvacc_texels_fragments_get_info(fragments, &info);
        if (info.fragment_count < 100000 && info.vertex_count < 1000000) {
            size_t f = info.fragment_count, v = info.vertex_count;
            uint32_t *texel = malloc(sizeof *texel * (f + 1)), *triangle = malloc(sizeof *triangle * (f + 1));
            double *fraction = malloc(sizeof *fraction * (f + 1)), *corners = malloc(sizeof *corners * 3 * (v + 1));
            uint64_t *first = malloc(sizeof *first * (f + 1));
            pvacc_texels_fragments_get(fragments, texel, triangle, fraction, first, corners);
            free(texel), free(triangle), free(fraction), free(corners), free(first);
        }
        pvacc_texels_fragments_destroy(fragments);
    }
    uint32_t channels = fuzz_u8(&in) % 5, margin = fuzz_u8(&in) % 6;
    float *pixels = malloc(sizeof *pixels * (texels * channels + 1));
    uint8_t *mask = malloc(texels + 1);
    for (size_t k = 0; k < texels; ++k) mask[k] = owner[k] >= 0 || (fuzz_u8(&in) & 1);
    for (size_t k = 0; k < texels * channels; ++k) pixels[k] = (float)k;
    pvacc_texels_dilate(width, height, channels, pixels, mask, margin);
    free(pixels), free(mask), free(owner), free(bary);
    return 0;
}
