/*
 * skysvd.h - C API of the skysvd runtime (libskysvd).
 *
 * A compressed clear-sky model (.skysvd): the sky's radiance tabulated over viewpoint
 * altitude, sun elevation and direction, stored as a truncated SVD
 * I(h, phi_sun, theta, phi) ~= sum_k s_k(h, phi_sun) t_k(theta, phi). Per frame, reconstruct
 * the sky map at the viewpoint (skysvd_sky_map, ~0.1 ms for a full-size model) and look up
 * directions, the sun, irradiance and spherical harmonics. A model with an aerial perspective
 * also answers the air between the eye and a surface (skysvd_aerial_volume_*: per frame one
 * volume, then one lookup per pixel) and the light on a surface point at its own altitude
 * (skysvd_surface_light).
 *
 * Build: cargo build --release -p skysvd-c  ->  target/release/libskysvd.so (and .a)
 * Link:  cc -std=c99 -Iinclude app.c -Ltarget/release -lskysvd -Wl,-rpath,$PWD/target/release
 * Guide: docs/embedding.md, section "C".
 *
 * Conventions (docs/conventions.md):
 *  - Units: metres, radians. Radiance is linear sRGB (CIE 1931-weighted) in W m^-2 sr^-1;
 *    irradiance in W m^-2; luminance (cd/m^2) = 683 (0.2126729 r + 0.7151522 g + 0.0721750 b).
 *  - World frame: x east, y north, z up. Azimuths are compass bearings, clockwise from north
 *    (north 0, east pi/2): direction = (cos e sin a, cos e cos a, sin e).
 *  - Relative view azimuth = view bearing - sun bearing: 0 looks toward the sun. The sky is
 *    mirror-symmetric about the sun's vertical plane, so its sign does not matter.
 *  - Camera yaw = bearing of the view centre, pitch = its elevation; image right = yaw + 90 deg.
 *
 * Errors: functions returning int give SKYSVD_OK (0) or a SKYSVD_ERROR_* code, and leave
 * "function: what was wrong" in skysvd_last_error() on the calling thread. Loaders return
 * NULL on failure (the code is in skysvd_last_error_code()). NULL pointers, misaligned
 * pointers and too-small buffers are errors, never dereferenced; no Rust panic crosses the
 * boundary (it becomes SKYSVD_ERROR_PANIC). On failure, outputs are left untouched.
 *
 * Non-finite and out-of-range inputs follow the runtime: altitude and sun elevation clamp to
 * the model's axes (NaN -> the axis minimum); a non-finite view azimuth or elevation counts
 * as 0 (toward the sun, on the horizontal); a non-finite sun bearing of an irradiance or SH
 * query counts as 0; a zero or non-finite normal gives zero irradiance; a NaN or negative
 * segment distance counts as 0 (the eye), one of at least the view ray's length (INFINITY
 * included) is the whole ray. No output is NaN.
 * skysvd_render_display alone rejects a non-finite sun bearing and checks its camera.
 *
 * Threads: a model handle is immutable once loaded; any number of threads may call any
 * function on the same handle at once (skysvd_model_free excepted: no call may use the handle
 * during or after it). An aerial volume is written only by skysvd_aerial_volume_update (and
 * freed by _free): any number of threads may look it up at once between updates. Error
 * messages are per thread.
 */
#ifndef SKYSVD_H
#define SKYSVD_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Status codes. */
#define SKYSVD_OK 0
/* A required pointer argument was NULL. */
#define SKYSVD_ERROR_NULL 1
/* An argument is outside its domain (camera, projection, exposure, texel, misaligned pointer). */
#define SKYSVD_ERROR_INVALID 2
/* A file could not be read (missing, unreadable). */
#define SKYSVD_ERROR_IO 3
/* Bytes that are not a valid model: wrong magic, truncated, corrupt, inconsistent header. */
#define SKYSVD_ERROR_FORMAT 4
/* An output buffer is shorter than the result. */
#define SKYSVD_ERROR_BUFFER_TOO_SMALL 5
/* An internal error was caught at the boundary (a bug: please report it). */
#define SKYSVD_ERROR_PANIC 6
/* The model carries no aerial perspective (baked with --no-aerial, or compressed without it). */
#define SKYSVD_ERROR_NO_AERIAL 7

