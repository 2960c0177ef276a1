// Sphere impostor: ray-sphere intersection per fragment, depth of the true surface point,
// Lambert + Blinn-Phong lighting in linear light. The colour attachment is sRGB (GL_SRGB8_ALPHA8
// with GL_FRAMEBUFFER_SRGB), so GL encodes the linear output.
// Defines: ORTHO (parallel rays along -z), FLAT_DEPTH (no depth output: 2D disks that never
// overlap, which keeps early depth rejection and avoids per-pixel depth writes), BOX_CLIP (cut
// periodic images at the box walls in world space; orthographic views cut them with the viewport),
// ALPHA_EDGE (the anti-aliasing ramp goes to alpha, blended over what was drawn before: grains are
// then drawn back to front; without it the ramp fades to u_edge, exact for disks on the floor).
in vec3 v_pos;
flat in vec3 v_centre;
flat in vec3 v_world;
flat in float v_radius;
flat in vec3 v_colour;
flat in float v_half;

uniform mat4 u_proj;
uniform mat3 u_eye_to_world;  // rotation part of the inverse view matrix
uniform vec4 u_clip;          // world box: xmin, xmax, ymin, ymax
uniform vec3 u_light;         // eye-space unit vector towards the light
uniform vec3 u_half;          // eye-space unit half vector (light + view), orthographic views
uniform vec3 u_edge;          // linear colour the silhouette's anti-aliasing ramp fades to
uniform float u_px;           // pixels per eye unit (orthographic views)

out vec4 o_colour;

void main() {
    float r = v_radius;
    vec3 hit, n;
    float cover;  // fraction of the pixel inside the silhouette (linear ramp one pixel wide)
#ifdef ORTHO
#ifdef POINTS
    vec2 d = (gl_PointCoord * 2.0 - 1.0) * vec2(v_half, -v_half);  // point coordinates run downwards
    vec3 pos = vec3(v_centre.xy + d, v_pos.z);
#else
    vec2 d = v_pos.xy - v_centre.xy;
    vec3 pos = v_pos;
#endif
    float rho2 = dot(d, d);
    float rho = sqrt(rho2);
    cover = clamp((r - rho) * u_px + 0.5, 0.0, 1.0);
    if (cover <= 0.0) discard;
    float nz = sqrt(max(r * r - rho2, 0.0));
    hit = vec3(pos.xy, v_centre.z + nz);
    n = vec3(d, nz) / max(r, rho);
    vec3 h = u_half;
#else
    vec3 dir = normalize(v_pos);
    float b = dot(dir, v_centre);
    float miss2 = max(dot(v_centre, v_centre) - b * b, 0.0);  // squared ray-centre distance
    float s = r - sqrt(miss2);
    cover = clamp(s / max(fwidth(s), 1e-6) + 0.5, 0.0, 1.0);
    if (cover <= 0.0) discard;
    float t = b - sqrt(max(r * r - miss2, 0.0));
    hit = t * dir;
    n = normalize(hit - v_centre);
    vec3 h = normalize(u_light - dir);
#endif
#ifdef BOX_CLIP
    vec3 world = v_world + u_eye_to_world * (hit - v_centre);
    if (world.x < u_clip.x || world.x > u_clip.y || world.y < u_clip.z || world.y > u_clip.w) discard;
#endif
    float diffuse = max(dot(n, u_light), 0.0);
    // Specular exponent 32 by repeated squaring (cheaper than pow on a software rasterizer).
    float sp = max(dot(n, h), 0.0);
    sp *= sp; sp *= sp; sp *= sp; sp *= sp; sp *= sp;
    vec3 lit = v_colour * (0.35 + 0.65 * diffuse) + vec3(0.16 * sp);
#ifdef ALPHA_EDGE
    o_colour = vec4(lit, cover);
#else
    o_colour = vec4(mix(u_edge, lit, cover), 1.0);
#endif
#ifndef FLAT_DEPTH
    vec4 clip = u_proj * vec4(hit, 1.0);
    gl_FragDepth = 0.5 * (clip.z / clip.w) + 0.5;
#endif
}
