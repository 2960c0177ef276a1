// Flat geometry (plates, cell outline): world-space vertices, one colour per draw.
layout(location = 0) in vec3 a_pos;
uniform mat4 u_mvp;  // world -> clip
void main() { gl_Position = u_mvp * vec4(a_pos, 1.0); }
