#ifndef HVK_SAMPLERS_GLSL
#define HVK_SAMPLERS_GLSL
// Light samplers: where shadow ray s of pixel px ends on the light. SAMPLER (a specialization
// constant of shadow.comp) picks one; hybrid_vk/references/mirror.py mirrors each in float64. The true
// shadow factor is the blocked fraction of the light's visible cap (the cone it subtends at o):
// the three cone samplers estimate it without bias; volume, surface and thesis are biased.
#include "spec.glsl"
#include "rng.glsl"
#define SAMPLER_VOLUME HVK_SAMPLER_VOLUME          // uniform in the ball, per pixel
#define SAMPLER_SURFACE HVK_SAMPLER_SURFACE        // uniform on the whole sphere, far side included
#define SAMPLER_CONE HVK_SAMPLER_CONE              // uniform over the cone the light subtends at o
#define SAMPLER_THESIS HVK_SAMPLER_THESIS          // the thesis's one table of 1024 points, the same for every pixel
#define SAMPLER_STRATIFIED HVK_SAMPLER_STRATIFIED  // cone, jittered over STRATA_X x (SPP / STRATA_X) strata
#define SAMPLER_SOBOL HVK_SAMPLER_SOBOL            // cone, 2-D Sobol points with per-pixel Owen scrambling

vec3 sample_ball(vec3 u, vec3 centre, float radius) {
    float z = 1.0 - 2.0 * u.y;
    float s = sqrt(max(0.0, 1.0 - z * z));
    float phi = 6.283185307179586 * u.z;
    return centre + (radius * pow(u.x, 1.0 / 3.0)) * vec3(s * cos(phi), s * sin(phi), z);
}

vec3 sample_sphere_surface(vec3 u, vec3 centre, float radius) {
    float z = 1.0 - 2.0 * u.y;
    float s = sqrt(max(0.0, 1.0 - z * z));
    float phi = 6.283185307179586 * u.z;
    return centre + radius * vec3(s * cos(phi), s * sin(phi), z);
}

// Shirley & Wang 1994 (as PBRT samples a sphere from outside): a direction uniform in solid angle
// within the cone of half-angle asin(r / d), ended where it first meets the sphere. u.x picks
// 1 - cos(theta) linearly, u.y the azimuth, so strata in u are strata of equal solid angle.
// 1 - cos of the cone is taken as s^2 / (1 + sqrt(1 - s^2)), which stays accurate for tiny or
// distant lights. From inside the light there is no cone: the ball's rule stands in.
vec3 sample_cone(vec2 u, vec3 o, vec3 centre, float radius, vec3 u_ball) {
    vec3 oc = centre - o;
    float d2 = dot(oc, oc);
    float sin2_max = radius * radius / d2;
    if (!(sin2_max < 1.0)) return sample_ball(u_ball, centre, radius);
    float d = sqrt(d2);
    vec3 w = oc / d;
    float one_minus_cos = u.x * (sin2_max / (1.0 + sqrt(1.0 - sin2_max)));
    float cos_t = 1.0 - one_minus_cos;
    float sin_t = sqrt(max(0.0, one_minus_cos * (2.0 - one_minus_cos)));
    float phi = 6.283185307179586 * u.y;
    // Orthonormal basis around w without a division by zero (Duff et al. 2017).
    float sgn = w.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (sgn + w.z);
    float b = w.x * w.y * a;
    vec3 t1 = vec3(1.0 + sgn * w.x * w.x * a, sgn * b, -sgn * w.x);
    vec3 t2 = vec3(b, sgn + w.y * w.y * a, -w.y);
    vec3 dir = (sin_t * cos(phi)) * t1 + (sin_t * sin(phi)) * t2 + cos_t * w;
    float t = d * cos_t - sqrt(max(0.0, radius * radius - d2 * sin_t * sin_t));  // the near hit
    return o + t * dir;
}

