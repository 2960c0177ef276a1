// One colour per draw, in linear light with alpha; the sRGB colour attachment encodes it (and
// blends in linear light: used for the faint top plate of the oblique view).
uniform vec4 u_colour;
out vec4 o_colour;
void main() { o_colour = u_colour; }
