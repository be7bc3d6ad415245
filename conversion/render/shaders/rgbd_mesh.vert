#version 330 core
// Views of an RGB-D frame as a displaced mesh. One instance per (view, band of
// `band_rows` rows, group of `group_size` source columns), drawn in that order (leftmost
// group first), as one quad spanning everything the block's pixels cover in this view:
// each pixel moves along its row by -position * disparity (conversion.geometry.view_shifts).
// The fragment shader resolves its row's pixels of the group exactly as
// conversion.render.splat does; the depth test resolves overlaps between groups. Blocks
// keep llvmpipe's triangles much larger than a pixel (its shaders run on 4x4 stamps).

uniform sampler2D block_bounds;        // RG32F (groups x bands): min, max disparity
uniform ivec2 source_size;             // W, H of the frame (= one tile)
uniform ivec2 quilt_size;              // width, height of the quilt texture
uniform int quilt_columns;
uniform int group_size;                // source columns per quad
uniform int band_rows;                 // source rows per quad
uniform float positions[256];          // camera positions, view 0 first
uniform float gap;                     // surface-joining threshold, px

flat out int first_column;
flat out int end_column;
flat out float position;
flat out vec2 shift_range;
flat out int ordered;
flat out float tile_left;
flat out float tile_bottom;

void main() {
    int width = source_size.x;
    int height = source_size.y;
    int groups = (width + group_size - 1) / group_size;
    int bands = (height + band_rows - 1) / band_rows;
    int group = gl_InstanceID % groups;
    int band_index = gl_InstanceID / groups;
    int view = band_index / bands;
    int band = band_index - view * bands;
    int y0 = band * band_rows;
    int y1 = min(y0 + band_rows, height);
    int x0 = group * group_size;
    int x1 = min(x0 + group_size, width);
    float p = positions[view];
    // Extent of the block's footprints and of the gaps after them (index units: pixel c
    // covers [c - 0.5, c + 0.5)): pixel x spans at most [x - p*d - 0.5, x + 1 - p*d_next],
    // so the block's disparity range (columns x0..x1 inclusive, from the CPU) bounds it.
    // The first and last groups reach the tile's edges (the fill repeats the edge pixel).
    vec2 bounds = texelFetch(block_bounds, ivec2(group, band), 0).rg;
    float shift_low = min(p * bounds.x, p * bounds.y);
    float shift_high = max(p * bounds.x, p * bounds.y);
    float low = float(x0) - 0.5 - shift_high;
    float high = float(x1) - shift_low;
    if (x0 == 0) {
        low = -0.5;
    }
    if (x1 == width) {
        high = float(width) - 0.5;
    }
    // A quarter pixel of margin: the fragment shader decides coverage exactly, the
    // rasteriser's snapping of the quad's edges must not.
    low = clamp(low - 0.25, -0.5, float(width) - 0.5);
    high = clamp(high + 0.25, -0.5, float(width) - 0.5);
    int tile_row = view / quilt_columns;
    int tile_column = view - tile_row * quilt_columns;
    float origin_x = float(tile_column * width);
    // Top row first: framebuffer row r holds quilt image row r (as a glTexImage2D upload
    // of the quilt array would), so the tile of view v starts (tile_row + 1) tiles below
    // the image's top, and image row y (0 = top) of the frame is framebuffer row origin_y + y.
    float origin_y = float(quilt_size.y - (tile_row + 1) * height);
    first_column = x0;
    end_column = x1;
    position = p;
    shift_range = vec2(shift_low, shift_high);
    // Every neighbour pair of the block (columns x0..x1) differs by at most the range:
    // below the gap, all are joined, their footprints are disjoint and in order.
    ordered = shift_high - shift_low < gap ? 1 : 0;
    tile_left = origin_x;
    tile_bottom = origin_y;
    // A triangle strip over image rows y0 .. y1 - 1: (low, y0) (high, y0) (low, y1) (high, y1).
    float window_x = origin_x + ((gl_VertexID & 1) == 1 ? high : low) + 0.5;
    float window_y = origin_y + float((gl_VertexID >> 1) == 1 ? y1 : y0);
    gl_Position = vec4(
        2.0 * window_x / float(quilt_size.x) - 1.0,
        2.0 * window_y / float(quilt_size.y) - 1.0,
        0.0,
        1.0
    );
}
