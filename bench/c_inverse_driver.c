/* Benchmark driver: N inverse commands of the exported MPI code on a fixed pseudo-random target
 * sequence (xorshift, no libc rand): seed 000's bisection, the exact inverse, or a baseline grid
 * scan. Usage: c_inverse_driver N bisect|exact|scan */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "softact_mpi.h"

static unsigned long long rng = 88172645463325252ULL;
static double next_target(void) {  /* uniform in [5, 24] mm */
    rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17;
    return 5.0 + 19.0 * (double)(rng >> 11) / 9007199254740992.0;
}

/* Baseline: scan the input range on a 1/1024 grid for the first point within eps. */
static softact_real scan_inverse(softact_state *st, softact_real target_n, softact_real eps) {
    softact_real best = 0, best_err = 1e30;
    for (int k = 0; k <= 1024; ++k) {
        const softact_real x = (softact_real)k / 1024;
        softact_real err = softact_eval_n(st, x) - target_n;
        err = err < 0 ? -err : err;
        if (err < best_err) { best_err = err; best = x; }
        if (err < eps) break;
    }
    softact_step_n(st, best);
    return best;
}

int main(int argc, char **argv) {
    const long n = argc > 1 ? atol(argv[1]) : 1000;
    const char *mode = argc > 2 ? argv[2] : "bisect";
    const double span = SOFTACT_Y_MAX - SOFTACT_Y_MIN;
    softact_state st;
    softact_reset(&st);
    double acc = 0;
    for (long k = 0; k < n; ++k) {
        const double t = next_target();
        if (strcmp(mode, "scan") == 0)
            acc += scan_inverse(&st, (softact_real)((t - SOFTACT_Y_MIN) / span),
                                (softact_real)(0.05 / span));
        else if (strcmp(mode, "exact") == 0)
            acc += softact_command_exact(&st, (softact_real)t).x;
        else
            acc += softact_command(&st, (softact_real)t, (softact_real)0.05, 64).x;
    }
    printf("%.6f\n", acc);
    return 0;
}
