// Sphere impostor: ray-sphere intersection per fragment, depth of the true surface point,
// Lambert + Blinn-Phong lighting in linear light, sRGB encoding of the output (the colour
// attachment is plain RGBA8 and holds sRGB-encoded values).
// Defines: ORTHO (parallel rays along -z), FLAT_DEPTH (no depth output: 2D disks that never
// overlap, which keeps early depth rejection and avoids per-pixel depth writes).
in vec3 v_pos;
flat in vec3 v_centre;
flat in vec3 v_world;
flat in float v_radius;
flat in vec3 v_colour;

uniform mat4 u_proj;
uniform mat3 u_eye_to_world;  // rotation part of the inverse view matrix
uniform vec4 u_clip;          // world box: xmin, xmax, ymin, ymax (periodic images are cut here)
uniform vec3 u_light;         // eye-space unit vector towards the light
uniform vec3 u_edge;          // linear colour the silhouette's anti-aliasing ramp fades to
uniform float u_px;           // pixels per eye unit at the sphere (orthographic views)

out vec4 o_colour;

vec3 linear_to_srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

void main() {
    float r = v_radius;
    vec3 hit;
    float cover;  // fraction of the pixel inside the silhouette (linear ramp one pixel wide)
#ifdef ORTHO
    vec2 d = v_pos.xy - v_centre.xy;
    float rho = length(d);
    cover = clamp((r - rho) * u_px + 0.5, 0.0, 1.0);
    float nz = sqrt(max(r * r - rho * rho, 0.0));
    hit = vec3(v_pos.xy, v_centre.z + nz);
#else
    vec3 dir = normalize(v_pos);
    float b = dot(dir, v_centre);
    float miss2 = max(dot(v_centre, v_centre) - b * b, 0.0);  // squared ray-centre distance
    float s = r - sqrt(miss2);
    cover = clamp(s / max(fwidth(s), 1e-6) + 0.5, 0.0, 1.0);
    float t = b - sqrt(max(r * r - miss2, 0.0));
    hit = t * dir;
#endif
    if (cover <= 0.0) discard;
    vec3 world = v_world + u_eye_to_world * (hit - v_centre);
    if (world.x < u_clip.x || world.x > u_clip.y || world.y < u_clip.z || world.y > u_clip.w) discard;
    vec3 n = normalize(hit - v_centre);
#ifdef ORTHO
    vec3 view = vec3(0.0, 0.0, 1.0);
#else
    vec3 view = -normalize(hit);
#endif
    float diffuse = max(dot(n, u_light), 0.0);
    float spec = pow(max(dot(n, normalize(u_light + view)), 0.0), 48.0);
    vec3 lit = v_colour * (0.35 + 0.65 * diffuse) + vec3(0.18 * spec);
    o_colour = vec4(linear_to_srgb(mix(u_edge, lit, cover)), 1.0);
#ifndef FLAT_DEPTH
    vec4 clip = u_proj * vec4(hit, 1.0);
    gl_FragDepth = 0.5 * (clip.z / clip.w) + 0.5;
#endif
}
