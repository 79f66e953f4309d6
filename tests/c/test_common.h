/* test_common.h - cmocka includes and assertion helpers shared by the tests. */
#ifndef PVACC_TEST_COMMON_H
#define PVACC_TEST_COMMON_H

#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "pvacc.h"
#include "reference.h"

#define ASSERT_OK(context, expression)                                                              \
    do {                                                                                            \
        pvacc_status status_ = (expression);                                                        \
        if (status_ != PVACC_OK) fail_msg("%s -> %s: %s", #expression, pvacc_status_string(status_), \
                                          pvacc_context_last_error(context));                       \
    } while (0)

/* |value - expected| <= tolerance, printed either way so logs carry the figures. */
#define ASSERT_NEAR(what, value, expected, tolerance)                                                   \
    do {                                                                                               \
        double v_ = (value), e_ = (expected), t_ = (tolerance);                                        \
        printf("  %-44s %.6f  exact %.6f  |diff| %.2e  tol %.2e\n", (what), v_, e_, fabs(v_ - e_), t_); \
        if (!(fabs(v_ - e_) <= t_)) fail_msg("%s: %.8f vs %.8f exceeds %.3e", (what), v_, e_, t_);      \
    } while (0)

/* Monte Carlo check: within 4 sigma, and sigma itself below its stated bound. */
#define ASSERT_MC(what, value, sigma, expected, sigma_bound)                                             \
    do {                                                                                                \
        double s_ = (sigma);                                                                            \
        printf("  %-44s %.6f +- %.6f  exact %.6f  (%.2f sigma)\n", (what), (double)(value), s_,          \
               (double)(expected), s_ > 0 ? fabs((value) - (expected)) / s_ : 0.0);                     \
        if (!(s_ <= (sigma_bound))) fail_msg("%s: sigma %.3e above bound %.3e", (what), s_, (double)(sigma_bound)); \
        if (!(fabs((value) - (expected)) <= 4 * s_ + 1e-12))                                            \
            fail_msg("%s: %.8f vs exact %.8f is %.2f sigma (sigma %.3e)", (what), (double)(value),      \
                     (double)(expected), fabs((value) - (expected)) / s_, s_);                            \
    } while (0)

#endif