/* skysvd_camera_t.projection */
/* Perspective, fov_rad = horizontal field of view (< pi). */
#define SKYSVD_PROJECTION_PERSPECTIVE 0
/* Equidistant fisheye, fov_rad across the image's shorter side. */
#define SKYSVD_PROJECTION_FISHEYE 1
/* Equirectangular, the whole sphere (fov_rad must still be valid but is not used). */
#define SKYSVD_PROJECTION_EQUIRECT 2

/* A loaded model (opaque). */
typedef struct skysvd_model skysvd_model;

/* One frame's aerial perspective (opaque): the sky map and aerial volume of a viewpoint and sun. */
typedef struct skysvd_aerial_volume skysvd_aerial_volume;

/* The model's axes and sun disc (skysvd_model_info). */
typedef struct skysvd_model_info_t {
    size_t terms;                 /* SVD terms L, over all column groups */
    size_t altitude_count;        /* altitude samples, over [altitude_min_m, altitude_max_m] */
    double altitude_min_m;
    double altitude_max_m;
    size_t sun_elevation_count;   /* sun-elevation samples, over [min_rad, max_rad] */
    double sun_elevation_min_rad;
    double sun_elevation_max_rad;
    size_t azimuth_count;         /* sky-map columns: relative azimuth 0..pi */
    size_t elevation_count;       /* sky-map rows: elevation -pi/2..pi/2, horizon mid-map */
    double bottom_radius_m;       /* planet radius */
    double top_radius_m;          /* top of the atmosphere */
    double sun_angular_radius_rad;
    double limb_darkening_u;      /* I(mu)/I(1) = 1 - u (1 - mu) */
    double toa_irradiance_rgb[3]; /* solar irradiance above the atmosphere, W m^-2 */
    size_t aerial_terms;          /* aerial-perspective SVD terms; 0 (counts 0 too): none */
    size_t aerial_azimuth_count;  /* aerial directions: relative azimuth 0..pi */
    size_t aerial_elevation_count; /* aerial directions: elevation -pi/2..pi/2 */
    size_t aerial_distance_count; /* nodes along each view ray, eye and ray's end included */
} skysvd_model_info_t;

/* A camera of skysvd_render_display. */
typedef struct skysvd_camera_t {
    double yaw_rad;     /* bearing of the view centre, clockwise from north */
    double pitch_rad;   /* elevation of the view centre, -pi/2..pi/2 */
    double fov_rad;     /* field of view, (0, 2 pi); perspective: below pi */
    int32_t projection; /* SKYSVD_PROJECTION_* */
    uint32_t width;     /* pixels, 1..16384 */
    uint32_t height;    /* pixels, 1..16384 */
} skysvd_camera_t;

/* Viewpoint and sun of skysvd_render_display. */
typedef struct skysvd_scene_t {
    double altitude_m;
    double sun_elevation_rad;
    double sun_azimuth_rad; /* bearing of the sun, clockwise from north (finite) */
    int32_t draw_sun;       /* non-zero: draw the limb-darkened sun disc */
} skysvd_scene_t;

/* The library version, e.g. "0.1.0" (static storage). */
const char *skysvd_version(void);

/* This thread's last failure message, "function: what was wrong" ("" if none). Valid until
 * the next failing call on this thread; successful calls do not clear it. */
const char *skysvd_last_error(void);

/* This thread's last failure code (SKYSVD_OK if none), e.g. after a loader returned NULL. */
int skysvd_last_error_code(void);

/* Loads a .skysvd file. NULL on failure (NULL path, missing file, truncated or corrupt
 * file, unsupported version). Free with skysvd_model_free. */
skysvd_model *skysvd_model_load(const char *path);

