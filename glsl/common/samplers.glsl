#ifndef HVK_SAMPLERS_GLSL
#define HVK_SAMPLERS_GLSL
// Light samplers: where shadow ray s of a pixel ends, from three uniform numbers u in [0, 1).
// SAMPLER (a specialization constant of shadow.comp) picks one; hybrid_vk/reference.py mirrors
// each in float64. The true shadow factor is the blocked fraction of the light's visible cap;
// only `cone` estimates it without bias.
#define SAMPLER_VOLUME 0u   // uniform in the ball (the thesis's rule): biased
#define SAMPLER_SURFACE 1u  // uniform on the whole sphere, far side included: biased
#define SAMPLER_CONE 2u     // uniform over the cone the light subtends at o: unbiased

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
// within the cone of half-angle asin(r / d), ended where it first meets the sphere. 1 - cos of the
// cone is taken as s^2 / (1 + sqrt(1 - s^2)), which stays accurate for tiny or distant lights.
// From inside the light there is no cone: the ball's rule stands in.
vec3 sample_cone(vec3 u, vec3 o, vec3 centre, float radius) {
    vec3 oc = centre - o;
    float d2 = dot(oc, oc);
    float sin2_max = radius * radius / d2;
    if (!(sin2_max < 1.0)) return sample_ball(u, centre, radius);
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

vec3 light_sample(vec3 u, vec3 o, vec3 centre, float radius) {
    if (SAMPLER == SAMPLER_CONE) return sample_cone(u, o, centre, radius);
    if (SAMPLER == SAMPLER_SURFACE) return sample_sphere_surface(u, centre, radius);
    return sample_ball(u, centre, radius);
}
#endif
