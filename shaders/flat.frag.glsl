// One colour per draw, given in linear light with alpha; output sRGB-encoded (blending, when on,
// therefore happens on encoded values: used only for the faint top plate of the oblique view).
uniform vec4 u_colour;
out vec4 o_colour;
vec3 linear_to_srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}
void main() { o_colour = vec4(linear_to_srgb(u_colour.rgb), u_colour.a); }
