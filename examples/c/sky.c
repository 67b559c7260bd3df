/*
 * sky.c - a tour of the skysvd C API.
 *
 *   sky MODEL.skysvd [FRAME.ppm]
 *
 * Loads a model, prints its axes, the sky's radiance at the zenith and on the horizon at
 * 1000 m with the sun 20 degrees up, the sun's radiance, the irradiance on an up-facing
 * surface and the sky's SH coefficients, and (for a model with an aerial perspective) a
 * terrain point 25 km away lit at its own altitude and seen through the air; with a second
 * argument, writes a small display frame (auto exposure) as a binary PPM.
 *
 * Build (from the repository root, after cargo build --release -p skysvd-c):
 *   cc -std=c99 -Wall -Wextra -Iinclude examples/c/sky.c -o sky \
 *      -Ltarget/release -lskysvd -Wl,-rpath,$PWD/target/release
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "skysvd.h"

#define PI 3.14159265358979323846

static int fail(const char *what) {
    fprintf(stderr, "sky: %s failed: %s\n", what, skysvd_last_error());
    return 1;
}

static int write_ppm(const char *path, const uint8_t *rgb, uint32_t width, uint32_t height) {
    FILE *f = fopen(path, "wb");
    if (!f) {
        fprintf(stderr, "sky: cannot write %s\n", path);
        return 1;
    }
    size_t n = (size_t)width * height * 3;
    int ok = fprintf(f, "P6\n%u %u\n255\n", (unsigned)width, (unsigned)height) > 0 &&
             fwrite(rgb, 1, n, f) == n;
    ok = (fclose(f) == 0) && ok;
    if (!ok) {
        fprintf(stderr, "sky: error writing %s\n", path);
        return 1;
    }
    return 0;
}

/*
 * A flat field 25 km away at bearing 200 deg, 1 deg below the horizontal: its altitude and its
 * own sun elevation from the planet's curvature, its light from skysvd_surface_light (a grey
 * Lambertian surface of albedo 0.15: L = albedo / pi * (E_sun cos + E_sky)), then the air
 * between it and the eye from an aerial volume: L_seen = L * T + L_in. A renderer builds the
 * volume once per frame and looks up every terrain pixel. Returns non-zero on failure.
 */
static int fog_terrain_point(const skysvd_model *model, const skysvd_model_info_t *info,
                             double altitude_m, double sun_elevation_rad,
                             double sun_azimuth_rad) {
    if (!skysvd_has_aerial(model)) {
        printf("\nno aerial perspective in this model (bake without --no-aerial)\n");
        return 0;
    }
    const double distance_m = 25e3, bearing = 200.0 * PI / 180.0, view_el = -1.0 * PI / 180.0;
    /* Eye at (0, 0, r) in its east-north-up frame; the point p = eye + d v. */
    const double r = info->bottom_radius_m + altitude_m;
    const double v[3] = {cos(view_el) * sin(bearing), cos(view_el) * cos(bearing), sin(view_el)};
    const double p[3] = {distance_m * v[0], distance_m * v[1], r + distance_m * v[2]};
    const double rp = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    const double point_altitude_m = rp - info->bottom_radius_m;
    /* The sun's elevation above the point's own horizon: asin(s . up_p). (Its bearing there
     * differs by less than d / R, about 0.2 deg: kept.) */
    const double s[3] = {cos(sun_elevation_rad) * sin(sun_azimuth_rad),
                         cos(sun_elevation_rad) * cos(sun_azimuth_rad), sin(sun_elevation_rad)};
    const double point_sun_el = asin((s[0] * p[0] + s[1] * p[1] + s[2] * p[2]) / rp);
    const double up[3] = {0.0, 0.0, 1.0};
    float sun_t[3], sun_e[3], sky_e[3];
    if (skysvd_surface_light(model, point_altitude_m, point_sun_el, sun_azimuth_rad, up, sun_t,
                             sun_e, sky_e) != SKYSVD_OK)
        return fail("skysvd_surface_light");
    const double albedo = 0.15, cos_sun = point_sun_el > 0 ? sin(point_sun_el) : 0.0;
    float surface[3];
    for (int c = 0; c < 3; c++)
        surface[c] = (float)(albedo / PI * (sun_e[c] * cos_sun + sky_e[c]));

    skysvd_aerial_volume *volume =
        skysvd_aerial_volume_create(model, altitude_m, sun_elevation_rad);
    if (!volume) return fail("skysvd_aerial_volume_create");
    float inscatter[3], transmittance[3];
    int rc = skysvd_aerial_volume_lookup(volume, bearing - sun_azimuth_rad, view_el, distance_m,
                                         inscatter, transmittance);
    skysvd_aerial_volume_free(volume);
    if (rc != SKYSVD_OK) return fail("skysvd_aerial_volume_lookup");
    printf("\nterrain point 25 km away at bearing 200 deg, 1 deg down: altitude %.0f m, sun "
           "%.2f deg above its horizon\n",
           point_altitude_m, point_sun_el * 180 / PI);
    printf("  lit (albedo %.2f): sun %.3f %.3f %.3f, sky %.3f %.3f %.3f W m^-2 -> radiance "
           "%.5f %.5f %.5f\n",
           albedo, sun_e[0] * cos_sun, sun_e[1] * cos_sun, sun_e[2] * cos_sun, sky_e[0],
           sky_e[1], sky_e[2], surface[0], surface[1], surface[2]);
    printf("  air: transmittance %.4f %.4f %.4f, in-scatter %.5f %.5f %.5f W m^-2 sr^-1\n",
           transmittance[0], transmittance[1], transmittance[2], inscatter[0], inscatter[1],
           inscatter[2]);
    printf("  seen through the air %.5f %.5f %.5f W m^-2 sr^-1\n",
           surface[0] * transmittance[0] + inscatter[0],
           surface[1] * transmittance[1] + inscatter[1],
           surface[2] * transmittance[2] + inscatter[2]);
    return 0;
}

