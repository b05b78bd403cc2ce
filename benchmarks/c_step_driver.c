/* Timing driver for benchmarks/c_step.py: nanoseconds per rwsteer_step call.
 *
 * Compiled with the exported rwsteer.c as a separate translation unit (no inlining
 * across the call, as on the ECU). The measurements cycle through N_INPUTS precomputed
 * samples: the speed sweeps over and slightly beyond the grid (every branch of the
 * lookups is taken), the signals are random within their ranges on the machine. One
 * controller state is stepped through all of them; the voltages are summed into a
 * volatile sink so that no call can be optimised away. REAL is double or float.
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

static rwsteer_meas samples[N_INPUTS];

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static unsigned long long rng = 88172645463325252ULL;

static real uniform(double lo, double hi)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (real)(lo + (hi - lo) * ((double)(rng >> 11) / 9007199254740992.0));
}

int main(int argc, char **argv)
{
    long calls = argc > 1 ? atol(argv[1]) : 10000000L;
    int repeats = argc > 2 ? atoi(argv[2]) : 5;
    volatile real sink = 0;
    int status_or = 0;
    int i, r;
    double best = 1e300;
    rwsteer_state state;
    for (i = 0; i < N_INPUTS; ++i) {
        double lo = (double)RWSTEER_SPEED_MIN, hi = (double)RWSTEER_SPEED_MAX;
        samples[i].speed = (real)(lo - 1.0 + (hi - lo + 2.0) * (double)i / (N_INPUTS - 1));
        samples[i].yaw_rate = uniform(-0.3, 0.3);
        samples[i].lat_acc = uniform(-3.0, 3.0);
        samples[i].hw_angle = uniform(-1.0, 1.0);
        samples[i].hw_rate = uniform(-3.0, 3.0);
    }
    rwsteer_reset(&state);
    for (r = 0; r < repeats; ++r) {
        double t0, t1;
        long k;
        real acc = 0;
        t0 = now_ns();
        for (k = 0; k < calls; ++k) {
            real u;
            status_or |= rwsteer_step(&state, &samples[k & (N_INPUTS - 1)], (real)12, &u);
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
