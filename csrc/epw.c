/* epw.c - the EnergyPlus weather file reader: LOCATION and the hourly
 * records, with errors that name the line and field at fault. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "context.h"
#include "pvacc_weather.h"
#include "sun_position.h"

enum { EPW_FIELDS = 35, FIELD_GHI = 14, FIELD_DNI = 15, FIELD_DHI = 16 };

typedef struct epw_hour {
    int32_t year, month, day, hour;
    double ghi, dni, dhi;
} epw_hour;

struct pvacc_weather {
    pvacc_weather_info info;
    epw_hour *hours;
};

/* Splits line in place at commas into at most max fields; returns the count. */
static int split_fields(char *line, char **fields, int max)
{
    int n = 0;
    char *p = line;
    for (;;) {
        if (n < max) fields[n] = p;
        n++;
        char *comma = strchr(p, ',');
        if (!comma) break;
        *comma = 0;
        p = comma + 1;
    }
    return n;
}

static int parse_number(const char *text, double *out)
{
    while (*text == ' ') text++;
    if (!*text) return 0;
    char *end;
    errno = 0;
    double v = strtod(text, &end);
    while (*end == ' ' || *end == '\r' || *end == '\n') end++;
    if (*end || errno || !isfinite(v)) return 0;
    *out = v;
    return 1;
}

static const char *irradiation_name(int field)
{
    return field == FIELD_GHI ? "global horizontal" : field == FIELD_DNI ? "direct normal" : "diffuse horizontal";
}

/* One line into *line (grown with our own realloc): not getline(), whose
 * buffer libc allocates with whatever malloc the host process interposes
 * (Blender's jemalloc) while our free() is bound to libc's (RTLD_DEEPBIND).
 * Returns 0 at the end of the file or if memory runs out (*failed = 1). */
static int read_line(FILE *f, char **line, size_t *capacity, int *failed)
{
    size_t length = 0;
    for (;;) {
        if (*capacity - length < 2) {
            size_t grown = *capacity ? 2 * *capacity : 256;
            char *p = realloc(*line, grown);
            if (!p) {
                *failed = 1;
                return 0;
            }
            *line = p, *capacity = grown;
        }
        if (!fgets(*line + length, (int)(*capacity - length > INT32_MAX ? INT32_MAX : *capacity - length), f))
            return length > 0;
        length += strlen(*line + length);
        if (length && (*line)[length - 1] == '\n') return 1;
    }
}

static pvacc_status read_records(pvacc_context *ctx, FILE *f, const char *path, pvacc_weather *w)
{
    char *line = NULL, *fields[EPW_FIELDS + 1];
    size_t capacity = 0, count = 0, allocated = 0;
    long number = 0;
    int have_location = 0;
    pvacc_status status = PVACC_OK;
    int out_of_memory = 0;
    while (read_line(f, &line, &capacity, &out_of_memory)) {
        number++;
        size_t len = strlen(line);
        while (len && (line[len - 1] == '\n' || line[len - 1] == '\r')) line[--len] = 0;
        if (!len) continue;
        if (!have_location) {
            int n = split_fields(line, fields, EPW_FIELDS);
            double v[4];
            if (strcmp(fields[0], "LOCATION") != 0 || n < 10) {
                status = pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "%s, line %ld: expected the LOCATION line", path,
                                 number);
                break;
            }
            for (int k = 0; k < 4; ++k)
                if (!parse_number(fields[6 + k], &v[k])) {
                    status = pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                                     "%s, line %ld (LOCATION), field %d: '%s' is not a number", path, number, 7 + k,
                                     fields[6 + k]);
                    break;
                }
            if (status != PVACC_OK) break;
            if (!(v[0] >= -90 && v[0] <= 90) || !(v[1] >= -180 && v[1] <= 180) || !(fabs(v[2]) <= 14)) {
                status = pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                                 "%s, line %ld (LOCATION): latitude %g, longitude %g or time zone %g out of range",
                                 path, number, v[0], v[1], v[2]);
                break;
            }
            snprintf(w->info.location, sizeof w->info.location, "%s, %s, %s", fields[1], fields[2], fields[3]);
            w->info.latitude_deg = v[0], w->info.longitude_deg = v[1];
            w->info.time_zone_hours = v[2], w->info.elevation_m = v[3];
            have_location = 1;
            continue;
        }
        if (strncmp(line, "DATA PERIODS,", 13) == 0) {
            int n = split_fields(line, fields, EPW_FIELDS);
            double per_hour;
            if (n < 3 || !parse_number(fields[2], &per_hour) || per_hour != 1) {
                status = pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                                 "%s, line %ld (DATA PERIODS), field 3: %s records per hour; only hourly data are "
                                 "read", path, number, n >= 3 ? fields[2] : "no");
                break;
            }
            continue;
        }
        if (line[0] < '0' || line[0] > '9') continue; /* the other header lines */
        int n = split_fields(line, fields, EPW_FIELDS + 1);
        if (n < EPW_FIELDS) {
            status = pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "%s, line %ld: %d fields, an EPW record has %d", path,
                             number, n, EPW_FIELDS);
            break;
        }
        double v[16];
        const int wanted[7] = {1, 2, 3, 4, FIELD_GHI, FIELD_DNI, FIELD_DHI};
        for (int k = 0; k < 7; ++k)
            if (!parse_number(fields[wanted[k] - 1], &v[k])) {
                status = pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "%s, line %ld, field %d: '%s' is not a number",
                                 path, number, wanted[k], fields[wanted[k] - 1]);
                break;
            }
        if (status != PVACC_OK) break;
        for (int k = 4; k < 7; ++k) {
            if (v[k] >= 9999 || v[k] < 0) {
                status = pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "%s, line %ld, field %d (%s irradiation): %g %s",
                                 path, number, wanted[k], irradiation_name(wanted[k]), v[k],
                                 v[k] >= 9999 ? "means missing; fill the gap before using the file" : "is negative");
                break;
            }
        }
        if (status != PVACC_OK) break;
        /* checked as numbers before they become integers (a year of 1e123 must not overflow) */
        if (!(v[0] >= 1900 && v[0] <= 2100) || !(v[1] >= 1 && v[1] <= 12) || !(v[2] >= 1) ||
            !(v[2] <= pv_days_in_month((int)v[0], (int)v[1])) ||
            !(v[3] >= 1 && v[3] <= 24) || v[0] != floor(v[0]) || v[1] != floor(v[1]) || v[2] != floor(v[2]) ||
            v[3] != floor(v[3])) {
            status = pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                             "%s, line %ld: year %g, month %g, day %g, hour %g is not a date and hour of an EPW "
                             "record (years 1900-2100, hours 1-24)", path, number, v[0], v[1], v[2], v[3]);
            break;
        }
        epw_hour h = {(int32_t)v[0], (int32_t)v[1], (int32_t)v[2], (int32_t)v[3], v[4], v[5], v[6]};
        if (count) {
            const epw_hour *prev = &w->hours[count - 1];
            int next_hour = prev->hour == 24 ? 1 : prev->hour + 1;
            int same_day = prev->month == h.month && prev->day == h.day;
            if (h.hour != next_hour || (prev->hour == 24) == same_day) {
                status = pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT,
                                 "%s, line %ld: %d/%d hour %d follows %d/%d hour %d; the records must be hourly and "
                                 "in order", path, number, h.month, h.day, h.hour, prev->month, prev->day, prev->hour);
                break;
            }
        }
        if (count == allocated) {
            size_t grown = allocated ? 2 * allocated : 8784;
            epw_hour *more = realloc(w->hours, sizeof *more * grown);
            if (!more) {
                status = pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "%s: out of memory at line %ld", path, number);
                break;
            }
            w->hours = more, allocated = grown;
        }
        w->hours[count++] = h;
    }
    free(line);
    if (status == PVACC_OK && out_of_memory)
        status = pv_fail(ctx, PVACC_ERROR_OUT_OF_MEMORY, "%s, line %ld: out of memory", path, number + 1);
    if (status == PVACC_OK && !have_location)
        status = pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "%s: no LOCATION line (not an EPW file?)", path);
    if (status == PVACC_OK && !count)
        status = pv_fail(ctx, PVACC_ERROR_INVALID_ARGUMENT, "%s: no hourly records", path);
    w->info.hour_count = (uint32_t)count;
    return status;
}

