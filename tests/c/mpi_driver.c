/* Test driver for the exported MPI code: reads one target per line (physical units) from stdin,
 * prints "x y iterations converged" per line.
 * Usage: mpi_driver bisect EPS MAX_ITER | mpi_driver exact */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "softact_mpi.h"

int main(int argc, char **argv) {
    const int exact = argc > 1 && strcmp(argv[1], "exact") == 0;
    const double eps = argc > 2 ? atof(argv[2]) : 0.05;
    const int max_iter = argc > 3 ? atoi(argv[3]) : 64;
    softact_state st;
    softact_reset(&st);
    double target;
    while (scanf("%lf", &target) == 1) {
        const softact_result r = exact ? softact_command_exact(&st, (softact_real)target)
                                       : softact_command(&st, (softact_real)target,
                                                         (softact_real)eps, max_iter);
        printf("%.17g %.17g %d %d\n", (double)r.x, (double)r.y, r.iterations, r.converged);
    }
    return 0;
}
