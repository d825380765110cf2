#version 450
#extension GL_GOOGLE_include_directive : require
// Raster pass, vertex stage: flat-shaded triangles, one vertex record per corner.
#include "frame.glsl"
layout(location = 0) in vec4 in_position;
layout(location = 1) in vec4 in_normal;
layout(location = 2) in vec4 in_albedo;
layout(location = 0) out vec3 out_world;
layout(location = 1) flat out vec3 out_normal;
layout(location = 2) flat out vec3 out_albedo;
layout(location = 3) flat out float out_receiver_tag;  // native/receiver_faces.hpp
void main() {
    out_world = in_position.xyz;
    out_normal = in_normal.xyz;
    out_receiver_tag = in_normal.w;
    out_albedo = in_albedo.xyz;
    gl_Position = frame.view_proj * vec4(in_position.xyz, 1.0);
}
