#version 330 core
// One target pixel c of row y in one view, from row y's source pixels of one group, with the
// CPU splat's rule (conversion.render.reference.splat_row):
// - pixel x spans [left, right): left = t_x if joined to x-1 else t_x - 0.5, right =
//   t_{x+1} if joined to x+1 else t_x + 0.5, t_x = x - p * d_x, joined = |p * Δd| < gap;
//   pixel c is covered when left <= c < right (the CPU's ceil rule, for integer c);
// - on a joined segment colour and nearness are interpolated at c with
//   w = clamp((c - t_x) / (t_{x+1} - t_x), 0, 1), colours in 16-bit fixed point:
//   (a * 2^16 + (b - a) * floor(w * 2^16) + 2^15) >> 16;
// - the nearest (largest disparity) covering pixel wins, ties the leftmost.
// Where no pixel covers c, the gap after an unjoined pixel (and the parts outside the
// source frame) takes the colour of the farther side (fill_inset pixels into it, past
// the mixed pixel at the edge), behind every surface. Depth:
// surfaces in [0, 0.49], fills in [0.51, 1], nearer = smaller; alpha 1 on surfaces, 0
// on fills (the hole mask).

uniform usampler2D colour_texture;     // RGB8UI, the frame, row 0 = top
uniform sampler2D disparity_texture;   // R32F disparity per unit of position
uniform ivec2 source_size;
uniform float gap;
uniform float depth_scale;
uniform int fill_inset;               // fills take the colour this far into the background             // 0.24 / (largest |disparity| + eps)

flat in int first_column;
flat in int end_column;
flat in float position;
flat in vec2 shift_range;           // least, greatest p * d over the block
flat in int ordered;                // 1: all the block's pixels joined (one covers c)
flat in float tile_left;
flat in float tile_bottom;

out vec4 fragment_colour;

float disparity_at(int x, int y) {
    return texelFetch(disparity_texture, ivec2(x, y), 0).r;
}

ivec3 colour_at(int x, int y) {
    return ivec3(texelFetch(colour_texture, ivec2(x, y), 0).rgb);
}

void main() {
    int width = source_size.x;
    int y = int(gl_FragCoord.y - tile_bottom);
    float p = position;
    float c = gl_FragCoord.x - 0.5 - tile_left;
    float best_key = -1.0e30;
    int best_x = -1;
    float best_w = 0.0;
    float fill_key = -1.0e30;
    int fill_x = -1;
    if (first_column == 0 && c < -p * disparity_at(0, y) - 0.5) {
        // Left of the source frame: the row's first pixel, stretched.
        fill_key = disparity_at(0, y);
        fill_x = 0;
    }
    if (end_column == width) {
        float d_last = disparity_at(width - 1, y);
        if (c >= float(width - 1) - p * d_last + 0.5 && d_last > fill_key) {
            // Right of the source frame: the row's last pixel, stretched.
            fill_key = d_last;
            fill_x = width - 1;
        }
    }
    // Only pixels x in (c + shift_low - 1.5, c + shift_high + 0.5] can cover c with their
    // footprint [t_x - 0.5, t_{x+1}) or the gap after them [t_x + 0.5, t_{x+1} - 0.5)
    // (t_x = x - p d_x, shift_low <= p d <= shift_high): two or three columns where the
    // block is flat; 0.01 px of slack for fp32 rounding.
    int x = max(first_column, int(floor(c + shift_range.x - 1.51)) + 1);
    int x_end = min(end_column, int(floor(c + shift_range.y + 0.51)) + 1);
    float d = disparity_at(x, y);
    float d_prev = x > 0 ? disparity_at(x - 1, y) : d;
    for (; x < x_end; ++x) {
        bool has_next = x + 1 < width;
        float d_next = has_next ? disparity_at(x + 1, y) : d;
        bool prev_joined = x > 0 && abs(p * (d - d_prev)) < gap;
        bool next_joined = has_next && abs(p * (d_next - d)) < gap;
        float t = float(x) - p * d;
        float t_next = float(x + 1) - p * d_next;
        float left = prev_joined ? t : t - 0.5;
        float right = next_joined ? t_next : t + 0.5;
        if (c >= left && c < right) {
            float w = next_joined ? clamp((c - t) / (t_next - t), 0.0, 1.0) : 0.0;
            float key = d + w * (d_next - d);
            if (key > best_key) {
                best_key = key;
                best_x = x;
                best_w = w;
            }
            if (ordered == 1) {
                break;
            }
        }
        if (!next_joined && c >= t + 0.5 && (!has_next || c < t_next - 0.5)) {
            bool next_is_back = has_next && d_next < d;
            float key = next_is_back ? d_next : d;
            if (key > fill_key) {
                fill_key = key;
                fill_x = next_is_back ? min(x + 1 + fill_inset, width - 1) : max(x - fill_inset, 0);
            }
        }
        d_prev = d;
        d = d_next;
    }
    if (best_x >= 0) {
        ivec3 a = colour_at(best_x, y);
        ivec3 colour = a;
        if (best_w > 0.0) {
            ivec3 b = colour_at(best_x + 1, y);
            int q = int(floor(best_w * 65536.0));
            colour = (a * 65536 + (b - a) * q + 32768) >> 16;
        }
        gl_FragDepth = clamp(0.25 - best_key * depth_scale, 0.0, 0.49);
        fragment_colour = vec4(vec3(colour) / 255.0, 1.0);
    } else if (fill_x >= 0) {
        gl_FragDepth = clamp(0.75 - fill_key * depth_scale, 0.51, 1.0);
        fragment_colour = vec4(vec3(colour_at(fill_x, y)) / 255.0, 0.0);
    } else {
        discard;
    }
}
