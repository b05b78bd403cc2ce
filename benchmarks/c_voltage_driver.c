/* Timing driver for benchmarks/c_voltage.py: nanoseconds per rwsteer_voltage call.
 *
 * Compiled with the exported rwsteer.c as a separate translation unit (no inlining
 * across the call, as on the ECU). The inputs cycle through N_INPUTS precomputed
 * speeds (spread over and slightly beyond the valid range) and states, so that every
 * branch of the gain lookup is taken; the outputs are summed into a volatile sink so
 * that no call can be optimised away. REAL is double or float (-DREAL=...).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "rwsteer.h"

#ifndef REAL
#define REAL double
#endif
typedef REAL real;

#define N_INPUTS 1024

static real speeds[N_INPUTS];
static real states[N_INPUTS][4];

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

int main(int argc, char **argv)
{
    long calls = argc > 1 ? atol(argv[1]) : 10000000L;
    int repeats = argc > 2 ? atoi(argv[2]) : 5;
    unsigned long long s = 88172645463325252ULL;
    volatile real sink = 0;
    int status_or = 0;
    int i, r, j;
    double best = 1e300;
    for (i = 0; i < N_INPUTS; ++i) {
        double lo = (double)RWSTEER_SPEED_MIN, hi = (double)RWSTEER_SPEED_MAX;
        speeds[i] = (real)(lo - 1.0 + (hi - lo + 2.0) * (double)i / (N_INPUTS - 1));
        for (j = 0; j < 4; ++j) {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            states[i][j] = (real)((double)(s >> 11) / 9007199254740992.0 - 0.5);
        }
    }
    for (r = 0; r < repeats; ++r) {
        double t0, t1;
        long k;
        real acc = 0;
        t0 = now_ns();
        for (k = 0; k < calls; ++k) {
            real u;
            int idx = (int)(k & (N_INPUTS - 1));
            status_or |= rwsteer_voltage(speeds[idx], states[idx], (real)12, &u);
            acc += u;
        }
        t1 = now_ns();
        sink = acc;
        if ((t1 - t0) / (double)calls < best) {
            best = (t1 - t0) / (double)calls;
        }
    }
    printf("%.3f %d %g\n", best, status_or, (double)sink);
    return 0;
}
