#ifndef HVK_INTERSECT_GLSL
#define HVK_INTERSECT_GLSL
// Ray o + t*d. Comparisons are written so that a NaN anywhere means "miss".

// Moller & Trumbore 1997, the thesis's test. A hit needs 0 < t < tmax.
bool hit_triangle(vec3 o, vec3 d, uint i, float tmax, out float t) {
    vec3 v0 = tri[3u * i].xyz, e1 = tri[3u * i + 1u].xyz, e2 = tri[3u * i + 2u].xyz;
    vec3 p = cross(d, e2);
    float det = dot(e1, p);
    if (det == 0.0) return false;  // parallel or degenerate: exact test, no scale-dependent epsilon
    float inv = 1.0 / det;
    vec3 s = o - v0;
    float u = dot(s, p) * inv;
    if (!(u >= 0.0 && u <= 1.0)) return false;
    vec3 q = cross(s, e1);
    float v = dot(d, q) * inv;
    if (!(v >= 0.0 && u + v <= 1.0)) return false;
    t = dot(e2, q) * inv;
    return t > 0.0 && t < tmax;
}

// Does the part t in [0, tmax] of the ray pass within the object's bounding sphere? (The thesis's
// Listing 7 cull.) The host inflates every radius so rounding here can never cull a real hit.
bool hit_sphere(vec3 o, vec3 d, vec4 sphere, float tmax) {
    vec3 oc = sphere.xyz - o;
    float dd = dot(d, d);
    float tc = clamp(dot(oc, d) / dd, 0.0, tmax);
    vec3 gap = o + tc * d - sphere.xyz;
    return !(dot(gap, gap) > sphere.w * sphere.w);  // NaN -> keep the object (conservative)
}
#endif
