/*
 * errors.c - bad input through the C API: every call must fail with the right code and a
 * message naming what was wrong, leave its outputs untouched, and never crash; non-finite
 * inputs must give finite outputs.
 *
 *   errors MODEL.skysvd TRUNCATED.skysvd MISSING_PATH NO_AERIAL.skysvd
 *
 * MODEL carries an aerial perspective, NO_AERIAL is a model without one.
 *
 * Run by crates/skysvd-c/tests/c_api.rs. Prints one line per case and "N passed, M failed";
 * exits non-zero on any failure.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "skysvd.h"

static int passed, failed;

/* A call returned `rc`; it should be `want`, with a message containing `needle`. */
static void expect(const char *name, int rc, int want, const char *needle) {
    const char *message = skysvd_last_error();
    int ok = rc == want && (want == SKYSVD_OK || (strstr(message, needle) != NULL &&
                                                  skysvd_last_error_code() == want));
    printf("%s %s: rc %d (want %d): %s\n", ok ? "ok  " : "FAIL", name, rc, want,
           want == SKYSVD_OK ? "" : message);
    if (ok)
        passed++;
    else
        failed++;
}

static void expect_true(const char *name, int ok) {
    printf("%s %s\n", ok ? "ok  " : "FAIL", name);
    if (ok)
        passed++;
    else
        failed++;
}

