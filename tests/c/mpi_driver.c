/* Test driver for the exported MPI code: reads one target per line (physical units) from stdin,
 * prints "x iterations converged" per line. Usage: mpi_driver EPS MAX_ITER */
#include <stdio.h>
#include <stdlib.h>
#include "softact_mpi.h"

int main(int argc, char **argv) {
    const double eps = argc > 1 ? atof(argv[1]) : 0.05;
    const int max_iter = argc > 2 ? atoi(argv[2]) : 64;
    softact_state st;
    softact_reset(&st);
    double target;
    while (scanf("%lf", &target) == 1) {
        softact_result r = softact_command(&st, (softact_real)target, (softact_real)eps, max_iter);
        printf("%.17g %d %d\n", (double)r.x, r.iterations, r.converged);
    }
    return 0;
}
