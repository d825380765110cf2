#version 450
#extension GL_GOOGLE_include_directive : require
// Raster pass, fragment stage: writes the G-buffer (position, normal, Phong colour, ambient).
#include "frame.glsl"
#include "shading.glsl"
layout(location = 0) in vec3 in_world;
layout(location = 1) flat in vec3 in_normal;
layout(location = 2) flat in vec3 in_albedo;
layout(location = 3) flat in float in_receiver_tag;  // native/receiver_faces.hpp
layout(location = 0) out vec4 out_position;  // w = 1 marks a surface; the clear value 0 marks none
layout(location = 1) out vec4 out_normal;  // w: receiver_object (shading.glsl)
layout(location = 2) out vec4 out_phong;
layout(location = 3) out vec4 out_ambient;
void main() {
    vec3 n = facing_normal(in_normal, in_world);
    out_position = vec4(in_world, 1.0);
    out_normal = vec4(n, receiver_object(in_receiver_tag, in_normal, n));
    out_phong = vec4(phong(in_world, n, in_albedo), 1.0);
    out_ambient = vec4(frame.shading.x * in_albedo, 1.0);
}
