#ifndef HVK_INTERSECT_GLSL
#define HVK_INTERSECT_GLSL
// Ray o + t*d. Comparisons are written so that a NaN anywhere means "miss".
// INTERSECT (spec.glsl, HVK_INTERSECT_*) picks the triangle test; the triangle record is v0, v1,
// v2 (triangles.glsl) for both.
#include "spec.glsl"
#include "triangles.glsl"
#define INTERSECT_MT HVK_INTERSECT_MT                  // Moller & Trumbore 1997, the thesis's test
#define INTERSECT_WATERTIGHT HVK_INTERSECT_WATERTIGHT  // Woop, Benthin & Wald 2013

struct Ray {
    vec3 o, d;
    // Watertight test only: kx, ky, kz (kz the dominant axis of d, kx/ky swapped when d[kz] < 0
    // so the winding is kept) and the shear (d[kx]/d[kz], d[ky]/d[kz], 1/d[kz]).
    ivec3 k;
    vec3 shear;
};

Ray make_ray(vec3 o, vec3 d) {
    Ray r;
    r.o = o;
    r.d = d;
    vec3 a = abs(d);
    int kz = a.x > a.y ? (a.x > a.z ? 0 : 2) : (a.y > a.z ? 1 : 2);
    int kx = kz == 2 ? 0 : kz + 1, ky = kx == 2 ? 0 : kx + 1;
    if (d[kz] < 0.0) {
        int swap = kx;
        kx = ky;
        ky = swap;
    }
    r.k = ivec3(kx, ky, kz);
    r.shear = vec3(d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]);
    return r;
}

bool hit_triangle_mt(Ray r, vec3 v0, vec3 v1, vec3 v2, float tmax, out float t) {
    // The same float32 subtractions the host made when it stored edges: bit-identical edges.
    vec3 e1 = v1 - v0, e2 = v2 - v0;
    vec3 p = cross(r.d, e2);
    float det = dot(e1, p);
    if (det == 0.0) return false;  // parallel or degenerate: exact test, no scale-dependent epsilon
    float inv = 1.0 / det;
    vec3 s = r.o - v0;
    float u = dot(s, p) * inv;
    if (!(u >= 0.0 && u <= 1.0)) return false;
    vec3 q = cross(s, e1);
    float v = dot(r.d, q) * inv;
    if (!(v >= 0.0 && u + v <= 1.0)) return false;
    t = dot(e2, q) * inv;
    return t > 0.0 && t < tmax;
}

// Edge function c.x * b.y - c.y * b.x of the sheared 2D vertices, by Kahan's difference of
// products: w = c.y * b.x rounded, its rounding error recovered exactly by an fma, so the result
// has a relative error of at most 2 ulps (Jeannerod, Louvet & Muller 2013) and hence the exact
// sign, and is 0 only when the exact value is (barring underflow). Two triangles sharing an edge
// see the same two sheared corners, so their edge functions have exactly opposite signs and a ray
// through the edge is inside at least one of them: no leak. `precise`: no other fusing.
// On lavapipe an exact 0 that is not a tie does happen (its fma is evidently not fused): hence the
// double-precision recompute wherever shaderFloat64 exists (cost and evidence: docs/decisions.md,
// "Watertight intersection").
float edge_function(vec2 b, vec2 c) {
    precise float w = c.y * b.x;
    precise float f = fma(c.x, b.y, -w) + fma(-c.y, b.x, w);
    return f;
}

#ifdef HVK_FP64
// An exact 0 may be a tie, an underflow or (with an unfused fma) a lost difference: the products
// of two floats are exact in double, so one rounding of their difference gives the sign (Woop et
// al., section 3.3).
float edge_function_fp64(vec2 b, vec2 c) { return float(double(c.x) * double(b.y) - double(c.y) * double(b.x)); }
#endif

// Woop, Benthin & Wald 2013, "Watertight Ray/Triangle Intersection" (JCGT 2(1)): translate to
// the origin, shear so the ray is the +z axis, and test the 2D edge functions' signs.
bool hit_triangle_watertight(Ray r, vec3 v0, vec3 v1, vec3 v2, float tmax, out float t) {
    precise vec3 a = v0 - r.o, b = v1 - r.o, c = v2 - r.o;
    int kx = r.k.x, ky = r.k.y, kz = r.k.z;
    precise vec2 a2 = vec2(a[kx] - r.shear.x * a[kz], a[ky] - r.shear.y * a[kz]);
    precise vec2 b2 = vec2(b[kx] - r.shear.x * b[kz], b[ky] - r.shear.y * b[kz]);
    precise vec2 c2 = vec2(c[kx] - r.shear.x * c[kz], c[ky] - r.shear.y * c[kz]);
    float eu = edge_function(b2, c2), ev = edge_function(c2, a2), ew = edge_function(a2, b2);
#ifdef HVK_FP64
    // One branch around the three recomputes: lavapipe turns a small `if` into a select, so an
    // `if` per edge function ran the double-precision products in every triangle test of every
    // lane (the JIT profile in docs/results.md). Exact zeros are rare: the branch is almost never taken.
    if (eu == 0.0 || ev == 0.0 || ew == 0.0) {
        if (eu == 0.0) eu = edge_function_fp64(b2, c2);
        if (ev == 0.0) ev = edge_function_fp64(c2, a2);
        if (ew == 0.0) ew = edge_function_fp64(a2, b2);
    }
#endif
    // Mixed signs: outside. Zeros count as inside, so a ray through an edge or a vertex hits
    // every triangle around it.
    if ((eu < 0.0 || ev < 0.0 || ew < 0.0) && (eu > 0.0 || ev > 0.0 || ew > 0.0)) return false;
    float det = eu + ev + ew;
    if (!(det != 0.0)) return false;  // the ray lies in the triangle's plane, or NaN
    float tz = eu * (r.shear.z * a[kz]) + ev * (r.shear.z * b[kz]) + ew * (r.shear.z * c[kz]);
    t = tz / det;
    return t > 0.0 && t < tmax;
}

// The configured test (INTERSECT) of the triangle with corners v0, v1, v2.
bool hit_corners(Ray r, vec3 v0, vec3 v1, vec3 v2, float tmax, out float t) {
    if (INTERSECT == INTERSECT_WATERTIGHT) return hit_triangle_watertight(r, v0, v1, v2, tmax, t);
    return hit_triangle_mt(r, v0, v1, v2, tmax, t);
}

bool hit_triangle(Ray r, uint i, float tmax, out float t) {
    return hit_corners(r, tri_corner(3u * i), tri_corner(3u * i + 1u), tri_corner(3u * i + 2u), tmax, t);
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
