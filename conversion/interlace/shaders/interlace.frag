// The GPU interlacer: every output subpixel shows the view its lenticule sends towards the
// viewer, with exactly the semantics of conversion/interlace/reference.py (read its module
// docstring for the formula; gpu.py documents the uniforms and the tables).
// No #version line: gpu.py prepends "#version 330 core" or the GLSL ES 3.00 header, then
// the configuration #defines below (one program per configuration: software rasterisers
// such as llvmpipe run branches on uniforms several times slower than straight code).
// The body keeps to the common subset of both dialects: texelFetch only (no hardware
// filtering), no sampler arrays, no line continuations, no integer division.
//
// Configuration (all must be defined):
//   PHASE_MODE     0: split terms from tables (default), 1: the direct fp32 formula
//   CELLS          1: Gen3 subpixel cells (u_cell_mode, u_cell_count), 0: RGB stripe
//   FILTER_LINEAR  1: blend the two nearest views, 0: nearest view
//   DRAW           0: slot 0 only, 1: slot 1 only, 2: both, blended by u_mix
//   SLOTn_FORMAT   0: RGB texture, 1: Y U V planes 4:2:0, 2: 4:4:4, 3: the RGB bytes in
//                  an R8 texture three times as wide (uploads as a plain copy)   (n = 0, 1)
//   SLOTn_BOTTOM_UP 1: texture row 0 is the quilt's bottom row (rendered by GL)
//   LUT3D, TONE    1: apply the 3D LUT / the per-channel tone table

const int MAX_CELLS = 8;

// --- panel and lens
uniform ivec2 u_panel_size;      // W, H (px)
uniform ivec2 u_origin;          // window pixel (GL, bottom-left origin) of the panel's corner
uniform float u_pitch;           // PHASE_MODE 1 only: pitch', tilt, subp, center
uniform float u_tilt;
uniform float u_subp;
uniform float u_center;
uniform bool u_inv_view;
uniform ivec3 u_sources;         // output R, G, B show the views of channels (ri, 1, bi)
uniform int u_cell_mode;         // Gen3 pattern 1..4
uniform int u_cell_count;
uniform vec3 u_cell_phase[MAX_CELLS];     // split: frac(pitch'·(dx_c/W + tilt·dy_c/H)), c = R, G, B
uniform vec3 u_cell_offset_x[MAX_CELLS];  // direct: dx_c of each cell's subpixels (px)
uniform vec3 u_cell_offset_y[MAX_CELLS];  // direct: dy_c (px)
uniform vec3 u_channel_phase;             // split: frac(pitch'·c·subp), c = 0, 1, 2
// (W, 1) RGBA32F per column x: frac(pitch'·u_x), texel column in a tile for slot 0, slot 1.
uniform sampler2D u_columns_table;
// (H, 1) RGBA32F per panel row y (top first): frac(pitch'·tilt·v_y − center), texel row
// counted from the tile's top for slot 0, slot 1.
uniform sampler2D u_rows_table;

// --- the two source slots (index = slot)
uniform int u_view_count[2];
uniform int u_columns[2];
uniform float u_inv_columns[2];    // 1/columns (a multiply: division is slow on llvmpipe)
uniform ivec2 u_tile_size[2];
uniform int u_quilt_height[2];
// codes: R = l·(Y − y0) + a·(V − c0), G = l·(Y − y0) + b·(U − c0) + c·(V − c0),
// B = l·(Y − y0) + d·(U − c0), with u_yuv_chroma = (a, b, c, d) and offsets (y0, c0, c0):
// written out (not a mat3) so that each output channel fetches only the planes it uses.
uniform float u_yuv_luma[2];
uniform vec4 u_yuv_chroma[2];
uniform vec3 u_yuv_offset[2];
uniform sampler2D u_slot0_plane0;  // RGB, or Y
uniform sampler2D u_slot0_plane1;  // U (Cb)
uniform sampler2D u_slot0_plane2;  // V (Cr)
uniform sampler2D u_slot1_plane0;
uniform sampler2D u_slot1_plane1;
uniform sampler2D u_slot1_plane2;

// --- crossfade, colour
uniform float u_mix;               // DRAW 2: weight of slot 1
uniform sampler3D u_lut3d;         // (S, S, S) RGB32F, texel (x, y, z) = (r, g, b) index
uniform int u_lut3d_size;
uniform sampler2D u_tone;          // (256, 1) RGB8: the per-channel compensation table

layout(location = 0) out vec4 o_color;

// 8-bit codes 0..255 from normalised texel values (exact: c/255 rounds back to c).
vec3 codes_of(vec3 normalised) {
    return floor(normalised * 255.0 + 0.5);
}

