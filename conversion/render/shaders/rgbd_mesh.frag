#version 330 core
// Colour and depth of one target pixel on a surface or fill quad, with the CPU splat's
// rule (conversion.render.reference.splat_row): on a joined segment, colour and nearness
// are interpolated at the pixel centre c with w = clamp((c - t_a) / (t_b - t_a), 0, 1),
// colours in 16-bit fixed point: (a * 2^16 + (b - a) * floor(w * 2^16) + 2^15) >> 16.
// Depth: nearer (larger disparity) = smaller depth; surfaces in [0, 0.49], fills in
// [0.51, 1], so a fill never covers a surface. Alpha: 1 on surfaces, 0 on fills (the hole mask).

flat in ivec3 colour_a;
flat in ivec3 colour_b;
flat in float t_a;
flat in float t_b;
flat in float key_a;
flat in float key_b;
flat in int joined;
flat in int layer;
flat in float tile_left;

uniform float depth_scale;

out vec4 fragment_colour;

void main() {
    float c = gl_FragCoord.x - 0.5 - tile_left;
    ivec3 colour = colour_a;
    float key = key_a;
    if (joined == 1) {
        float w = clamp((c - t_a) / (t_b - t_a), 0.0, 1.0);
        int q = int(floor(w * 65536.0));
        colour = (colour_a * 65536 + (colour_b - colour_a) * q + 32768) >> 16;
        key = key_a + w * (key_b - key_a);
    }
    float base = layer == 0 ? 0.25 : 0.75;
    gl_FragDepth = layer == 0 ? clamp(base - key * depth_scale, 0.0, 0.49)
                              : clamp(base - key * depth_scale, 0.51, 1.0);
    fragment_colour = vec4(vec3(colour) / 255.0, layer == 0 ? 1.0 : 0.0);
}
