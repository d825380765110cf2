#ifndef HVK_CONE_GLSL
#define HVK_CONE_GLSL
// The "certainly lit" test (HVK_SKIP_LIT). Every shadow segment of a pixel runs from its origin o
// to a point of the light ball, so all of them lie in the cone with apex o that holds the ball,
// cut at |c - o| + r. Geometry whose bounds miss that cone cannot block any of them; when all of
// it does and the whole ball lies in front of the receiver's tangent plane (so the behind rule in
// shadow.comp blocks no sample either), every ray would come back unblocked: the factor is 0,
// exactly, with no rays. The samplers' points (samplers.glsl) all lie in the ball up to rounding.
// The accel modes' geometry_misses_cone (accel.glsl) test their bounds and triangles with these;
// lit.glsl asks them.
#include "frame.glsl"
#include "triangles.glsl"

// Margins that keep the test conservative against float rounding: the cone's sine grows by a
// part in a thousand plus 1e-4 (angles computed in float are off by ~1e-6), every bounding sphere
// by a part in a thousand plus CONE_ULPS of the largest coordinate involved (the sampled light
// point, the ray's direction and a box's centre are each a few ulps off; the G-buffer point and
// the lifted origin are the very floats the rays use). A safety factor, not a measured need: with
// all three margins at 0 the images stayed bit-identical in tests/device/test_skips.py and at thesis
// steps 7 and 9 (160x120, spp 16).
const float CONE_GROW = 1.001;
const float CONE_SIN_SLACK = 1e-4;
const float CONE_ULPS = 2e-6;  // ~17 ulps

struct LightCone {
    vec3 apex;    // the rays' origin o
    vec3 axis;    // unit, from o towards the light's centre
    float sin_a;  // half-angle, grown by the margins above
    float cos_a;
    float len;    // no segment point lies farther than this from the apex
    float slack;  // absolute growth of every bounding sphere tested against the cone
};

float max_abs(vec3 v) { return max(max(abs(v.x), abs(v.y)), abs(v.z)); }

// Eberly, "Intersection of a Sphere and a Cone" (Geometric Tools): a sphere meets the infinite cone
// iff its centre lies in the cone moved back along the axis by radius / sin, and, if it lies
// behind the apex, within radius of the apex. Plus the cut at k.len.
bool sphere_meets_cone(vec3 centre, float radius, LightCone k) {
    radius = radius * CONE_GROW + k.slack + CONE_ULPS * max_abs(centre);
    vec3 w = centre - k.apex;
    float along = dot(k.axis, w);
    if (along - radius > k.len) return false;
    vec3 d = w + (radius / k.sin_a) * k.axis;
    float e = dot(k.axis, d);
    if (!(e > 0.0 && e * e >= dot(d, d) * (k.cos_a * k.cos_a))) return false;
    if (-along > 0.0 && along * along >= dot(w, w) * (k.sin_a * k.sin_a)) return dot(w, w) <= radius * radius;
    return true;
}

bool box_meets_cone(vec3 lo, vec3 hi, LightCone k) { return sphere_meets_cone(0.5 * (lo + hi), 0.5 * length(hi - lo), k); }

// Does the edge P -> Q (corners relative to the apex) pass within the cone's half-angle? Seen from
// the apex the edge is an arc of the great circle with normal m = P x Q; the circle's point nearest
// the axis is the axis projected onto its plane, at angle asin(|axis . m|) from it. That point
// counts only if it lies on the arc; otherwise the nearest points are the corners, tested apart.
// `eps`: positions' absolute error, widening the angle by eps over the line's distance.
bool edge_meets_cone(vec3 P, vec3 Q, float eps, LightCone k) {
    vec3 m = cross(P, Q);
    float lm = length(m);
    // seen end-on: the corners decide, unless the apex lies on the edge itself
    if (!(lm > 1e-6 * length(P) * length(Q))) return dot(P, Q) <= 0.0;
    float s = dot(k.axis, m) / lm;
    if (abs(s) > k.sin_a + eps * length(Q - P) / lm) return false;
    vec3 nearest = k.axis - (s / lm) * m;
    return dot(cross(P, nearest), m) >= 0.0 && dot(cross(nearest, Q), m) >= 0.0;
}

// Does the triangle meet the cone? Iff a corner lies in it, an edge passes within its half-angle,
// or its axis pierces the triangle (all up to the margins). Tighter than any bounding sphere: a
// rotated box's faces fill their spheres and axis-aligned boxes poorly.
bool triangle_meets_cone(uint i, LightCone k) {
    vec3 v0 = tri_corner(3u * i), v1 = tri_corner(3u * i + 1u), v2 = tri_corner(3u * i + 2u);
    float eps = k.slack + CONE_ULPS * max(max_abs(v0), max(max_abs(v1), max_abs(v2)));
    vec3 a = v0 - k.apex, b = v1 - k.apex, c = v2 - k.apex;
    float far = k.len + eps;
    if (dot(k.axis, a) > far && dot(k.axis, b) > far && dot(k.axis, c) > far) return false;
    if (sphere_meets_cone(v0, 0.0, k) || sphere_meets_cone(v1, 0.0, k) || sphere_meets_cone(v2, 0.0, k)) return true;
    if (edge_meets_cone(a, b, eps, k) || edge_meets_cone(b, c, eps, k) || edge_meets_cone(c, a, eps, k)) return true;
    // the axis inside the trihedral cone of a, b, c: every edge sees it on the same side as the
    // opposite corner (near a boundary the edge test above has already said yes)
    float det = dot(a, cross(b, c));
    float s0 = dot(k.axis, cross(b, c)), s1 = dot(k.axis, cross(c, a)), s2 = dot(k.axis, cross(a, b));
    return (det > 0.0 && s0 > 0.0 && s1 > 0.0 && s2 > 0.0) || (det < 0.0 && s0 < 0.0 && s1 < 0.0 && s2 < 0.0);
}

bool range_meets_cone(uint first, uint count, LightCone k) {
    uint i;
    for (i = first; i < first + count; ++i)
        if (triangle_meets_cone(i, k)) return true;
    return i < first + count;  // a loop cut by the loop cap proves nothing
}
#endif
