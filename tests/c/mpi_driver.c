/* Test driver for the exported MPI code: reads one target per line (physical units) from FILE
 * (default stdin), prints "x y iterations converged" per line. Built for the host by
 * tests/test_export_c.py and for the Cortex-M7 (run under QEMU) by `make firmware-check`.
 * Usage: mpi_driver exact [FILE] | mpi_driver bisect EPS MAX_ITER [FILE] */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "softact_mpi.h"

int main(int argc, char **argv) {
    const int exact = argc > 1 && strcmp(argv[1], "exact") == 0;
    const double eps = !exact && argc > 2 ? atof(argv[2]) : 0.05;
    const int max_iter = !exact && argc > 3 ? atoi(argv[3]) : 64;
    const int file_arg = exact ? 2 : 4;
    FILE *in = argc > file_arg ? fopen(argv[file_arg], "r") : stdin;
    if (in == NULL) {
        fprintf(stderr, "mpi_driver: cannot open %s\n", argv[file_arg]);
        return 2;
    }
    softact_state st;
    softact_reset(&st);
    double target;
    while (fscanf(in, "%lf", &target) == 1) {
        const softact_result r = exact ? softact_command_exact(&st, (softact_real)target)
                                       : softact_command(&st, (softact_real)target,
                                                         (softact_real)eps, max_iter);
        printf("%.17g %.17g %d %d\n", (double)r.x, (double)r.y, r.iterations, r.converged);
    }
    return 0;
}
