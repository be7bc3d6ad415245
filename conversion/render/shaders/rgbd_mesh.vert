#version 330 core
// Views of an RGB-D frame as a displaced grid mesh: one quad per depth pixel per view,
// moved along its row by shift = -position * disparity (conversion.geometry.view_shifts),
// plus one "fill" quad per depth edge that opens a gap (the background side stretched).
// The quad edges follow conversion.render.splat exactly: a pixel joined to its right
// neighbour (|p * (d[x+1] - d[x])| < gap) spans [t_x, t_{x+1}); an unjoined side ends half
// a pixel beyond its centre. Instance = view * rows + row; vertices 0 .. 6W-1 are the
// surface quads (column x = id / 6), 6W .. 12W+5 the fill quads (gap after column x,
// x = -1 .. W-1; x = -1 and x = W-1 are the parts of the view outside the source frame).

uniform usampler2D colour_texture;     // RGB8UI, the frame, row 0 = top
uniform sampler2D disparity_texture;   // R32F disparity per unit of position (mode 0)
uniform usampler2D code_texture;       // R8UI / R16UI nearness codes (mode 1)
uniform sampler2D code_lut;            // R32F, code -> disparity, 256 x (1 or 256)
uniform int depth_mode;                // 0: disparity texture, 1: codes through the LUT
uniform ivec2 source_size;             // W, H of the frame (= one tile)
uniform ivec2 quilt_size;              // width, height of the quilt texture
uniform int quilt_columns;
uniform float positions[256];          // camera positions, view 0 first
uniform float gap;                     // surface-joining threshold, px
uniform float depth_scale;             // 0.24 / (largest |disparity| + eps)

flat out ivec3 colour_a;
flat out ivec3 colour_b;
flat out float t_a;
flat out float t_b;
flat out float key_a;
flat out float key_b;
flat out int joined;
flat out int layer;
flat out float tile_left;

float disparity_at(int x, int y) {
    if (depth_mode == 0) {
        return texelFetch(disparity_texture, ivec2(x, y), 0).r;
    }
    uint code = texelFetch(code_texture, ivec2(x, y), 0).r;
    return texelFetch(code_lut, ivec2(int(code & 255u), int(code >> 8u)), 0).r;
}

ivec3 colour_at(int x, int y) {
    return ivec3(texelFetch(colour_texture, ivec2(x, y), 0).rgb);
}

void main() {
    int width = source_size.x;
    int height = source_size.y;
    int view = gl_InstanceID / height;
    int y = gl_InstanceID - view * height;
    int corner;
    int x;
    if (gl_VertexID < 6 * width) {
        layer = 0;
        x = gl_VertexID / 6;
        corner = gl_VertexID - 6 * x;
    } else {
        layer = 1;
        int index = gl_VertexID - 6 * width;
        x = index / 6 - 1;
        corner = index - 6 * (x + 1);
    }
    float p = positions[view];
    float left;
    float right;
    if (layer == 0) {
        float d = disparity_at(x, y);
        float t = float(x) - p * d;
        bool has_next = x + 1 < width;
        float d_next = has_next ? disparity_at(x + 1, y) : d;
        bool next_joined = has_next && abs(p * (d_next - d)) < gap;
        bool prev_joined = x > 0 && abs(p * (d - disparity_at(x - 1, y))) < gap;
        float t_next = float(x + 1) - p * d_next;
        left = prev_joined ? t : t - 0.5;
        right = next_joined ? t_next : t + 0.5;
        colour_a = colour_at(x, y);
        colour_b = next_joined ? colour_at(x + 1, y) : colour_a;
        t_a = t;
        t_b = t_next;
        key_a = d;
        key_b = d_next;
        joined = next_joined ? 1 : 0;
    } else {
        // The run between column x's right end and column x+1's left end, drawn behind
        // every surface (depth layer 1) in the colour of the farther side.
        int x_left = max(x, 0);
        int x_right = min(x + 1, width - 1);
        float d_l = disparity_at(x_left, y);
        float d_r = disparity_at(x_right, y);
        float t_l = float(x_left) - p * d_l;
        float t_r = float(x_right) - p * d_r;
        bool joined_here = x >= 0 && x + 1 < width && abs(p * (d_r - d_l)) < gap;
        left = x < 0 ? -1.0e6 : t_l + 0.5;
        right = x + 1 >= width ? 1.0e6 : t_r - 0.5;
        if (joined_here) {
            right = left;
        }
        bool right_is_back = x < 0 || (x + 1 < width && d_r < d_l);
        int x_back = right_is_back ? x_right : x_left;
        colour_a = colour_at(x_back, y);
        colour_b = colour_a;
        t_a = 0.0;
        t_b = 1.0;
        key_a = right_is_back ? d_r : d_l;
        key_b = key_a;
        joined = 0;
    }
    // Clip to the tile (index units: pixel c covers [c - 0.5, c + 0.5)).
    left = clamp(left, -0.5, float(width) - 0.5);
    right = clamp(right, -0.5, float(width) - 0.5);
    right = max(right, left);
    int tile_row = view / quilt_columns;
    int tile_column = view - tile_row * quilt_columns;
    float origin_x = float(tile_column * width);
    // Framebuffer row r holds quilt image row r (as a glTexImage2D upload of the quilt
    // array would): the tile of view v sits tile_row tiles up from the bottom of the image.
    float origin_y = float(quilt_size.y - (tile_row + 1) * height);
    tile_left = origin_x;
    // Corners: two triangles (0,1,2) (2,1,3) of the quad [left, right] x [y, y + 1].
    int cx = (corner == 1 || corner == 4 || corner == 5) ? 1 : 0;
    int cy = (corner == 2 || corner == 3 || corner == 5) ? 1 : 0;
    float window_x = origin_x + (cx == 1 ? right : left) + 0.5;
    float window_y = origin_y + float(y + cy);
    gl_Position = vec4(
        2.0 * window_x / float(quilt_size.x) - 1.0,
        2.0 * window_y / float(quilt_size.y) - 1.0,
        0.0,
        1.0
    );
}
