// The full-viewport triangle of the GPU interlacer (conversion/interlace/gpu.py).
// No #version line: gpu.py prepends "#version 330 core" or the GLSL ES 3.00 header.
// No vertex buffer: vertices 0, 1, 2 become (-1, -1), (3, -1), (-1, 3), one triangle that
// covers the viewport (clipping trims it), so every pixel is shaded exactly once.

void main() {
    vec2 corner = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
    gl_Position = vec4(corner, 0.0, 1.0);
}
