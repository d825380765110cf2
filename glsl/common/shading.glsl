#ifndef HVK_SHADING_GLSL
#define HVK_SHADING_GLSL
// Phong from a point light at the sphere light's centre. Returns the full colour; the ambient
// part alone goes to its own G-buffer target because the composite needs it (Listing 6).
#include "frame.glsl"
vec3 phong(vec3 p, vec3 n, vec3 albedo) {
    vec3 l = normalize(frame.light.xyz - p);
    vec3 v = normalize(frame.eye.xyz - p);
    float diffuse = max(dot(n, l), 0.0);
    vec3 r = reflect(-l, n);
    float specular = diffuse > 0.0 ? pow(max(dot(r, v), 0.0), frame.shading.w) : 0.0;
    return frame.shading.x * albedo + frame.shading.y * diffuse * albedo + vec3(frame.shading.z * specular);
}

// Face the normal toward the viewer, so user meshes with any winding shade and offset correctly.
vec3 facing_normal(vec3 n, vec3 p) { return dot(n, frame.eye.xyz - p) < 0.0 ? -n : n; }

// The G-buffer normal's w, for the receiver skip (shadow.comp): k + 1 where object k lies wholly
// behind the triangle's plane as the facing normal n faces, else 0. `tag` is the triangle's
// (native/receiver_faces.hpp): its sign says on which side of the record's normal the object lies.
// The raster pass's alone (primary.comp writes 0).
float receiver_object(float tag, vec3 record_normal, vec3 n) {
    bool flipped = n != record_normal;
    return (tag > 0.0) != flipped ? abs(tag) : 0.0;
}
#endif
