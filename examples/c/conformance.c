/*
 * conformance.c - checks the skysvd C API against a model's conformance vectors.
 *
 *   conformance MODEL.skysvd VECTORS.conformance
 *
 * The vectors (written by `skysvd conformance MODEL -o VECTORS`, format in
 * crates/skysvd-runtime/src/conformance.rs and docs/formats.md) hold the Rust runtime's
 * answers for probe inputs. Every texel, radiance, sun, l98, display, irradiance, sh9,
 * aerial and surface record is recomputed through the C API and compared within the file's
 * tolerance (relative * |expected| + absolute; display codes within `codes`). Radiance and
 * aerial records are checked twice: one skysvd_radiance (skysvd_aerial_perspective) call
 * each, and all of a case in one skysvd_radiance_many (skysvd_aerial_volume_lookup_many on
 * the case's aerial volume) call. A model with an aerial perspective must have aerial and
 * surface records; one without must have none. Prints "N passed, M failed" and exits
 * non-zero on any failure, on an unknown record, or when the model file's size, CRC-32 or
 * terms differ from the vectors' `model` line. (The CRC-32 of a whole .skysvd file, its own
 * trailing CRC included, is the same residue 2144df1c for every intact file: it tells a
 * damaged file, not another model; the size and the records do that.) Then times one sky-map reconstruction (mean of
 * 200 calls) and a display frame, and for a model with an aerial perspective one volume
 * update and the per-pixel lookup of a 640 x 360 frame of terrain distances.
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "skysvd.h"

#define MAX_FIELDS 24
#define MAX_BATCH 4096
#define MAX_REPORTED 20

static double relative_tol = -1, absolute_tol = -1, code_tol = -1;
static long passed, failed, line_number;
static char line_copy[4096];

static void report(const char *why) {
    failed++;
    if (failed <= MAX_REPORTED)
        fprintf(stderr, "FAIL line %ld: %s\n  %s\n", line_number, why, line_copy);
    else if (failed == MAX_REPORTED + 1)
        fprintf(stderr, "(further failures not shown)\n");
}

/* One check: pass or fail with a reason. */
static void check(int ok, const char *why) {
    if (ok)
        passed++;
    else
        report(why);
}

/* got within relative * |want| + absolute (false for NaN). */
static int close_to(double got, double want) {
    return fabs(got - want) <= relative_tol * fabs(want) + absolute_tol;
}

static int rgb_close(const float got[3], const double want[3]) {
    return close_to(got[0], want[0]) && close_to(got[1], want[1]) && close_to(got[2], want[2]);
}

/* Field i of a record as a number; sets *bad when it is missing or not a number. */
static double number(char **fields, int count, int i, int *bad) {
    if (i >= count) {
        *bad = 1;
        return NAN;
    }
    char *end;
    double v = strtod(fields[i], &end);
    if (end == fields[i] || *end != '\0') *bad = 1;
    return v;
}

/* CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320): the checksum of the `model` line. */
static uint32_t crc32_ieee(const uint8_t *p, size_t n) {
    uint32_t table[256];
    for (uint32_t i = 0; i < 256; i++) {
        uint32_t c = i;
        for (int k = 0; k < 8; k++) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
        table[i] = c;
    }
    uint32_t c = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++) c = table[(c ^ p[i]) & 0xFFu] ^ (c >> 8);
    return ~c;
}

static uint8_t *read_file(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    size_t cap = 1 << 20, n = 0;
    uint8_t *buf = malloc(cap);
    while (buf) {
        n += fread(buf + n, 1, cap - n, f);
        if (n < cap) break;
        uint8_t *grown = realloc(buf, cap * 2);
        if (!grown) {
            free(buf);
            buf = NULL;
            break;
        }
        buf = grown;
        cap *= 2;
    }
    if (buf && ferror(f)) {
        free(buf);
        buf = NULL;
    }
    fclose(f);
    *len = n;
    return buf;
}