pvacc_status pvacc_weather_read_epw(pvacc_context *context, const char *path, pvacc_weather **out_weather)
{
    if (!context || !path || !out_weather) return PVACC_ERROR_INVALID_ARGUMENT;
    *out_weather = NULL;
    FILE *f = fopen(path, "r");
    if (!f) return pv_fail(context, PVACC_ERROR_INVALID_ARGUMENT, "%s: %s", path, strerror(errno));
    pvacc_weather *w = calloc(1, sizeof *w);
    if (!w) {
        fclose(f);
        return pv_fail(context, PVACC_ERROR_OUT_OF_MEMORY, "%s: out of memory", path);
    }
    pvacc_status status = read_records(context, f, path, w);
    fclose(f);
    if (status != PVACC_OK) {
        pvacc_weather_destroy(w);
        return status;
    }
    *out_weather = w;
    return PVACC_OK;
}

void pvacc_weather_destroy(pvacc_weather *weather)
{
    if (!weather) return;
    free(weather->hours);
    free(weather);
}

pvacc_status pvacc_weather_get_info(const pvacc_weather *weather, pvacc_weather_info *out_info)
{
    if (!weather || !out_info) return PVACC_ERROR_INVALID_ARGUMENT;
    *out_info = weather->info;
    return PVACC_OK;
}

pvacc_status pvacc_weather_get_hours(const pvacc_weather *weather, int32_t *year, int32_t *month, int32_t *day,
                                     int32_t *hour, double *ghi, double *dni, double *dhi)
{
    if (!weather) return PVACC_ERROR_INVALID_ARGUMENT;
    for (uint32_t i = 0; i < weather->info.hour_count; ++i) {
        const epw_hour *h = &weather->hours[i];
        if (year) year[i] = h->year;
        if (month) month[i] = h->month;
        if (day) day[i] = h->day;
        if (hour) hour[i] = h->hour;
        if (ghi) ghi[i] = h->ghi;
        if (dni) dni[i] = h->dni;
        if (dhi) dhi[i] = h->dhi;
    }
    return PVACC_OK;
}

pvacc_status pvacc_weather_get_sun_positions(const pvacc_weather *weather, double *altitude_deg, double *azimuth_deg)
{
    if (!weather || !altitude_deg || !azimuth_deg) return PVACC_ERROR_INVALID_ARGUMENT;
    const pvacc_weather_info *info = &weather->info;
    for (uint32_t i = 0; i < info->hour_count; ++i) {
        const epw_hour *h = &weather->hours[i];
        /* mid-hour, local standard time -> UT (a negative zone is behind UTC) */
        double hours_ut = h->hour - 0.5 - info->time_zone_hours;
        pv_sun_at_julian_day(pv_julian_day(h->year, h->month, h->day) + hours_ut / 24.0, info->latitude_deg,
                             info->longitude_deg, &altitude_deg[i], &azimuth_deg[i]);
    }
    return PVACC_OK;
}