int main(int argc, char **argv) {
    if (argc < 2 || argc > 3) {
        fprintf(stderr, "usage: %s MODEL.skysvd [FRAME.ppm]\n", argv[0]);
        return 2;
    }
    printf("skysvd %s\n", skysvd_version());
    skysvd_model *model = skysvd_model_load(argv[1]);
    if (!model) return fail("skysvd_model_load");

    int status = 1;
    uint8_t *frame = NULL;
    skysvd_model_info_t info;
    if (skysvd_model_info(model, &info) != SKYSVD_OK) {
        fail("skysvd_model_info");
        goto done;
    }
    printf("model %s: %zu terms; altitude %zu samples %.0f..%.0f m; "
           "sun elevation %zu samples %.2f..%.2f deg; sky map %zu rows x %zu columns\n",
           argv[1], info.terms, info.altitude_count, info.altitude_min_m, info.altitude_max_m,
           info.sun_elevation_count, info.sun_elevation_min_rad * 180 / PI,
           info.sun_elevation_max_rad * 180 / PI, info.elevation_count, info.azimuth_count);
    printf("planet %.0f m, atmosphere top %.0f m; sun radius %.4f deg, limb darkening u %.2f\n",
           info.bottom_radius_m, info.top_radius_m, info.sun_angular_radius_rad * 180 / PI,
           info.limb_darkening_u);

    /* The viewpoint: 1000 m up, the sun 20 degrees above the horizon, bearing 135 (south-east). */
    const double altitude_m = 1000.0, sun_elevation_rad = 20.0 * PI / 180.0;
    const double sun_azimuth_rad = 135.0 * PI / 180.0;
    printf("\nat %.0f m, sun elevation 20 deg, sun bearing 135 deg (linear sRGB):\n", altitude_m);

    /* Relative azimuths: 0 toward the sun, pi away from it. */
    const struct {
        const char *name;
        double relative_azimuth_rad, elevation_rad;
    } views[] = {
        {"zenith", 0.0, PI / 2},
        {"horizon toward the sun", 0.0, 0.0},
        {"horizon away from the sun", PI, 0.0},
        {"30 deg up, 90 deg from the sun", PI / 2, 30.0 * PI / 180.0},
    };
    for (size_t i = 0; i < sizeof views / sizeof views[0]; i++) {
        float rgb[3];
        if (skysvd_radiance(model, altitude_m, sun_elevation_rad, views[i].relative_azimuth_rad,
                            views[i].elevation_rad, rgb) != SKYSVD_OK) {
            fail("skysvd_radiance");
            goto done;
        }
        printf("  sky radiance, %-32s %10.5f %10.5f %10.5f W m^-2 sr^-1\n", views[i].name,
               rgb[0], rgb[1], rgb[2]);
    }

    float sun[3], sun_e[3], sun_t[3];
    if (skysvd_sun_radiance(model, altitude_m, sun_elevation_rad, sun) != SKYSVD_OK ||
        skysvd_sun_irradiance(model, altitude_m, sun_elevation_rad, sun_e) != SKYSVD_OK ||
        skysvd_sun_transmittance(model, altitude_m, sun_elevation_rad, sun_t) != SKYSVD_OK) {
        fail("sun query");
        goto done;
    }
    printf("  sun disc centre radiance %12.1f %12.1f %12.1f W m^-2 sr^-1\n", sun[0], sun[1],
           sun[2]);
    printf("  sun irradiance (normal to the beam) %8.2f %8.2f %8.2f W m^-2, transmittance "
           "%.3f %.3f %.3f\n",
           sun_e[0], sun_e[1], sun_e[2], sun_t[0], sun_t[1], sun_t[2]);

    /* An up-facing surface: the sky's light, then the sun's (E_sun times cos of its zenith). */
    const double up[3] = {0.0, 0.0, 1.0};
    float sky_e[3], sh[27], sh_e[3];
    if (skysvd_irradiance(model, altitude_m, sun_elevation_rad, sun_azimuth_rad, up, sky_e) !=
            SKYSVD_OK ||
        skysvd_sh9(model, altitude_m, sun_elevation_rad, sun_azimuth_rad, sh) != SKYSVD_OK ||
        skysvd_sh9_irradiance(sh, up, sh_e) != SKYSVD_OK) {
        fail("irradiance query");
        goto done;
    }
    const double cos_sun = sin(sun_elevation_rad);
    printf("  up-facing surface: sky %.3f %.3f %.3f W m^-2 (from SH %.3f %.3f %.3f), "
           "sun %.3f %.3f %.3f W m^-2\n",
           sky_e[0], sky_e[1], sky_e[2], sh_e[0], sh_e[1], sh_e[2], sun_e[0] * cos_sun,
           sun_e[1] * cos_sun, sun_e[2] * cos_sun);
    printf("  SH coefficients (world frame) L_lm, W m^-2 sr^-1 sr:\n");
    for (int k = 0; k < 9; k++)
        printf("    k=%d %10.5f %10.5f %10.5f\n", k, sh[3 * k], sh[3 * k + 1], sh[3 * k + 2]);

    double l98;
    if (skysvd_l98(model, altitude_m, sun_elevation_rad, &l98) != SKYSVD_OK) {
        fail("skysvd_l98");
        goto done;
    }
    printf("  auto-exposure key L98 %.5f W m^-2 sr^-1 (exposure %.4f)\n", l98, 1.0 / l98);

    if (fog_terrain_point(model, &info, altitude_m, sun_elevation_rad, sun_azimuth_rad))
        goto done;

    if (argc == 3) {
        /* A view toward the sun, 10 degrees up, auto exposure. */
        const skysvd_camera_t camera = {sun_azimuth_rad, 10.0 * PI / 180.0, 70.0 * PI / 180.0,
                                        SKYSVD_PROJECTION_PERSPECTIVE, 320, 180};
        const skysvd_scene_t scene = {altitude_m, sun_elevation_rad, sun_azimuth_rad, 1};
        size_t len = (size_t)camera.width * camera.height * 3;
        frame = malloc(len);
        if (!frame) {
            fprintf(stderr, "sky: out of memory\n");
            goto done;
        }
        if (skysvd_render_display(model, &camera, &scene, 1.0 / l98, frame, len) != SKYSVD_OK) {
            fail("skysvd_render_display");
            goto done;
        }
        if (write_ppm(argv[2], frame, camera.width, camera.height)) goto done;
        printf("\nwrote %s (%ux%u, perspective, yaw 135 deg, pitch 10 deg)\n", argv[2],
               (unsigned)camera.width, (unsigned)camera.height);
    }
    status = 0;
done:
    free(frame);
    skysvd_model_free(model);
    return status;
}