static double seconds(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* The current case and what it has computed. */
static const skysvd_model *model;
static double altitude_m, sun_elevation_rad, sun_azimuth_rad;
static float *map;
static int have_case, map_ok, have_sh;
static float sh[27];
/* Radiance records of the case, for one skysvd_radiance_many call. */
static double batch_azimuth[MAX_BATCH], batch_elevation[MAX_BATCH], batch_want[MAX_BATCH][3];
static long batch_line[MAX_BATCH];
static size_t batch_n;
static float batch_out[MAX_BATCH * 3];
/* The case's aerial volume (NULL for a model without an aerial perspective) and its aerial
 * records, for one skysvd_aerial_volume_lookup_many call. */
static skysvd_aerial_volume *volume;
static int volume_ok;
static double aerial_azimuth[MAX_BATCH], aerial_elevation[MAX_BATCH], aerial_distance[MAX_BATCH];
static double aerial_want[MAX_BATCH][6];
static long aerial_line[MAX_BATCH];
static size_t aerial_n;
static float aerial_inscatter[MAX_BATCH * 3], aerial_transmittance[MAX_BATCH * 3];

static void flush_batch(void) {
    if (batch_n == 0) return;
    long saved = line_number;
    int rc = skysvd_radiance_many(model, altitude_m, sun_elevation_rad, batch_azimuth,
                                  batch_elevation, batch_n, batch_out, batch_n * 3);
    for (size_t i = 0; i < batch_n; i++) {
        line_number = batch_line[i];
        snprintf(line_copy, sizeof line_copy, "radiance %.17g %.17g (batched, case at %.17g m)",
                 batch_azimuth[i], batch_elevation[i], altitude_m);
        if (rc != SKYSVD_OK)
            check(0, skysvd_last_error());
        else
            check(rgb_close(&batch_out[3 * i], batch_want[i]),
                  "skysvd_radiance_many differs from the vectors");
    }
    line_number = saved;
    batch_n = 0;
}

static void flush_aerial(void) {
    if (aerial_n == 0) return;
    long saved = line_number;
    int rc = volume_ok ? skysvd_aerial_volume_lookup_many(
                             volume, aerial_azimuth, aerial_elevation, aerial_distance,
                             aerial_n, aerial_inscatter, aerial_n * 3, aerial_transmittance,
                             aerial_n * 3)
                       : SKYSVD_ERROR_INVALID;
    for (size_t i = 0; i < aerial_n; i++) {
        line_number = aerial_line[i];
        snprintf(line_copy, sizeof line_copy,
                 "aerial %.17g %.17g %.17g (batched, case at %.17g m)", aerial_azimuth[i],
                 aerial_elevation[i], aerial_distance[i], altitude_m);
        if (rc != SKYSVD_OK)
            check(0, volume_ok ? skysvd_last_error() : "no aerial volume for the case");
        else
            check(rgb_close(&aerial_inscatter[3 * i], aerial_want[i]) &&
                      rgb_close(&aerial_transmittance[3 * i], aerial_want[i] + 3),
                  "skysvd_aerial_volume_lookup_many differs from the vectors");
    }
    line_number = saved;
    aerial_n = 0;
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: %s MODEL.skysvd VECTORS.conformance\n", argv[0]);
        return 2;
    }
    size_t model_len = 0;
    uint8_t *bytes = read_file(argv[1], &model_len);
    if (!bytes) {
        fprintf(stderr, "conformance: cannot read %s\n", argv[1]);
        return 1;
    }
    /* The file's own checksum: CRC-32 of every byte before the trailing 4 (a CRC over the
       whole file would be the same residue for every intact file). */
    const uint32_t model_crc = model_len >= 4 ? crc32_ieee(bytes, model_len - 4) : 0;
    skysvd_model *from_bytes = skysvd_model_load_bytes(bytes, model_len);
    free(bytes);
    if (!from_bytes) {
        fprintf(stderr, "conformance: %s\n", skysvd_last_error());
        return 1;
    }
    skysvd_model *from_path = skysvd_model_load(argv[1]);
    if (!from_path) {
        fprintf(stderr, "conformance: %s\n", skysvd_last_error());
        return 1;
    }
    model = from_bytes;
    skysvd_model_info_t info, info_path;
    if (skysvd_model_info(model, &info) != SKYSVD_OK ||
        skysvd_model_info(from_path, &info_path) != SKYSVD_OK) {
        fprintf(stderr, "conformance: %s\n", skysvd_last_error());
        return 1;
    }
    const size_t map_len = info.elevation_count * info.azimuth_count * 3;
    map = malloc(map_len * sizeof *map);
    FILE *vectors = fopen(argv[2], "r");
    if (!map || !vectors) {
        fprintf(stderr, "conformance: cannot read %s\n", argv[2]);
        return 1;
    }
    snprintf(line_copy, sizeof line_copy, "(loading %s by path and from memory)", argv[1]);
    check(memcmp(&info, &info_path, sizeof info) == 0,
          "skysvd_model_load and skysvd_model_load_bytes give different models");

    const int has_aerial = skysvd_has_aerial(model);
    long aerial_records = 0;
    int seen_magic = 0, seen_model = 0, fatal = 0;
    char line[4096];
    while (!fatal && fgets(line, sizeof line, vectors)) {
        line_number++;
        line[strcspn(line, "\r\n")] = '\0';
        if (line[0] == '\0') continue;
        snprintf(line_copy, sizeof line_copy, "%s", line);
        char *fields[MAX_FIELDS];
        int count = 0;
        for (char *t = strtok(line, " "); t && count < MAX_FIELDS; t = strtok(NULL, " "))
            fields[count++] = t;
        if (count == 0) continue;
        const char *kind = fields[0];
        int bad = 0;
#define NUM(i) number(fields, count, (i), &bad)

        if (strcmp(kind, "skysvd-conformance") == 0) {
            seen_magic = 1;
            if (count != 2 || strcmp(fields[1], "1") != 0) {
                report("unsupported conformance version (this checker reads version 1)");
                fatal = 1;
            }
            continue;
        }
        if (strcmp(kind, "model") == 0) {
            seen_model = 1;
            double size = NUM(1);
            unsigned long crc = count > 2 ? strtoul(fields[2], NULL, 16) : 0;
            double terms = NUM(3);
            if (bad || size != (double)model_len || crc != model_crc ||
                terms != (double)info.terms) {
                fprintf(stderr,
                        "conformance: the vectors are for another model file: they say %s, "
                        "%s has %zu bytes, CRC-32 %08lx, %zu terms\n",
                        line_copy, argv[1], model_len, (unsigned long)model_crc, info.terms);
                failed++;
                fatal = 1;
            } else {
                passed++;
            }
            continue;
        }
        if (strcmp(kind, "tolerance") == 0) {
            relative_tol = NUM(1);
            absolute_tol = NUM(2);
            code_tol = NUM(3);
            if (bad || !(relative_tol >= 0 && absolute_tol >= 0 && code_tol >= 0)) {
                report("malformed tolerance");
                fatal = 1;
            }
            continue;
        }
        if (!seen_magic || !seen_model || relative_tol < 0) {
            report("record before the skysvd-conformance, model and tolerance lines");
            fatal = 1;
            continue;
        }
        if (strcmp(kind, "case") == 0) {
            flush_batch();
            flush_aerial();
            altitude_m = NUM(1);
            sun_elevation_rad = NUM(2);
            sun_azimuth_rad = NUM(3);
            have_case = !bad;
            have_sh = 0;
            map_ok = have_case &&
                     skysvd_sky_map(model, altitude_m, sun_elevation_rad, map, map_len) ==
                         SKYSVD_OK;
            if (!have_case) report("malformed case");
            else if (!map_ok) report(skysvd_last_error());
            /* One volume for the whole file, rebuilt per case as a renderer does per frame. */
            if (have_case && has_aerial) {
                if (!volume) volume = skysvd_aerial_volume_create(model, altitude_m,
                                                                   sun_elevation_rad);
                volume_ok = volume && skysvd_aerial_volume_update(volume, model, altitude_m,
                                                                  sun_elevation_rad) ==
                                          SKYSVD_OK;
                if (!volume_ok) report(skysvd_last_error());
            }
            continue;
        }
        if (!have_case) {
            report("record outside a case");
            continue;
        }
        if (strcmp(kind, "texel") == 0) {
            double row = NUM(1), column = NUM(2), want[3] = {NUM(3), NUM(4), NUM(5)};
            if (bad || count != 6 || !map_ok || row < 0 || column < 0 ||
                row >= (double)info.elevation_count || column >= (double)info.azimuth_count) {
                report("malformed texel, or outside the map");
                continue;
            }
            const float *got = &map[((size_t)row * info.azimuth_count + (size_t)column) * 3];
            check(rgb_close(got, want), "skysvd_sky_map texel differs from the vectors");
        } else if (strcmp(kind, "radiance") == 0) {
            double az = NUM(1), el = NUM(2), want[3] = {NUM(3), NUM(4), NUM(5)};
            float got[3];
            if (bad || count != 6) {
                report("malformed radiance");
                continue;
            }
            if (skysvd_radiance(model, altitude_m, sun_elevation_rad, az, el, got) != SKYSVD_OK)
                report(skysvd_last_error());
            else
                check(rgb_close(got, want), "skysvd_radiance differs from the vectors");
            if (batch_n == MAX_BATCH) flush_batch();
            batch_azimuth[batch_n] = az;
            batch_elevation[batch_n] = el;
            memcpy(batch_want[batch_n], want, sizeof want);
            batch_line[batch_n++] = line_number;
        } else if (strcmp(kind, "sun") == 0) {
            double want[9];
            for (int i = 0; i < 9; i++) want[i] = NUM(1 + i);
            float radiance[3], irradiance[3], transmittance[3];
            if (bad || count != 10) {
                report("malformed sun");
                continue;
            }
            if (skysvd_sun_radiance(model, altitude_m, sun_elevation_rad, radiance) ||
                skysvd_sun_irradiance(model, altitude_m, sun_elevation_rad, irradiance) ||
                skysvd_sun_transmittance(model, altitude_m, sun_elevation_rad, transmittance))
                report(skysvd_last_error());
            else
                check(rgb_close(radiance, want) && rgb_close(irradiance, want + 3) &&
                          rgb_close(transmittance, want + 6),
                      "skysvd_sun_radiance/irradiance/transmittance differ from the vectors");
        } else if (strcmp(kind, "l98") == 0) {
            double want = NUM(1), got;
            if (bad || count != 2) {
                report("malformed l98");
                continue;
            }
            if (skysvd_l98(model, altitude_m, sun_elevation_rad, &got) != SKYSVD_OK)
                report(skysvd_last_error());
            else
                check(close_to(got, want), "skysvd_l98 differs from the vectors");
        } else if (strcmp(kind, "display") == 0) {
            double exposure = NUM(1), az = NUM(2), el = NUM(3);
            double want[3] = {NUM(4), NUM(5), NUM(6)};
            float rgb[3];
            if (bad || count != 7) {
                report("malformed display");
                continue;
            }
            if (skysvd_radiance(model, altitude_m, sun_elevation_rad, az, el, rgb) != SKYSVD_OK) {
                report(skysvd_last_error());
                continue;
            }
            int ok = 1;
            for (int c = 0; c < 3; c++) {
                double code = skysvd_display_code(exposure * (double)rgb[c]);
                ok = ok && fabs(code - want[c]) <= code_tol;
            }
            check(ok, "skysvd_display_code of the exposed radiance differs from the vectors");
        } else if (strcmp(kind, "irradiance") == 0) {
            const double normal[3] = {NUM(1), NUM(2), NUM(3)};
            double want[3] = {NUM(4), NUM(5), NUM(6)};
            float got[3];
            if (bad || count != 7) {
                report("malformed irradiance");
                continue;
            }
            if (skysvd_irradiance(model, altitude_m, sun_elevation_rad, sun_azimuth_rad, normal,
                                  got) != SKYSVD_OK)
                report(skysvd_last_error());
            else
                check(rgb_close(got, want), "skysvd_irradiance differs from the vectors");
        } else if (strcmp(kind, "sh9") == 0) {
            double k = NUM(1), want[3] = {NUM(2), NUM(3), NUM(4)};
            if (bad || count != 5 || k < 0 || k > 8 || k != floor(k)) {
                report("malformed sh9");
                continue;
            }
            if (!have_sh) {
                have_sh =
                    skysvd_sh9(model, altitude_m, sun_elevation_rad, sun_azimuth_rad, sh) ==
                    SKYSVD_OK;
                if (!have_sh) {
                    report(skysvd_last_error());
                    continue;
                }
            }
            check(rgb_close(&sh[3 * (int)k], want), "skysvd_sh9 differs from the vectors");
        } else if (strcmp(kind, "aerial") == 0) {
            double az = NUM(1), el = NUM(2), d = NUM(3), want[6];
            for (int i = 0; i < 6; i++) want[i] = NUM(4 + i);
            float inscatter[3], transmittance[3];
            aerial_records++;
            if (bad || count != 10) {
                report("malformed aerial");
                continue;
            }
            if (skysvd_aerial_perspective(model, altitude_m, sun_elevation_rad, az, el, d,
                                          inscatter, transmittance) != SKYSVD_OK) {
                report(skysvd_last_error());
                continue;
            }
            check(rgb_close(inscatter, want) && rgb_close(transmittance, want + 3),
                  "skysvd_aerial_perspective differs from the vectors");
            if (aerial_n == MAX_BATCH) flush_aerial();
            aerial_azimuth[aerial_n] = az;
            aerial_elevation[aerial_n] = el;
            aerial_distance[aerial_n] = d;
            memcpy(aerial_want[aerial_n], want, sizeof want);
            aerial_line[aerial_n++] = line_number;
        } else if (strcmp(kind, "surface") == 0) {
            const double h = NUM(1), sun = NUM(2), normal[3] = {NUM(3), NUM(4), NUM(5)};
            double want[9];
            for (int i = 0; i < 9; i++) want[i] = NUM(6 + i);
            float sun_t[3], sun_e[3], sky_e[3];
            aerial_records++;
            if (bad || count != 15) {
                report("malformed surface");
                continue;
            }
            if (skysvd_surface_light(model, h, sun, sun_azimuth_rad, normal, sun_t, sun_e,
                                     sky_e) != SKYSVD_OK)
                report(skysvd_last_error());
            else
                check(rgb_close(sun_t, want) && rgb_close(sun_e, want + 3) &&
                          rgb_close(sky_e, want + 6),
                      "skysvd_surface_light differs from the vectors");
        } else {
            report("unknown record (this checker knows texel, radiance, sun, l98, display, "
                   "irradiance, sh9, aerial, surface)");
        }
#undef NUM
    }
    flush_batch();
    flush_aerial();
    fclose(vectors);
    if (!seen_model) {
        fprintf(stderr, "conformance: %s has no model line\n", argv[2]);
        failed++;
    }
    if (has_aerial && aerial_records == 0 && !fatal) {
        fprintf(stderr, "conformance: %s has an aerial perspective but %s has no aerial records "
                        "(make the vectors with this runtime's skysvd conformance)\n",
                argv[1], argv[2]);
        failed++;
    }
    printf("%ld passed, %ld failed\n", passed, failed);

    /* One sky-map reconstruction: mean of 200 calls after 10 warm-up calls. */
    const double h = 0.5 * (info.altitude_min_m + info.altitude_max_m);
    const double sun = 20.0 * 3.14159265358979323846 / 180.0;
    const int calls = 200;
    int rc = 0;
    for (int i = 0; i < 10; i++) rc |= skysvd_sky_map(model, h, sun, map, map_len);
    double t0 = seconds();
    for (int i = 0; i < calls; i++) rc |= skysvd_sky_map(model, h + i, sun, map, map_len);
    double per_call = (seconds() - t0) / calls;
    printf("sky-map reconstruction: %.4f ms (mean of %d calls; %zu x %zu texels, %zu terms)\n",
           per_call * 1e3, calls, info.elevation_count, info.azimuth_count, info.terms);

    /* A 640 x 360 perspective display frame, auto exposure (sky map included). */
    const skysvd_camera_t camera = {0.0, 0.1, 1.2, SKYSVD_PROJECTION_PERSPECTIVE, 640, 360};
    const skysvd_scene_t scene = {h, sun, 0.0, 1};
    const size_t frame_len = (size_t)camera.width * camera.height * 3;
    uint8_t *frame = malloc(frame_len);
    double l98 = 1;
    rc |= skysvd_l98(model, h, sun, &l98);
    const int frames = 20;
    t0 = seconds();
    for (int i = 0; frame && i < frames; i++)
        rc |= skysvd_render_display(model, &camera, &scene, 1.0 / l98, frame, frame_len);
    if (frame)
        printf("display frame 640x360: %.3f ms (mean of %d calls)\n",
               (seconds() - t0) / frames * 1e3, frames);
    if (has_aerial && volume) {
        /* One volume update (sky map and aerial volume), mean of 200 calls. */
        t0 = seconds();
        for (int i = 0; i < calls; i++)
            rc |= skysvd_aerial_volume_update(volume, model, h + i, sun);
        printf("aerial volume update: %.4f ms (mean of %d calls; %zu x %zu directions x %zu "
               "distances, %zu terms)\n",
               (seconds() - t0) / calls * 1e3, calls, info.aerial_elevation_count,
               info.aerial_azimuth_count, info.aerial_distance_count, info.aerial_terms);
        /* Per pixel: a 640 x 360 frame below the horizon, distances 100 m .. 100 km. */
        const size_t pixels = 640 * 360;
        double *az = malloc(pixels * sizeof *az), *el = malloc(pixels * sizeof *el);
        double *d = malloc(pixels * sizeof *d);
        float *in = malloc(pixels * 3 * sizeof *in), *tr = malloc(pixels * 3 * sizeof *tr);
        if (az && el && d && in && tr) {
            for (size_t i = 0; i < pixels; i++) {
                az[i] = 3.14159265358979323846 * (double)(i % 640) / 640.0;
                el[i] = -0.3 * (double)(i / 640) / 360.0;
                d[i] = 100.0 * pow(1000.0, (double)((i * 7919) % pixels) / (double)pixels);
            }
            const int frames_ap = 5;
            t0 = seconds();
            for (int i = 0; i < frames_ap; i++)
                rc |= skysvd_aerial_volume_lookup_many(volume, az, el, d, pixels, in,
                                                       pixels * 3, tr, pixels * 3);
            const double per_frame = (seconds() - t0) / frames_ap;
            printf("aerial lookup: %.1f ns per pixel (640x360 frame %.3f ms, mean of %d, one "
                   "thread)\n",
                   per_frame / (double)pixels * 1e9, per_frame * 1e3, frames_ap);
        }
        free(az);
        free(el);
        free(d);
        free(in);
        free(tr);
    }
    if (rc != SKYSVD_OK) {
        fprintf(stderr, "conformance: timing calls failed: %s\n", skysvd_last_error());
        failed++;
    }
    skysvd_aerial_volume_free(volume);
    free(frame);
    free(map);
    skysvd_model_free(from_path);
    skysvd_model_free(from_bytes);
    return failed == 0 && passed > 0 ? 0 : 1;
}