/* Reads a model from the len bytes of a .skysvd file in memory. The bytes are copied: the
 * caller may free them on return. NULL on failure. */
skysvd_model *skysvd_model_load_bytes(const uint8_t *bytes, size_t len);

/* Frees a model; NULL is ignored. Not to be called twice, nor while another thread uses it. */
void skysvd_model_free(skysvd_model *model);

/* Fills *out with the model's axes and sun disc. */
int skysvd_model_info(const skysvd_model *m, skysvd_model_info_t *out);

/* The conditions the model shows: out_conditions[0..3] = visibility (km), total ozone (DU),
 * ground albedo, each NaN where the model's atmosphere does not define it; for a model family
 * (docs/formats.md) the selected ones. *out_axes (if not NULL) = the number of conditions a
 * family varies, 0 for a model of one atmosphere. */
int skysvd_model_conditions(const skysvd_model *m, double *out_conditions, size_t *out_axes);

/* Selects the conditions a model family shows: visibility (km), total ozone (DU), ground
 * albedo, NaN to keep a value; values clamp to the family's range. A condition the model does
 * not vary (every one, for a model of one atmosphere) must be NaN or the model's own, else
 * SKYSVD_ERROR_INVALID and the model is unchanged. Every later call on the handle answers at
 * these conditions. Not while another thread uses the handle. */
int skysvd_model_set_conditions(skysvd_model *m, double visibility_km, double ozone_du,
                                double ground_albedo);

/* Reconstructs the sky map at a viewpoint altitude (m) and sun elevation (rad):
 * I = row_scale * column_scale * f(sum_k s_k t_k), s_k interpolated bilinearly over the axes.
 * Layout [row][column][rgb], rows = elevation_count, columns = azimuth_count, linear sRGB
 * W m^-2 sr^-1. out_len counts floats and must be >= rows * columns * 3. The direction of a
 * texel is given by skysvd_texel_direction. */
int skysvd_sky_map(const skysvd_model *m, double altitude_m, double sun_elevation_rad,
                   float *out_rgb, size_t out_len);

/* The direction of sky-map texel (row, column) seen from altitude_m: relative azimuth in
 * [0, pi] and elevation in [-pi/2, pi/2], rad (the rows follow the horizon, which dips with
 * altitude). SKYSVD_ERROR_INVALID for a texel outside the map. */
int skysvd_texel_direction(const skysvd_model *m, double altitude_m, size_t row,
                           size_t column, double *out_relative_azimuth_rad,
                           double *out_elevation_rad);

/* Sky radiance (linear sRGB W m^-2 sr^-1) in one direction: view azimuth relative to the sun
 * and view elevation, rad; bilinear between texels. Reconstructs a sky map per call: for many
 * directions use skysvd_radiance_many (or skysvd_sky_map). */
int skysvd_radiance(const skysvd_model *m, double altitude_m, double sun_elevation_rad,
                    double view_azimuth_rad, double view_elevation_rad, float out_rgb[3]);

/* Sky radiance in n directions from one reconstruction: view_azimuth_rad[i] (relative to the
 * sun) and view_elevation_rad[i] give out_rgb[3i .. 3i+2]. out_len counts floats, >= 3n.
 * With n == 0 the pointers may be NULL. */
int skysvd_radiance_many(const skysvd_model *m, double altitude_m, double sun_elevation_rad,
                         const double *view_azimuth_rad, const double *view_elevation_rad,
                         size_t n, float *out_rgb, size_t out_len);

/* Radiance at the centre of the sun's disc, linear sRGB W m^-2 sr^-1:
 * L0 = T E_toa / (pi rho^2 (1 - u/3)); at angle a' toward the limb multiply by
 * 1 - u (1 - cos a'). The sky (skysvd_radiance) excludes the disc. */
int skysvd_sun_radiance(const skysvd_model *m, double altitude_m, double sun_elevation_rad,
                        float out_rgb[3]);