float pick(vec3 values, int index) {
    return index == 0 ? values.x : (index == 1 ? values.y : values.z);
}

#if CELLS
// Gen3 subpixel cell of pixel (px, py), py counted from the bottom (holoplaycore.js
// GetCellForPixel); the modulo by the cell count in floats (small integers: exact).
int cell_index(int px, int py) {
    int cell = 0;
    if (u_cell_mode == 1) {
        cell = (px + py) & 1;
    } else if (u_cell_mode == 2) {
        cell = px & 1;
    } else if (u_cell_mode == 3) {
        cell = (py + 2 * (px & 1)) & 3;
    } else if (u_cell_mode == 4) {
        cell = py & 1;
    }
    float count = float(max(u_cell_count, 1));
    return cell - int(count * floor((float(cell) + 0.5) / count));
}
#endif

// Lens phase f of the physical subpixels R, G, B of pixel (x, y), after invView.
vec3 lens_phase(int x, int y, int py, float column_phase, float row_phase) {
#if CELLS
    int cell = cell_index(x, py);
#endif
#if PHASE_MODE == 0
    // z = frac(pitch'·u) + frac(pitch'·tilt·v − center) + (channel or cell term): every
    // term is below 1, so fp32 keeps the phase to ~3e-7 anywhere on the panel.
#if CELLS
    vec3 z = vec3(column_phase + row_phase) + u_cell_phase[cell];
#else
    vec3 z = vec3(column_phase + row_phase) + u_channel_phase;
#endif
#else
    float u = (float(x) + 0.5) / float(u_panel_size.x);
    float v = 1.0 - (float(y) + 0.5) / float(u_panel_size.y);
#if CELLS
    vec3 u_c = vec3(u) + u_cell_offset_x[cell] / float(u_panel_size.x);
    vec3 v_c = vec3(v) + u_cell_offset_y[cell] / float(u_panel_size.y);
#else
    vec3 u_c = vec3(u) + vec3(0.0, 1.0, 2.0) * u_subp;
    vec3 v_c = vec3(v);
#endif
    vec3 z = (u_c + v_c * u_tilt) * u_pitch - u_center;
#endif
    vec3 f = z - floor(z);
    return u_inv_view ? vec3(1.0) - f : f;
}

vec3 yuv_codes(sampler2D y_plane, sampler2D u_plane, sampler2D v_plane, ivec2 p, ivec2 chroma,
               int slot) {
    vec3 yuv = codes_of(vec3(texelFetch(y_plane, p, 0).r,
                             texelFetch(u_plane, chroma, 0).r,
                             texelFetch(v_plane, chroma, 0).r)) - u_yuv_offset[slot];
    vec4 k = u_yuv_chroma[slot];
    float luma = u_yuv_luma[slot] * yuv.x;
    vec3 rgb = vec3(luma + k.x * yuv.z, luma + k.y * yuv.y + k.z * yuv.z, luma + k.w * yuv.y);
    return clamp(floor(rgb + 0.5), 0.0, 255.0);
}

// RGB codes of slot 0's quilt texel p (array coordinates: column, row from the top).
vec3 slot0_codes(ivec2 p) {
#if SLOT0_BOTTOM_UP
    p.y = u_quilt_height[0] - 1 - p.y;
#endif
#if SLOT0_FORMAT == 0
    return codes_of(texelFetch(u_slot0_plane0, p, 0).rgb);
#elif SLOT0_FORMAT == 3
    int x3 = 3 * p.x;
    return codes_of(vec3(texelFetch(u_slot0_plane0, ivec2(x3, p.y), 0).r,
                         texelFetch(u_slot0_plane0, ivec2(x3 + 1, p.y), 0).r,
                         texelFetch(u_slot0_plane0, ivec2(x3 + 2, p.y), 0).r));
#else
    return yuv_codes(u_slot0_plane0, u_slot0_plane1, u_slot0_plane2, p,
                     SLOT0_FORMAT == 1 ? p >> 1 : p, 0);
#endif
}

vec3 slot1_codes(ivec2 p) {
#if SLOT1_BOTTOM_UP
    p.y = u_quilt_height[1] - 1 - p.y;
#endif
#if SLOT1_FORMAT == 0
    return codes_of(texelFetch(u_slot1_plane0, p, 0).rgb);
#elif SLOT1_FORMAT == 3
    int x3 = 3 * p.x;
    return codes_of(vec3(texelFetch(u_slot1_plane0, ivec2(x3, p.y), 0).r,
                         texelFetch(u_slot1_plane0, ivec2(x3 + 1, p.y), 0).r,
                         texelFetch(u_slot1_plane0, ivec2(x3 + 2, p.y), 0).r));
#else
    return yuv_codes(u_slot1_plane0, u_slot1_plane1, u_slot1_plane2, p,
                     SLOT1_FORMAT == 1 ? p >> 1 : p, 1);
#endif
}

