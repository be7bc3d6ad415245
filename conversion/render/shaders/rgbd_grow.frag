#version 330 core
// One step of conversion.depth.cleanup.grow_foreground on the GPU: at a horizontal depth
// edge (the neighbour x + s is nearer by at least `threshold`), pixel x takes the
// foreground's disparity when its colour has moved at least `mixing` of the way from the
// background colour beside it (x - s) towards the foreground's:
// |c_x - c_bg| >= mixing * |c_fg - c_bg| (Euclidean RGB), both sides s = +1, -1, the
// larger result kept. Reads the input disparity, writes the grown one (a Jacobi step, as
// the CPU's). Framebuffer row r is image row r.

uniform sampler2D disparity_texture;   // R32F, the disparity before this step
uniform usampler2D colour_texture;     // RGB8UI, the frame
uniform float threshold;
uniform float mixing;

out float grown;

void main() {
    ivec2 here = ivec2(gl_FragCoord.xy);
    int width = textureSize(disparity_texture, 0).x;
    float d = texelFetch(disparity_texture, here, 0).r;
    float result = d;
    if (here.x >= 1 && here.x <= width - 2) {
        vec3 c = vec3(texelFetch(colour_texture, here, 0).rgb);
        for (int s = -1; s <= 1; s += 2) {
            ivec2 step = ivec2(s, 0);
            float fg = texelFetch(disparity_texture, here + step, 0).r;
            if (fg - d >= threshold) {
                vec3 c_fg = vec3(texelFetch(colour_texture, here + step, 0).rgb);
                vec3 c_bg = vec3(texelFetch(colour_texture, here - step, 0).rgb);
                float moved = length(c - c_bg);
                float contrast = length(c_fg - c_bg);
                if (contrast > 0.0 && moved >= mixing * contrast) {
                    result = max(result, fg);
                }
            }
        }
    }
    grown = result;
}
