/* sampling.h - random and low-discrepancy numbers and the direction warps of
 * the estimator.  Everything is a pure function of its inputs (counter-based),
 * so results do not depend on which thread computes which point. */
#ifndef PVACC_SAMPLING_H
#define PVACC_SAMPLING_H

#include <math.h>
#include <stdint.h>

/* A strong 64-bit mixer (splitmix64 finaliser). */
static inline uint64_t pv_mix64(uint64_t x)
{
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

static inline uint64_t pv_hash3(uint64_t a, uint64_t b, uint64_t c)
{
    return pv_mix64(pv_mix64(pv_mix64(a) ^ b) ^ c);
}

/* Uniform double in [0, 1) from the top 53 bits. */
static inline double pv_unit(uint64_t bits) { return (double)(bits >> 11) * 0x1.0p-53; }

/* A standard normal from 64 random bits: Box-Muller on two 53-bit uniforms
 * (the second from the bits mixed once more). */
static inline double pv_standard_normal(uint64_t bits)
{
    double u = 1 - pv_unit(bits), v = pv_unit(pv_mix64(bits)); /* u in (0, 1]: log(u) finite */
    return sqrt(-2 * log(u)) * cos(2 * M_PI * v);
}

static inline uint32_t pv_reverse_bits(uint32_t x)
{
    x = __builtin_bswap32(x); /* the bytes, then the bits within each byte */
    x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
    x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
    return ((x >> 4) & 0x0F0F0F0Fu) | ((x & 0x0F0F0F0Fu) << 4);
}

/* First two Sobol dimensions as 32-bit fractions: van der Corput, and the
 * second dimension from its direction numbers (v_{k+1} = v_k ^ v_k >> 1, the
 * Pascal matrix mod 2). */
/* (The first is i with its bits reversed, which pv_owen_sobol2 folds into
 * its scramble.) */

/* The second dimension with its digits reversed (bit j is the j-th binary
 * digit after the point): digit j is the parity of the set bits k of i with
 * j a submask of k (C(k, j) odd, Lucas), a superset transform over GF(2) of
 * the 5-bit bit positions: five shift-and-xor steps instead of a loop over
 * the bits of i.  tests/c/test_sampling.c checks it against the loop. */
static inline uint32_t pv_sobol1_reversed(uint32_t i)
{
    i ^= (i >> 1) & 0x55555555u;
    i ^= (i >> 2) & 0x33333333u;
    i ^= (i >> 4) & 0x0F0F0F0Fu;
    i ^= (i >> 8) & 0x00FF00FFu;
    i ^= (i >> 16) & 0x0000FFFFu;
    return i;
}

static inline uint32_t pv_sobol1(uint32_t i) { return pv_reverse_bits(pv_sobol1_reversed(i)); }

/* Owen scrambling by a hash-based nested uniform permutation
 * (Laine-Karras construction with the constants of Burley, JCGT 2020), on
 * digit-reversed values (the hash mixes low bits into high ones only, which
 * is how a nested permutation lets coarse digits pick the fine ones). */
static inline uint32_t pv_laine_karras(uint32_t x, uint32_t seed)
{
    x += seed;
    x ^= x * 0x6c50b47cu;
    x ^= x * 0xb82f1e52u;
    x ^= x * 0xc7afe638u;
    x ^= x * 0x8d22f6e6u;
    return x;
}

static inline uint32_t pv_owen_scramble(uint32_t x, uint32_t seed)
{
    return pv_reverse_bits(pv_laine_karras(pv_reverse_bits(x), seed));
}

/* Point i of an Owen-scrambled 2-D Sobol net, in [0, 1)^2: the same as
 * scrambling pv_sobol0(i) and pv_sobol1(i), without reversing their digits
 * twice. */
static inline void pv_owen_sobol2(uint32_t i, uint64_t seed, double *u, double *v)
{
    uint32_t s0 = (uint32_t)seed, s1 = (uint32_t)(seed >> 32);
    /* Each seed is an independent random scramble: replicates are iid nets. */
    *u = pv_reverse_bits(pv_laine_karras(i, s0)) * 0x1.0p-32;
    *v = pv_reverse_bits(pv_laine_karras(pv_sobol1_reversed(i), s1)) * 0x1.0p-32;
}

/* Orthonormal basis (t, b) around unit n (Duff et al., JCGT 2017). */
static inline void pv_basis(const double n[3], double t[3], double b[3])
{
    double sign = copysign(1.0, n[2]);
    double a = -1.0 / (sign + n[2]);
    double c = n[0] * n[1] * a;
    t[0] = 1.0 + sign * n[0] * n[0] * a, t[1] = sign * c, t[2] = -sign * n[0];
    b[0] = c, b[1] = sign + n[1] * n[1] * a, b[2] = -n[1];
}

/* cos and sin of 2 pi v for v in [0, 1): the nearest quarter turn from 4v,
 * then Taylor polynomials in the rest, within pi/4 (to degree 11 and 12:
 * errors below 1e-11).  No range reduction and no call on the per-ray path;
 * twice as accurate as the single-precision sincosf it replaces, in a third
 * of its time. */
static inline void pv_turn_cos_sin(double v, double *c, double *s)
{
    const double x = 4 * v;
    const int quarter = (int)(x + 0.5); /* x >= 0: truncation is floor */
    const double a = (x - quarter) * (M_PI / 2), a2 = a * a;
    const double sn =
        a * (1 + a2 * (-1.0 / 6 + a2 * (1.0 / 120 + a2 * (-1.0 / 5040 + a2 * (1.0 / 362880 + a2 * (-1.0 / 39916800))))));
    const double cs =
        1 + a2 * (-0.5 + a2 * (1.0 / 24 + a2 * (-1.0 / 720 + a2 * (1.0 / 40320 +
                                                                  a2 * (-1.0 / 3628800 + a2 * (1.0 / 479001600))))));
    switch (quarter & 3) { /* the angle is quarter * pi / 2 + a */
    case 0: *c = cs, *s = sn; break;
    case 1: *c = -sn, *s = cs; break;
    case 2: *c = -cs, *s = -sn; break;
    default: *c = sn, *s = -cs; break;
    }
}

/* Cosine-weighted warp: (u, v) -> local direction with density cos/pi;
 * u selects the ring (equal projected solid angle), v the azimuth. */
static inline void pv_cosine_local(double u, double v, double out[3])
{
    double r = sqrt(u), c, s;
    pv_turn_cos_sin(v, &c, &s);
    out[0] = r * c;
    out[1] = r * s;
    out[2] = sqrt(1 - u > 0 ? 1 - u : 0.0); /* not fmax: a call on the per-ray path */
}

static inline void pv_to_world(const double local[3], const double t[3], const double b[3], const double n[3],
                               double out[3])
{
    for (int k = 0; k < 3; ++k) out[k] = local[0] * t[k] + local[1] * b[k] + local[2] * n[k];
}

#endif
