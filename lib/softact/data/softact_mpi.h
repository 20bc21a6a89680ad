/* softact_mpi.h: MPI forward model (seed 000 Eq. 3), stateful bisection inverse (Eq. 6-8) and
 * exact inverse. Copied by `softact export-c` beside the model's softact_model.h; plain C99, no
 * heap. Define SOFTACT_FLOAT for float arithmetic. */
#ifndef SOFTACT_MPI_H
#define SOFTACT_MPI_H
#include "softact_model.h"

#ifdef SOFTACT_FLOAT
typedef float softact_real;
#else
typedef double softact_real;
#endif

typedef struct {
    softact_real s[SOFTACT_NP];  /* play outputs */
    softact_real x;              /* the accepted input they were left at (normalised) */
} softact_state;

typedef struct {
    softact_real x;      /* accepted input (normalised in *_n functions, physical otherwise) */
    softact_real y;      /* output after it: the target when met, else the nearest reachable */
    int iterations;      /* bisection iterations, or linear pieces the exact inverse walked */
    int converged;       /* 1 when the target was met, 0 when clamped (or capped) */
} softact_result;

/* Demagnetised state: all play outputs zero, input 0. */
void softact_reset(softact_state *st);
/* Trial evaluation: normalised output at normalised input x; the state is not changed. */
softact_real softact_eval_n(const softact_state *st, softact_real x);
/* Accept input x: move the play states (Eq. 8) and return the output. */
softact_real softact_step_n(softact_state *st, softact_real x);
/* Bisection for the normalised target on [0, 1]; accepts the result into st. */
softact_result softact_inverse_n(softact_state *st, softact_real target, softact_real eps,
                                 int max_iter);
/* Exact inverse on [0, 1]: the root nearest the previous input on the branch the target
 * travels (up for a rising target, down for a falling one; the other side only when that one
 * has none); an unreachable target gets the input with the nearest output, converged = 0.
 * Accepts the result into st. */
softact_result softact_exact_n(softact_state *st, softact_real target);
/* Physical units: target position -> commanded pressure, eps in output units (e.g. 0.05 mm). */
softact_result softact_command(softact_state *st, softact_real target, softact_real eps,
                               int max_iter);
softact_result softact_command_exact(softact_state *st, softact_real target);
#endif