/* Solar irradiance on a surface facing the sun, linear sRGB W m^-2: E = T E_toa. On a
 * surface of unit normal n, multiply by max(0, n . s), s the sun's direction. */
int skysvd_sun_irradiance(const skysvd_model *m, double altitude_m, double sun_elevation_rad,
                          float out_rgb[3]);

/* Transmittance T from the viewpoint to the sun per channel, 0..1. */
int skysvd_sun_transmittance(const skysvd_model *m, double altitude_m,
                             double sun_elevation_rad, float out_rgb[3]);

/* Sky irradiance (W m^-2, sun disc excluded) on a surface of world normal normal[3]
 * (x east, y north, z up; any length) for a sun at bearing sun_azimuth_rad:
 * E(n) = integral of L(w) max(0, n . w) dw over the whole sphere (ground light included). */
int skysvd_irradiance(const skysvd_model *m, double altitude_m, double sun_elevation_rad,
                      double sun_azimuth_rad, const double normal[3], float out_rgb[3]);

/* Order-2 spherical-harmonic coefficients of the sky's radiance, world frame, sun disc
 * excluded: L_lm = integral of L Y_lm dw, out_rgb[3k + c] for k = 0..8 in the order
 * Y00, Y1-1, Y10, Y11, Y2-2, Y2-1, Y20, Y21, Y22 (real SH, Sloan's basis:
 * 0.282095; 0.488603 (y, z, x); 1.092548 xy, 1.092548 yz, 0.315392 (3z^2 - 1),
 * 1.092548 xz, 0.546274 (x^2 - y^2)). */
int skysvd_sh9(const skysvd_model *m, double altitude_m, double sun_elevation_rad,
               double sun_azimuth_rad, float out_rgb[27]);

/* Irradiance (W m^-2) on a surface of world normal normal[3] from SH coefficients as
 * skysvd_sh9 writes them: E(n) = sum A_l L_lm Y_lm(n), A_0 = pi, A_1 = 2 pi/3, A_2 = pi/4
 * (Ramamoorthi & Hanrahan 2001): an order-2 approximation of skysvd_irradiance, exact only
 * for a sky of order <= 2 (a bright horizon band can put it off by ten per cent or more). */
int skysvd_sh9_irradiance(const float sh_rgb[27], const double normal[3], float out_rgb[3]);

/* The auto-exposure key L98 of the sky map at a viewpoint: the solid-angle-weighted 98th
 * percentile of Y = 0.2126729 r + 0.7151522 g + 0.0721750 b over the texels above the
 * geometric horizon, W m^-2 sr^-1. Auto exposure = 1 / L98. */
int skysvd_l98(const skysvd_model *m, double altitude_m, double sun_elevation_rad,
               double *out_l98);

/* The 8-bit display code of an exposed linear value x = exposure * radiance:
 * round(255 sRGB(1 - exp(-x))); 0 for NaN or x <= 0. */
uint8_t skysvd_display_code(double x);

/* The exposure multiplier of a photographic EV100 for radiance in W m^-2 sr^-1:
 * 683 / (1.2 * 2^EV100) (saturation at 1.2 * 2^EV100 cd/m^2). */
double skysvd_exposure_from_ev100(double ev100);

/* Renders a display frame: row-major 8-bit sRGB, 3 bytes a pixel, top row first, code of
 * each channel round(255 sRGB(1 - exp(-exposure_scale * radiance))) (a table within 0.1
 * code), sky plus the sun disc if scene->draw_sun. out_len counts bytes,
 * >= width * height * 3. exposure_scale must be finite and > 0 (auto exposure:
 * 1 / skysvd_l98; photographic: skysvd_exposure_from_ev100). Pixels outside a fisheye
 * circle are 0. Uses the CPU's threads and vector units. */
int skysvd_render_display(const skysvd_model *m, const skysvd_camera_t *camera,
                          const skysvd_scene_t *scene, double exposure_scale,
                          uint8_t *out_rgb8, size_t out_len);