static int all_finite(const float *v, size_t n) {
    for (size_t i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* A loader returned `m`: it should be NULL with code `want` and `needle` in the message. */
static void expect_load_fails(const char *name, skysvd_model *m, int want, const char *needle) {
    expect(name, m ? SKYSVD_OK : skysvd_last_error_code(), want, needle);
    skysvd_model_free(m);
}

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: %s MODEL TRUNCATED MISSING NO_AERIAL\n", argv[0]);
        return 2;
    }
    expect_load_fails("load NULL path", skysvd_model_load(NULL), SKYSVD_ERROR_NULL,
                      "skysvd_model_load: path is NULL");
    expect_load_fails("load missing file", skysvd_model_load(argv[3]), SKYSVD_ERROR_IO, argv[3]);
    expect_load_fails("load truncated file", skysvd_model_load(argv[2]), SKYSVD_ERROR_FORMAT,
                      "truncated");
    expect_load_fails("load_bytes NULL", skysvd_model_load_bytes(NULL, 16), SKYSVD_ERROR_NULL,
                      "bytes is NULL");
    const uint8_t junk[32] = "this is not a sky model at all.";
    expect_load_fails("load_bytes junk", skysvd_model_load_bytes(junk, sizeof junk),
                      SKYSVD_ERROR_FORMAT, "wrong magic");
    expect_load_fails("load_bytes empty", skysvd_model_load_bytes(junk, 0), SKYSVD_ERROR_FORMAT,
                      "truncated");
    skysvd_model_free(NULL);
    expect_true("free(NULL) is a no-op", 1);

    skysvd_model *m = skysvd_model_load(argv[1]);
    if (!m) {
        printf("FAIL cannot load %s: %s\n", argv[1], skysvd_last_error());
        return 1;
    }
    skysvd_model_info_t info;
    expect("info NULL model", skysvd_model_info(NULL, &info), SKYSVD_ERROR_NULL,
           "skysvd_model_info: model is NULL");
    expect("info NULL out", skysvd_model_info(m, NULL), SKYSVD_ERROR_NULL, "out is NULL");
    expect("info", skysvd_model_info(m, &info), SKYSVD_OK, "");
    /* A failure's message stays until the next failure. */
    expect("message survives a success", SKYSVD_ERROR_NULL, SKYSVD_ERROR_NULL, "out is NULL");

    const size_t need = info.elevation_count * info.azimuth_count * 3;
    float *map = malloc((need + 1) * sizeof *map);
    if (!map) return 1;
    for (size_t i = 0; i <= need; i++) map[i] = -7.0f;
    expect("sky_map NULL model", skysvd_sky_map(NULL, 1000, 0.3, map, need), SKYSVD_ERROR_NULL,
           "model is NULL");
    expect("sky_map NULL out", skysvd_sky_map(m, 1000, 0.3, NULL, need), SKYSVD_ERROR_NULL,
           "out_rgb is NULL");
    expect("sky_map short buffer", skysvd_sky_map(m, 1000, 0.3, map, need - 1),
           SKYSVD_ERROR_BUFFER_TOO_SMALL, "out_rgb holds");
    expect_true("a failed call leaves its output untouched", map[0] == -7.0f);
    expect("sky_map", skysvd_sky_map(m, 1000, 0.3, map, need + 1), SKYSVD_OK, "");
    expect_true("sky_map writes rows*columns*3 floats, not more",
                map[need] == -7.0f && map[need - 1] != -7.0f && all_finite(map, need));
    expect("sky_map NaN altitude and sun", skysvd_sky_map(m, NAN, NAN, map, need), SKYSVD_OK,
           "");
    expect_true("sky_map of NaN inputs is finite", all_finite(map, need));
    expect("sky_map infinite inputs", skysvd_sky_map(m, INFINITY, -INFINITY, map, need),
           SKYSVD_OK, "");
    expect_true("sky_map of infinite inputs is finite", all_finite(map, need));

    double az, el;
    expect("texel_direction outside", skysvd_texel_direction(m, 0, info.elevation_count, 0, &az,
                                                             &el),
           SKYSVD_ERROR_INVALID, "outside the");
    expect("texel_direction NULL out", skysvd_texel_direction(m, 0, 0, 0, &az, NULL),
           SKYSVD_ERROR_NULL, "out_elevation_rad is NULL");
    expect("texel_direction", skysvd_texel_direction(m, 0, info.elevation_count - 1,
                                                     info.azimuth_count - 1, &az, &el),
           SKYSVD_OK, "");
    expect_true("last texel looks up at the zenith, away from the sun",
                fabs(el - 1.5707963267948966) < 1e-12 && fabs(az - 3.141592653589793) < 1e-12);

    float rgb[3] = {-7, -7, -7};
    expect("radiance NULL model", skysvd_radiance(NULL, 0, 0, 0, 0, rgb), SKYSVD_ERROR_NULL,
           "skysvd_radiance: model is NULL");
    expect("radiance NULL out", skysvd_radiance(m, 0, 0, 0, 0, NULL), SKYSVD_ERROR_NULL,
           "out_rgb is NULL");
    expect_true("radiance output untouched", rgb[0] == -7.0f);
    expect("radiance NaN everything", skysvd_radiance(m, NAN, NAN, NAN, NAN, rgb), SKYSVD_OK,
           "");
    expect_true("radiance of NaN inputs is finite", all_finite(rgb, 3));
    expect("radiance infinite direction",
           skysvd_radiance(m, 1000, 0.3, INFINITY, -INFINITY, rgb), SKYSVD_OK, "");
    expect_true("radiance of an infinite direction is finite", all_finite(rgb, 3));

    const double azimuths[2] = {0.0, NAN}, elevations[2] = {0.5, INFINITY};
    float many[6];
    expect("radiance_many NULL azimuths",
           skysvd_radiance_many(m, 0, 0, NULL, elevations, 2, many, 6), SKYSVD_ERROR_NULL,
           "view_azimuth_rad is NULL");
    expect("radiance_many NULL out",
           skysvd_radiance_many(m, 0, 0, azimuths, elevations, 2, NULL, 6), SKYSVD_ERROR_NULL,
           "out_rgb is NULL");
    expect("radiance_many short buffer",
           skysvd_radiance_many(m, 0, 0, azimuths, elevations, 2, many, 5),
           SKYSVD_ERROR_BUFFER_TOO_SMALL, "5 values, 6 are needed");
    expect("radiance_many n = 0 with NULLs",
           skysvd_radiance_many(m, 0, 0, NULL, NULL, 0, NULL, 0), SKYSVD_OK, "");
    expect("radiance_many overflowing n",
           skysvd_radiance_many(m, 0, 0, azimuths, elevations, (size_t)-1 / 2, many, 6),
           SKYSVD_ERROR_INVALID, "overflow");
    expect("radiance_many", skysvd_radiance_many(m, 0, 0, azimuths, elevations, 2, many, 6),
           SKYSVD_OK, "");
    expect_true("radiance_many of NaN directions is finite", all_finite(many, 6));

    expect("sun_radiance NULL model", skysvd_sun_radiance(NULL, 0, 0, rgb), SKYSVD_ERROR_NULL,
           "model is NULL");
    expect("sun_irradiance NULL out", skysvd_sun_irradiance(m, 0, 0, NULL), SKYSVD_ERROR_NULL,
           "skysvd_sun_irradiance: out_rgb is NULL");
    expect("sun_transmittance NaN", skysvd_sun_transmittance(m, NAN, NAN, rgb), SKYSVD_OK, "");
    expect_true("sun_transmittance of NaN inputs is finite", all_finite(rgb, 3));

    const double up[3] = {0, 0, 1}, bad_normal[3] = {NAN, 0, 1};
    expect("irradiance NULL normal", skysvd_irradiance(m, 0, 0.3, 0, NULL, rgb),
           SKYSVD_ERROR_NULL, "normal is NULL");
    expect("irradiance NULL out", skysvd_irradiance(m, 0, 0.3, 0, up, NULL), SKYSVD_ERROR_NULL,
           "out_rgb is NULL");
    expect("irradiance NaN normal", skysvd_irradiance(m, 0, 0.3, 0, bad_normal, rgb), SKYSVD_OK,
           "");
    expect_true("irradiance on a NaN normal is zero", rgb[0] == 0 && rgb[1] == 0 && rgb[2] == 0);

    float sh[27];
    expect("sh9 NULL out", skysvd_sh9(m, 0, 0.3, 0, NULL), SKYSVD_ERROR_NULL, "out_rgb is NULL");
    expect("sh9 NaN sun bearing", skysvd_sh9(m, 0, 0.3, NAN, sh), SKYSVD_OK, "");
    expect_true("sh9 of a NaN sun bearing is finite", all_finite(sh, 27));
    expect("sh9_irradiance NULL sh", skysvd_sh9_irradiance(NULL, up, rgb), SKYSVD_ERROR_NULL,
           "sh_rgb is NULL");

    double l98;
    expect("l98 NULL out", skysvd_l98(m, 0, 0.3, NULL), SKYSVD_ERROR_NULL, "out_l98 is NULL");
    expect("l98 NULL model", skysvd_l98(NULL, 0, 0.3, &l98), SKYSVD_ERROR_NULL, "model is NULL");
    expect("l98", skysvd_l98(m, 0, 0.3, &l98), SKYSVD_OK, "");
    expect_true("l98 is finite and positive", isfinite(l98) && l98 > 0);
    expect_true("display_code(NaN) is 0", skysvd_display_code(NAN) == 0);
    expect_true("display_code(inf) is 255", skysvd_display_code(INFINITY) == 255);

    skysvd_camera_t camera = {0.0, 0.1, 1.2, SKYSVD_PROJECTION_PERSPECTIVE, 16, 8};
    skysvd_scene_t scene = {1000, 0.3, 0.5, 1};
    uint8_t frame[16 * 8 * 3];
    const size_t frame_len = sizeof frame;
    expect("render NULL model", skysvd_render_display(NULL, &camera, &scene, 1, frame, frame_len),
           SKYSVD_ERROR_NULL, "model is NULL");
    expect("render NULL camera", skysvd_render_display(m, NULL, &scene, 1, frame, frame_len),
           SKYSVD_ERROR_NULL, "camera is NULL");
    expect("render NULL scene", skysvd_render_display(m, &camera, NULL, 1, frame, frame_len),
           SKYSVD_ERROR_NULL, "scene is NULL");
    expect("render NULL out", skysvd_render_display(m, &camera, &scene, 1, NULL, frame_len),
           SKYSVD_ERROR_NULL, "out_rgb8 is NULL");
    expect("render short buffer",
           skysvd_render_display(m, &camera, &scene, 1, frame, frame_len - 1),
           SKYSVD_ERROR_BUFFER_TOO_SMALL, "out_rgb8 holds");
    expect("render zero exposure", skysvd_render_display(m, &camera, &scene, 0, frame, frame_len),
           SKYSVD_ERROR_INVALID, "exposure_scale");
    expect("render NaN exposure",
           skysvd_render_display(m, &camera, &scene, NAN, frame, frame_len),
           SKYSVD_ERROR_INVALID, "exposure_scale");
    scene.sun_azimuth_rad = NAN;
    expect("render NaN sun bearing",
           skysvd_render_display(m, &camera, &scene, 1, frame, frame_len),
           SKYSVD_ERROR_INVALID, "sun_azimuth_rad");
    scene.sun_azimuth_rad = 0.5;
    camera.projection = 7;
    expect("render unknown projection",
           skysvd_render_display(m, &camera, &scene, 1, frame, frame_len),
           SKYSVD_ERROR_INVALID, "projection 7");
    camera.projection = SKYSVD_PROJECTION_PERSPECTIVE;
    camera.fov_rad = 3.5;
    expect("render perspective of 200 deg",
           skysvd_render_display(m, &camera, &scene, 1, frame, frame_len),
           SKYSVD_ERROR_INVALID, "field of view");
    camera.fov_rad = 1.2;
    camera.width = 0;
    expect("render empty image", skysvd_render_display(m, &camera, &scene, 1, frame, frame_len),
           SKYSVD_ERROR_INVALID, "image size");
    camera.width = 16;
    camera.pitch_rad = NAN;
    expect("render NaN pitch", skysvd_render_display(m, &camera, &scene, 1, frame, frame_len),
           SKYSVD_ERROR_INVALID, "pitch");
    camera.pitch_rad = 0.1;
    scene.altitude_m = NAN;
    scene.sun_elevation_rad = NAN;
    expect("render NaN altitude and sun elevation (clamped)",
           skysvd_render_display(m, &camera, &scene, 1, frame, frame_len), SKYSVD_OK, "");

    /* The aerial perspective. */
    skysvd_model *plain = skysvd_model_load(argv[4]);
    if (!plain) {
        printf("FAIL cannot load %s: %s\n", argv[4], skysvd_last_error());
        return 1;
    }
    float tr[3] = {-7, -7, -7}, e[3] = {-7, -7, -7};
    rgb[0] = -7.0f;
    expect_true("has_aerial: yes", skysvd_has_aerial(m) == 1);
    expect_true("has_aerial: no", skysvd_has_aerial(plain) == 0);
    expect("has_aerial NULL", skysvd_has_aerial(NULL), SKYSVD_OK, "");
    expect("has_aerial NULL records", skysvd_last_error_code(), SKYSVD_ERROR_NULL,
           "skysvd_has_aerial: model is NULL");
    expect_true("info: aerial counts",
                info.aerial_terms > 0 && info.aerial_distance_count >= 2);
    skysvd_model_info_t plain_info;
    skysvd_model_info(plain, &plain_info);
    expect_true("info without aerial: zeros",
                plain_info.aerial_terms == 0 && plain_info.aerial_azimuth_count == 0);
    expect("aerial_perspective without aerial",
           skysvd_aerial_perspective(plain, 0, 0.3, 0, 0, 1e3, rgb, tr), SKYSVD_ERROR_NO_AERIAL,
           "skysvd_aerial_perspective: the model has no aerial perspective");
    expect_true("aerial_perspective failure leaves outputs", rgb[0] == -7.0f && tr[0] == -7.0f);
    expect("surface_light without aerial",
           skysvd_surface_light(plain, 0, 0.3, 0, up, tr, e, rgb), SKYSVD_ERROR_NO_AERIAL,
           "no aerial perspective");
    skysvd_aerial_volume *none = skysvd_aerial_volume_create(plain, 0, 0.3);
    expect("volume_create without aerial", none ? SKYSVD_OK : skysvd_last_error_code(),
           SKYSVD_ERROR_NO_AERIAL, "skysvd_aerial_volume_create: the model has no aerial");
    skysvd_aerial_volume_free(none);
    skysvd_aerial_volume *nul = skysvd_aerial_volume_create(NULL, 0, 0.3);
    expect("volume_create NULL model", nul ? SKYSVD_OK : skysvd_last_error_code(),
           SKYSVD_ERROR_NULL, "model is NULL");
    skysvd_aerial_volume_free(nul);
    skysvd_aerial_volume_free(NULL);
    expect_true("volume_free(NULL) is a no-op", 1);
    expect("aerial_perspective NULL model",
           skysvd_aerial_perspective(NULL, 0, 0.3, 0, 0, 1e3, rgb, tr), SKYSVD_ERROR_NULL,
           "model is NULL");
    expect("aerial_perspective NULL out",
           skysvd_aerial_perspective(m, 0, 0.3, 0, 0, 1e3, rgb, NULL), SKYSVD_ERROR_NULL,
           "out_transmittance is NULL");
    expect("aerial_perspective NaN everything",
           skysvd_aerial_perspective(m, NAN, NAN, NAN, NAN, NAN, rgb, tr), SKYSVD_OK, "");
    expect_true("aerial_perspective of NaN inputs is the eye",
                rgb[0] == 0 && rgb[1] == 0 && rgb[2] == 0 && tr[0] == 1 && tr[2] == 1);
    expect("aerial_perspective infinite distance",
           skysvd_aerial_perspective(m, 1000, 0.3, 0.5, 0.2, INFINITY, rgb, tr), SKYSVD_OK, "");
    float sky[3];
    skysvd_radiance(m, 1000, 0.3, 0.5, 0.2, sky);
    expect_true("an infinite distance is the sky",
                rgb[0] == sky[0] && rgb[1] == sky[1] && rgb[2] == sky[2] && all_finite(tr, 3));

    skysvd_aerial_volume *v = skysvd_aerial_volume_create(m, 1000, 0.3);
    expect("volume_create", v ? SKYSVD_OK : skysvd_last_error_code(), SKYSVD_OK, "");
    if (!v) return 1;
    expect("volume_update NULL volume", skysvd_aerial_volume_update(NULL, m, 0, 0.3),
           SKYSVD_ERROR_NULL, "skysvd_aerial_volume_update: volume is NULL");
    expect("volume_update without aerial", skysvd_aerial_volume_update(v, plain, 0, 0.3),
           SKYSVD_ERROR_NO_AERIAL, "no aerial perspective");
    expect("volume_update infinite inputs", skysvd_aerial_volume_update(v, m, INFINITY, -INFINITY),
           SKYSVD_OK, "");
    expect("lookup NULL volume", skysvd_aerial_volume_lookup(NULL, 0, 0, 1e3, rgb, tr),
           SKYSVD_ERROR_NULL, "skysvd_aerial_volume_lookup: volume is NULL");
    expect("lookup NULL out", skysvd_aerial_volume_lookup(v, 0, 0, 1e3, NULL, tr),
           SKYSVD_ERROR_NULL, "out_inscatter is NULL");
    expect("lookup negative distance", skysvd_aerial_volume_lookup(v, 0, 0, -5, rgb, tr),
           SKYSVD_OK, "");
    expect_true("a negative distance is the eye", rgb[1] == 0 && tr[1] == 1);
    const double distances[2] = {500.0, NAN};
    float ins[6], trs[6];
    for (int i = 0; i < 6; i++) ins[i] = trs[i] = -7.0f;
    expect("lookup_many short inscatter",
           skysvd_aerial_volume_lookup_many(v, azimuths, elevations, distances, 2, ins, 5, trs, 6),
           SKYSVD_ERROR_BUFFER_TOO_SMALL, "out_inscatter holds 5 values, 6 are needed");
    expect("lookup_many short transmittance",
           skysvd_aerial_volume_lookup_many(v, azimuths, elevations, distances, 2, ins, 6, trs, 1),
           SKYSVD_ERROR_BUFFER_TOO_SMALL, "out_transmittance holds 1 values, 6 are needed");
    expect_true("lookup_many failures leave outputs", ins[0] == -7.0f && trs[0] == -7.0f);
    expect("lookup_many NULL distances",
           skysvd_aerial_volume_lookup_many(v, azimuths, elevations, NULL, 2, ins, 6, trs, 6),
           SKYSVD_ERROR_NULL, "distance_m is NULL");
    expect("lookup_many overflowing n",
           skysvd_aerial_volume_lookup_many(v, azimuths, elevations, distances, (size_t)-1 / 2,
                                            ins, 6, trs, 6),
           SKYSVD_ERROR_INVALID, "overflow");
    expect("lookup_many n = 0 with NULLs",
           skysvd_aerial_volume_lookup_many(v, NULL, NULL, NULL, 0, NULL, 0, NULL, 0), SKYSVD_OK,
           "");
    expect("lookup_many NaN inputs",
           skysvd_aerial_volume_lookup_many(v, azimuths, elevations, distances, 2, ins, 6, trs, 6),
           SKYSVD_OK, "");
    expect_true("lookup_many of NaN inputs is finite", all_finite(ins, 6) && all_finite(trs, 6));
    skysvd_aerial_volume_free(v);

    expect("surface_light NULL model", skysvd_surface_light(NULL, 0, 0.3, 0, up, tr, e, rgb),
           SKYSVD_ERROR_NULL, "model is NULL");
    expect("surface_light NULL normal", skysvd_surface_light(m, 0, 0.3, 0, NULL, tr, e, rgb),
           SKYSVD_ERROR_NULL, "normal is NULL");
    expect("surface_light NULL out", skysvd_surface_light(m, 0, 0.3, 0, up, tr, e, NULL),
           SKYSVD_ERROR_NULL, "out_sky_irradiance is NULL");
    expect("surface_light NaN normal", skysvd_surface_light(m, NAN, NAN, NAN, bad_normal, tr, e,
                                                            rgb),
           SKYSVD_OK, "");
    expect_true("surface_light on a NaN normal: zero sky light, finite sun",
                rgb[0] == 0 && rgb[2] == 0 && all_finite(tr, 3) && all_finite(e, 3));
    skysvd_model_free(plain);

    free(map);
    skysvd_model_free(m);
    printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
