/* test_weather.c - the EPW reader on a real TMY3 file (tests/data/chicago.epw)
 * and on broken copies of it: each error names the line and field. */
#include <unistd.h>

#include "test_common.h"
#include "pvacc_weather.h"

#ifndef PVACC_TEST_DATA
#define PVACC_TEST_DATA "tests/data"
#endif

static pvacc_context *context;

static int setup(void **state)
{
    (void)state;
    return pvacc_context_create(&context) == PVACC_OK ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    pvacc_context_destroy(context);
    return 0;
}

static void chicago_tmy3(void **state)
{
    (void)state;
    pvacc_weather *w;
    ASSERT_OK(context, pvacc_weather_read_epw(context, PVACC_TEST_DATA "/chicago.epw", &w));
    pvacc_weather_info info;
    ASSERT_OK(context, pvacc_weather_get_info(w, &info));
    printf("  %s: %.2f N %.2f E, UTC%+g, %g m, %u hours\n", info.location, info.latitude_deg, info.longitude_deg,
           info.time_zone_hours, info.elevation_m, info.hour_count);
    assert_int_equal(info.hour_count, 8760);
    assert_true(info.latitude_deg == 41.98 && info.longitude_deg == -87.92 && info.time_zone_hours == -6);
    assert_non_null(strstr(info.location, "Chicago Ohare Intl Ap"));
    static int32_t year[8760], month[8760], day[8760], hour[8760];
    static double ghi[8760], dni[8760], dhi[8760];
    ASSERT_OK(context, pvacc_weather_get_hours(w, year, month, day, hour, ghi, dni, dhi));
    /* the first record: 1986-01-01 hour 1 (TMY files mix years), night */
    assert_int_equal(year[0], 1986);
    assert_true(month[0] == 1 && day[0] == 1 && hour[0] == 1 && ghi[0] == 0);
    assert_true(month[8759] == 12 && day[8759] == 31 && hour[8759] == 24);
    double total = 0;
    for (int i = 0; i < 8760; ++i) total += ghi[i];
    printf("  annual global horizontal irradiation %.1f kWh/m2\n", total / 1000);
    assert_true(total / 1000 > 1200 && total / 1000 < 1600);   /* Chicago: about 1.4 MWh/m2 a year */
    pvacc_weather_destroy(w);
}

/* chicago.epw with line `number` (1-based) replaced, written to a temporary file */
static const char *broken_copy(long number, const char *replacement)
{
    static char path[64];
    snprintf(path, sizeof path, "/tmp/pvacc_test_weather_%d.epw", (int)getpid());
    FILE *in = fopen(PVACC_TEST_DATA "/chicago.epw", "r"), *out = fopen(path, "w");
    assert_non_null(in);
    assert_non_null(out);
    char *line = NULL;
    size_t cap = 0;
    long n = 0;
    while (getline(&line, &cap, in) != -1) {
        if (++n == number) fputs(replacement, out);
        else fputs(line, out);
    }
    free(line);
    fclose(in);
    fclose(out);
    return path;
}

static void expect_refusal(long number, const char *replacement, const char *message)
{
    pvacc_weather *w = (pvacc_weather *)1;
    const char *path = broken_copy(number, replacement);
    assert_int_equal(pvacc_weather_read_epw(context, path, &w), PVACC_ERROR_INVALID_ARGUMENT);
    assert_null(w);
    printf("  %s\n", pvacc_context_last_error(context));
    if (!strstr(pvacc_context_last_error(context), message))
        fail_msg("expected '%s' in: %s", message, pvacc_context_last_error(context));
    unlink(path);
}

static void broken_files_name_the_line_and_field(void **state)
{
    (void)state;
    /* line 100 holds 1986-01-04 hour 20; its DNI (field 15) set to 9999 */
    expect_refusal(100, "1986,1,4,20,0,?9?9?9?9E0?9?9?9?9?9?9?9?9?9?9?9?9?9?9*_*9*9*9*9*9,-12.2,-16.1,73,99500,0,0,218,"
                        "0,9999,0,0,0,0,0,270,2.6,9,9,24.1,2740,9,999999999,40,0.0000,0,88,999.000,999.0,99.0\n",
                   "line 100, field 15 (direct normal irradiation): 9999 means missing");
    expect_refusal(100, "1986,1,4,20,0,x,-12.2\n", "line 100: 7 fields, an EPW record has 35");
    expect_refusal(100, "1986,1,4,20,0,?9?9?9?9E0?9?9?9?9?9?9?9?9?9?9?9?9?9?9*_*9*9*9*9*9,-12.2,-16.1,73,99500,0,0,218,"
                        "abc,0,0,0,0,0,0,270,2.6,9,9,24.1,2740,9,999999999,40,0.0000,0,88,999.000,999.0,99.0\n",
                   "line 100, field 14: 'abc' is not a number");
    /* a skipped hour: the record after hour 19 is hour 21 */
    expect_refusal(100, "1986,1,4,21,0,?9?9?9?9E0?9?9?9?9?9?9?9?9?9?9?9?9?9?9*_*9*9*9*9*9,-12.2,-16.1,73,99500,0,0,218,"
                        "0,0,0,0,0,0,0,270,2.6,9,9,24.1,2740,9,999999999,40,0.0000,0,88,999.000,999.0,99.0\n",
                   "line 100: 1/4 hour 21 follows 1/4 hour 19; the records must be hourly");
    expect_refusal(8, "DATA PERIODS,1,4,Data,Sunday, 1/ 1,12/31\n",
                   "line 8 (DATA PERIODS), field 3: 4 records per hour; only hourly data are read");
    expect_refusal(1, "LOCATION,Chicago Ohare Intl Ap,IL,USA,TMY3,725300,north,-87.92,-6.0,201.0\n",
                   "line 1 (LOCATION), field 7: 'north' is not a number");
    expect_refusal(1, "hello\n", "line 1: expected the LOCATION line");
    pvacc_weather *w;
    assert_int_equal(pvacc_weather_read_epw(context, "/nonexistent/x.epw", &w), PVACC_ERROR_INVALID_ARGUMENT);
    assert_non_null(strstr(pvacc_context_last_error(context), "/nonexistent/x.epw: No such file"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(chicago_tmy3),
        cmocka_unit_test(broken_files_name_the_line_and_field),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