// Codes of `texel` inside the tile of view `view` (a float holding an integer). The tile's
// row is floor((view + 0.5)·(1/columns)): the product is within rows·2.4e-7 of the exact
// quotient, whose distance to an integer is at least 0.5/columns, so it is exact for
// fewer than 2e6 tiles (65536 are allowed).
vec3 view_codes(int slot, float view, ivec2 texel) {
    float columns = float(u_columns[slot]);
    float tile_row = floor((view + 0.5) * u_inv_columns[slot]);
    int tile_column = int(view - tile_row * columns);
    ivec2 p = ivec2(tile_column * u_tile_size[slot].x + texel.x,
                    u_quilt_height[slot] - (int(tile_row) + 1) * u_tile_size[slot].y + texel.y);
    return slot == 0 ? slot0_codes(p) : slot1_codes(p);
}

// The output R, G, B codes of one slot for the routed lens phases f (R from channel ri,
// G from 1, B from bi): nearest view, or the blend of the two nearest in encoded space
// rounded half up, as reference.py.
vec3 interlaced_codes(int slot, vec3 f, ivec2 texel) {
    float last = float(u_view_count[slot] - 1);
    vec3 scaled = f * float(u_view_count[slot]);
    vec3 k = min(floor(scaled), vec3(last));
    vec3 a = vec3(view_codes(slot, k.r, texel).r,
                  view_codes(slot, k.g, texel).g,
                  view_codes(slot, k.b, texel).b);
#if FILTER_LINEAR
    vec3 weight = scaled - k;
    vec3 k_next = min(k + 1.0, vec3(last));
    vec3 b = vec3(view_codes(slot, k_next.r, texel).r,
                  view_codes(slot, k_next.g, texel).g,
                  view_codes(slot, k_next.b, texel).b);
    return clamp(floor((vec3(1.0) - weight) * a + weight * b + 0.5), 0.0, 255.0);
#else
    return a;
#endif
}

#if LUT3D
// Trilinear lookup of the 3D LUT at codes `rgb` (texelFetch of the 8 corners).
vec3 apply_lut3d(vec3 rgb) {
    float top = float(u_lut3d_size - 1);
    vec3 position = rgb / 255.0 * top;
    vec3 lower = min(floor(position), vec3(top - 1.0));
    vec3 t = position - lower;
    ivec3 i = ivec3(lower);
    vec3 result = vec3(0.0);
    for (int corner = 0; corner < 8; ++corner) {
        ivec3 corner_step = ivec3(corner & 1, (corner >> 1) & 1, (corner >> 2) & 1);
        vec3 w = mix(vec3(1.0) - t, t, vec3(corner_step));
        result += w.x * w.y * w.z * texelFetch(u_lut3d, i + corner_step, 0).rgb;
    }
    return clamp(floor(result * 255.0 + 0.5), 0.0, 255.0);
}
#endif

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy) - u_origin;
    int x = pixel.x;
    int py = pixel.y;                   // counted from the bottom, as GL rows are
    int y = u_panel_size.y - 1 - py;    // panel row, 0 = top
    vec4 column = texelFetch(u_columns_table, ivec2(x, 0), 0);
    vec4 row = texelFetch(u_rows_table, ivec2(y, 0), 0);
    vec3 phase = lens_phase(x, y, py, column.x, row.x);
    vec3 f = vec3(pick(phase, u_sources.x), pick(phase, u_sources.y), pick(phase, u_sources.z));
#if DRAW == 0
    vec3 codes = interlaced_codes(0, f, ivec2(column.y, row.y));
#elif DRAW == 1
    vec3 codes = interlaced_codes(1, f, ivec2(column.z, row.z));
#else
    vec3 first = interlaced_codes(0, f, ivec2(column.y, row.y));
    vec3 second = interlaced_codes(1, f, ivec2(column.z, row.z));
    vec3 codes = floor((1.0 - u_mix) * first + u_mix * second + 0.5);
#endif
#if LUT3D
    codes = apply_lut3d(codes);
#endif
#if TONE
    codes = codes_of(vec3(texelFetch(u_tone, ivec2(int(codes.r), 0), 0).r,
                          texelFetch(u_tone, ivec2(int(codes.g), 0), 0).g,
                          texelFetch(u_tone, ivec2(int(codes.b), 0), 0).b));
#endif
    o_color = vec4(codes / 255.0, 1.0);
}