// The thesis's table (its section on shadow rays): 1024 vectors uniform in [-1, 1]^3, scaled back
// onto the unit sphere where longer than 1, made once and read at the same entry by every pixel.
// It is a function of the seed alone, so it is computed here instead of stored.
vec3 thesis_point(uint s, uint seed, vec3 centre, float radius) {
    vec3 v = 2.0 * unit_floats(pcg4d(uvec4(s & (HVK_THESIS_TABLE - 1u), 0x7ab1eu, 0u, seed))) - 1.0;
    float len2 = dot(v, v);
    if (len2 > 1.0) v *= inversesqrt(len2);
    return centre + radius * v;
}

// Owen scrambling of a 32-bit fraction by hashing (Burley 2020, "Practical Hash-based Owen
// Scrambling", with Vegdahl's 2021 permutation): each output bit depends only on the bits above
// it, so the scrambled points keep the Sobol net structure of every power-of-two prefix.
uint owen_scramble(uint x, uint seed) {
    x = bitfieldReverse(x);
    x ^= x * 0x3d20adeau;
    x += seed;
    x *= (seed >> 16u) | 1u;
    x ^= x * 0x05526c56u;
    x ^= x * 0x53a22864u;
    return bitfieldReverse(x);
}

// Sobol point s in 2-D: dimension 0 is the bit-reversed index (van der Corput), dimension 1 has
// direction numbers v0 = 2^31, v(k+1) = vk ^ (vk >> 1). No index shuffle: with one 2-D pair per
// ray none is needed, and it keeps every prefix of 2^k points a (0, k, 2)-net (adaptive sampling
// relies on that).
uint sobol_dim1(uint s) {
    // A fixed trip count (s < 2^16: the host caps spp at HVK_MAX_SPP = 65536) lets Mesa unroll the loop, so
    // it adds nothing to lavapipe's per-invocation loop-iteration cap (see ranges.glsl).
    uint r = 0u, v = 0x80000000u;
    for (uint k = 0u; k < 16u; ++k) {
        if (((s >> k) & 1u) != 0u) r ^= v;
        v ^= v >> 1u;
    }
    return r;
}

// Which stratum sample s jitters in. For a power-of-two SPP the strata are visited in the order of
// the first SPP Sobol points, one per stratum (they form a (0, m, 2)-net and the strata are its
// elementary boxes), so that every prefix of 2^k samples is spread over the light as well:
// adaptive sampling's first round sees the whole cone. Otherwise row by row.
uint top_bits(uint x, uint n) { return n == 1u ? 0u : x >> (32u - uint(findMSB(n))); }  // floor(x / 2^32 * n), n = 2^k

uvec2 stratum(uint s) {
    uint ny = SPP / STRATA_X;
    if ((SPP & (SPP - 1u)) != 0u) return uvec2(s % STRATA_X, s / STRATA_X);
    return uvec2(top_bits(bitfieldReverse(s), STRATA_X), top_bits(sobol_dim1(s), ny));
}

vec2 fraction24(uvec2 x) { return vec2(x >> 8u) * (1.0 / 16777216.0); }  // top 24 bits, exact in float32

vec3 light_point(uvec2 px, uint s, uint seed, vec3 o, vec3 centre, float radius) {
    if (SAMPLER == SAMPLER_THESIS) return thesis_point(s, seed, centre, radius);
    vec3 u = unit_floats(pcg4d(uvec4(px, s, seed)));
    if (SAMPLER == SAMPLER_VOLUME) return sample_ball(u, centre, radius);
    if (SAMPLER == SAMPLER_SURFACE) return sample_sphere_surface(u, centre, radius);
    vec2 c = u.xy;
    if (SAMPLER == SAMPLER_STRATIFIED) {
        c = (vec2(stratum(s)) + u.xy) / vec2(STRATA_X, SPP / STRATA_X);
    } else if (SAMPLER == SAMPLER_SOBOL) {
        uvec4 scramble = pcg4d(uvec4(px, 0x50b01u, seed));  // per pixel, per dimension
        c = fraction24(uvec2(owen_scramble(bitfieldReverse(s), scramble.x), owen_scramble(sobol_dim1(s), scramble.y)));
    }
    return sample_cone(c, o, centre, radius, u);
}
#endif
