// Instanced sphere impostors: one quad per grain, facing the camera, in front of the sphere.
// Prepended by the renderer: "#version 330 core" and "#define ORTHO 1" for orthographic views.
layout(location = 0) in vec4 a_sphere;  // centre (world units: grain diameters), radius
layout(location = 1) in vec4 a_colour;  // sRGB-encoded colour, normalized bytes

uniform mat4 u_view;      // world -> eye (rigid)
uniform mat4 u_proj;      // eye -> clip
uniform float u_margin;   // extra half-size of the quad, eye units (anti-aliasing ramp)
uniform float u_grow;     // quad half-size / radius (covers a perspective silhouette)
uniform float u_px;       // pixels per eye unit (orthographic views; POINTS)

out vec3 v_pos;             // eye-space point on the quad
flat out vec3 v_centre;     // eye-space sphere centre
flat out vec3 v_world;      // world-space sphere centre
flat out float v_radius;
flat out vec3 v_colour;     // linear RGB
flat out float v_half;      // quad half-size, eye units

vec3 srgb_to_linear(vec3 c) {
    // IEC 61966-2-1 decoding
    return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(vec3(0.04045), c));
}

void main() {
    vec2 corner = vec2((gl_VertexID & 1) != 0 ? 1.0 : -1.0, (gl_VertexID & 2) != 0 ? 1.0 : -1.0);
    vec3 c = (u_view * vec4(a_sphere.xyz, 1.0)).xyz;
    float r = a_sphere.w;
    float half_size = r * u_grow + u_margin;
    // The quad lies in the eye-space plane through the sphere's front point (z = c.z + r).
    vec3 p = vec3(c.xy + corner * half_size, c.z + r);
#ifndef ORTHO
    // In perspective, scale the quad about the eye so that it still covers the silhouette,
    // which is seen under the same angle at the nearer plane.
    p.xy = c.xy * ((c.z + r) / c.z) + corner * half_size;
#endif
#ifdef POINTS
    // One point sprite per grain (cheaper to set up than two triangles); the fragment shader
    // rebuilds the eye-space position from gl_PointCoord.
    p = vec3(c.xy, c.z + r);
    gl_PointSize = 2.0 * half_size * u_px;
#endif
    v_half = half_size;
    v_pos = p;
    v_centre = c;
    v_world = a_sphere.xyz;
    v_radius = r;
    v_colour = srgb_to_linear(a_colour.rgb);
    gl_Position = u_proj * vec4(p, 1.0);
}