/* ---- Aerial perspective (models baked and compressed with one) ----
 *
 * A surface at distance d along a view ray is seen through the first d metres of air:
 *   L_seen = L_surface * T + L_in
 * with T the segment's transmittance (0..1 per channel) and L_in the light it scatters toward
 * the eye (linear sRGB W m^-2 sr^-1, all orders; docs/aerial-perspective.md). Models without
 * one give SKYSVD_ERROR_NO_AERIAL. View azimuths are relative to the sun, as for the sky. */

/* 1 if the model carries an aerial perspective, 0 if not (a NULL model gives 0 and records
 * SKYSVD_ERROR_NULL). */
int skysvd_has_aerial(const skysvd_model *m);

/* In-scatter and transmittance of the first distance_m metres of one view ray. Reconstructs a
 * sky map and an aerial volume per call: for many pixels use skysvd_aerial_volume_*. */
int skysvd_aerial_perspective(const skysvd_model *m, double altitude_m,
                              double sun_elevation_rad, double view_azimuth_rad,
                              double view_elevation_rad, double distance_m,
                              float out_inscatter[3], float out_transmittance[3]);

/* A volume for a viewpoint and sun (~ a sky-map reconstruction's cost, plus the aerial
 * volume's). NULL on failure (NULL model, SKYSVD_ERROR_NO_AERIAL). Free with
 * skysvd_aerial_volume_free. */
skysvd_aerial_volume *skysvd_aerial_volume_create(const skysvd_model *m, double altitude_m,
                                                  double sun_elevation_rad);

/* Rebuilds the volume for a new viewpoint and sun (once per frame) in its own storage. On
 * failure it keeps its previous frame. No other call may use the volume meanwhile. */
int skysvd_aerial_volume_update(skysvd_aerial_volume *volume, const skysvd_model *m,
                                double altitude_m, double sun_elevation_rad);

/* Frees a volume; NULL is ignored. */
void skysvd_aerial_volume_free(skysvd_aerial_volume *volume);

/* In-scatter and transmittance of one segment from the volume's frame: view azimuth relative to
 * the sun and elevation (rad), distance (m). Bilinear over directions, linear between distance
 * nodes; a distance of at least the view ray's length (to the ground or the top; INFINITY)
 * gives exactly the sky's radiance and the whole ray's transmittance. */
int skysvd_aerial_volume_lookup(const skysvd_aerial_volume *volume, double view_azimuth_rad,
                                double view_elevation_rad, double distance_m,
                                float out_inscatter[3], float out_transmittance[3]);

/* n segments from the volume: view_azimuth_rad[i], view_elevation_rad[i], distance_m[i] give
 * out_inscatter[3i .. 3i+2] and out_transmittance[3i .. 3i+2]. Each length counts floats,
 * >= 3n. With n == 0 the pointers may be NULL. */
int skysvd_aerial_volume_lookup_many(const skysvd_aerial_volume *volume,
                                     const double *view_azimuth_rad,
                                     const double *view_elevation_rad,
                                     const double *distance_m, size_t n, float *out_inscatter,
                                     size_t inscatter_len, float *out_transmittance,
                                     size_t transmittance_len);

/* The light on a surface point at altitude_m, the sun at sun_elevation_rad above that point's
 * horizon and at bearing sun_azimuth_rad, for a world normal normal[3] (x east, y north, z up;
 * any length): transmittance T to the sun, solar irradiance T E_toa facing the sun (times
 * max(0, n . s) on the surface), and sky irradiance E(n) from the model's order-2 SH at that
 * altitude (W m^-2, sun disc excluded). No sky map is reconstructed (about 0.5 us a point). */
int skysvd_surface_light(const skysvd_model *m, double altitude_m, double sun_elevation_rad,
                         double sun_azimuth_rad, const double normal[3],
                         float out_sun_transmittance[3], float out_sun_irradiance[3],
                         float out_sky_irradiance[3]);

#ifdef __cplusplus
}
#endif

#endif /* SKYSVD_H */
