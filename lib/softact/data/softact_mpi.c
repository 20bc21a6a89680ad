/* softact_mpi.c: see softact_mpi.h. Copied by `softact export-c`. */
#include "softact_mpi.h"

#define BIG ((softact_real)1e30)

static softact_real clamp(softact_real s, softact_real lo, softact_real hi) {
    s = s < lo ? lo : s;
    return s > hi ? hi : s;
}

static softact_real sabs(softact_real a) { return a < 0 ? -a : a; }

void softact_reset(softact_state *st) {
    for (int i = 0; i < SOFTACT_NP; ++i) st->s[i] = 0;
    st->x = 0;
}

static softact_real dead_zones(softact_real z) {
    softact_real y = z;
    for (int j = 0; j < SOFTACT_ND; ++j) {
        const softact_real d = (softact_real)SOFTACT_D[j];
        if (d > 0) { if (z > d) y += (softact_real)SOFTACT_V[j] * (z - d); }
        else if (d < 0) { if (z < d) y += (softact_real)SOFTACT_V[j] * (z - d); }
        else y += (softact_real)SOFTACT_V[j] * z;
    }
    return y;
}

softact_real softact_eval_n(const softact_state *st, softact_real x) {
    softact_real z = 0;
    for (int i = 0; i < SOFTACT_NP; ++i) {
        const softact_real r = (softact_real)SOFTACT_R[i];
        z += (softact_real)SOFTACT_W[i] * clamp(st->s[i], x - r, x + r);
    }
    return dead_zones(z);
}

softact_real softact_step_n(softact_state *st, softact_real x) {
    for (int i = 0; i < SOFTACT_NP; ++i) {
        const softact_real r = (softact_real)SOFTACT_R[i];
        st->s[i] = clamp(st->s[i], x - r, x + r);
    }
    st->x = x;
    return softact_eval_n(st, x);
}

softact_result softact_inverse_n(softact_state *st, softact_real target, softact_real eps,
                                 int max_iter) {
    softact_result res = {0, 0, 0, 0};
    const softact_real f_lo = softact_eval_n(st, 0) - target;
    const softact_real f_hi = softact_eval_n(st, 1) - target;
    if (sabs(f_lo) < eps) { res.x = 0; res.converged = 1; }
    else if (sabs(f_hi) < eps) { res.x = 1; res.converged = 1; }
    else if (f_lo > 0) { res.x = 0; }
    else if (f_hi < 0) { res.x = 1; }
    else {
        softact_real a = 0, b = 1;
        for (int it = 1; it <= max_iter; ++it) {
            res.x = (softact_real)0.5 * (a + b);
            const softact_real fm = softact_eval_n(st, res.x) - target;
            res.iterations = it;
            if (sabs(fm) < eps) { res.converged = 1; break; }
            if (fm < 0) a = res.x; else b = res.x;
        }
    }
    res.y = softact_step_n(st, res.x);
    return res;
}

/* ---- exact inverse: y(x) = F(z(x)) from the state, z piecewise linear in x (play i starts
 * to move where x passes s_i + r_i going up, s_i - r_i going down), F the dead-zone map,
 * tabulated at its breakpoints SOFTACT_BP with values SOFTACT_FB. */
static softact_real dz_map(softact_real z) {
    if (z <= (softact_real)SOFTACT_BP[0])
        return (softact_real)SOFTACT_FB[0] + (softact_real)SOFTACT_A_LO * (z - (softact_real)SOFTACT_BP[0]);
    if (z >= (softact_real)SOFTACT_BP[SOFTACT_NB - 1])
        return (softact_real)SOFTACT_FB[SOFTACT_NB - 1]
               + (softact_real)SOFTACT_A_HI * (z - (softact_real)SOFTACT_BP[SOFTACT_NB - 1]);
    int a = 0, b = SOFTACT_NB - 1;
    while (b - a > 1) {
        const int mid = (a + b) / 2;
        if ((softact_real)SOFTACT_BP[mid] <= z) a = mid; else b = mid;
    }
    return (softact_real)SOFTACT_FB[a] + ((softact_real)SOFTACT_FB[b] - (softact_real)SOFTACT_FB[a])
           * ((z - (softact_real)SOFTACT_BP[a]) / ((softact_real)SOFTACT_BP[b] - (softact_real)SOFTACT_BP[a]));
}

static int add_root(softact_real *zl, softact_real *zh, int n, softact_real lo, softact_real hi) {
    if (n > 0 && lo <= zh[n - 1]) {
        if (hi > zh[n - 1]) zh[n - 1] = hi;
        return n;
    }
    zl[n] = lo;
    zh[n] = hi;
    return n + 1;
}

/* Levels z with F(z) = t, ascending closed intervals: at most one per monotone run of F. */
static int z_roots(softact_real t, softact_real *zl, softact_real *zh) {
    int n = 0;
    for (int q = 0; q < SOFTACT_NRUN; ++q) {
        const int g0 = SOFTACT_RUN_G0[q], g1 = SOFTACT_RUN_G1[q];
        const softact_real sg = (softact_real)SOFTACT_RUN_SIGN[q];
        const int i0 = g0 > 0 ? g0 - 1 : 0, i1 = g1 < SOFTACT_NB ? g1 : SOFTACT_NB - 1;
        if (sg == 0) {
            if (t == (softact_real)SOFTACT_FB[i0])
                n = add_root(zl, zh, n, g0 > 0 ? (softact_real)SOFTACT_BP[g0 - 1] : -BIG,
                             g1 < SOFTACT_NB ? (softact_real)SOFTACT_BP[g1] : BIG);
            continue;
        }
        const softact_real f_first = sg * ((softact_real)SOFTACT_FB[i0] - t);
        const softact_real f_last = sg * ((softact_real)SOFTACT_FB[i1] - t);
        if ((g0 > 0 && f_first > 0) || (g1 < SOFTACT_NB && f_last < 0)) continue;
        softact_real z;
        if (f_first >= 0) {
            z = f_first > 0 ? (softact_real)SOFTACT_BP[0] + (t - (softact_real)SOFTACT_FB[0]) / (softact_real)SOFTACT_A_LO
                            : (softact_real)SOFTACT_BP[i0];
        } else if (f_last <= 0) {
            z = f_last < 0 ? (softact_real)SOFTACT_BP[SOFTACT_NB - 1]
                             + (t - (softact_real)SOFTACT_FB[SOFTACT_NB - 1]) / (softact_real)SOFTACT_A_HI
                           : (softact_real)SOFTACT_BP[i1];
        } else {
            int a = i0, b = i1;
            while (b - a > 1) {
                const int mid = (a + b) / 2;
                if (sg * ((softact_real)SOFTACT_FB[mid] - t) <= 0) a = mid; else b = mid;
            }
            z = (softact_real)SOFTACT_BP[a] + (t - (softact_real)SOFTACT_FB[a])
                * (((softact_real)SOFTACT_BP[b] - (softact_real)SOFTACT_BP[a])
                   / ((softact_real)SOFTACT_FB[b] - (softact_real)SOFTACT_FB[a]));
        }
        n = add_root(zl, zh, n, z, z);
    }
    return n;
}

/* From x on one side (dir = +1 up, -1 down): the plays that already move join the slope *g (in
 * index order, the order they start to move in every reachable state); returns where the piece
 * ends: where the next play starts to move, or end. */
static softact_real next_piece(softact_real dir, softact_real x, softact_real end,
                               const softact_state *st, int *idx, softact_real *g) {
    while (*idx < SOFTACT_NP) {
        const softact_real bi = st->s[*idx] + dir * (softact_real)SOFTACT_R[*idx];
        if ((bi - x) * dir > 0) return (bi - end) * dir < 0 ? bi : end;
        *g += (softact_real)SOFTACT_W[*idx];
        ++*idx;
    }
    return end;
}

/* Walk one side (dir = +1 up, -1 down) from x0 to end; the first root met goes to *x_out.
 * Returns 1 if there is one; *pieces counts the linear pieces walked. */
static int walk(softact_real dir, softact_real x0, softact_real z0, const softact_state *st,
                softact_real end, const softact_real *zl, const softact_real *zh, int nz,
                softact_real *x_out, int *pieces) {
    softact_real x = x0, z = z0, g = 0;
    int idx = 0;
    *pieces = 0;
    for (;;) {
        const softact_real b = next_piece(dir, x, end, st, &idx, &g);
        const softact_real zb = z + g * (b - x);
        const softact_real x_lo = x < b ? x : b, x_hi = x < b ? b : x;
        ++*pieces;
        if (zb > z) {
            for (int q = 0; q < nz; ++q) {
                if (zh[q] > z) {
                    const softact_real zc = zl[q] > z ? zl[q] : z;
                    if (zc > zb) break;
                    *x_out = clamp(x + (zc - z) / g, x_lo, x_hi);
                    return 1;
                }
            }
        } else if (zb < z) {
            for (int q = nz - 1; q >= 0; --q) {
                if (zl[q] < z) {
                    const softact_real zc = zh[q] < z ? zh[q] : z;
                    if (zc < zb) break;
                    *x_out = clamp(x + (zc - z) / g, x_lo, x_hi);
                    return 1;
                }
            }
        }
        if (b == end) return 0;
        x = b;
        z = zb;
    }
}

/* Unreachable target: the input on one side whose output is nearest t (piece ends and the
 * turning points of F are the only candidates); best = {error, distance from x0, input}. */
static void walk_nearest(softact_real dir, softact_real x0, softact_real z0,
                         const softact_state *st, softact_real end, softact_real t,
                         softact_real *best) {
    softact_real x = x0, z = z0, g = 0;
    int idx = 0;
    for (;;) {
        const softact_real b = next_piece(dir, x, end, st, &idx, &g);
        const softact_real zb = z + g * (b - x);
        for (int f = 0; f < SOFTACT_NFOLD; ++f) {
            const softact_real zf = (softact_real)SOFTACT_BP[SOFTACT_FOLDS[f]];
            if ((zf - z) * (zf - zb) < 0) {
                const softact_real xf = x + (zf - z) / g;
                const softact_real err = sabs((softact_real)SOFTACT_FB[SOFTACT_FOLDS[f]] - t);
                const softact_real dist = sabs(xf - x0);
                if (err < best[0] || (err == best[0] && dist < best[1])) {
                    best[0] = err; best[1] = dist; best[2] = xf;
                }
            }
        }
        const softact_real err = sabs(dz_map(zb) - t), dist = sabs(b - x0);
        if (err < best[0] || (err == best[0] && dist < best[1])) {
            best[0] = err; best[1] = dist; best[2] = b;
        }
        if (b == end) return;
        x = b;
        z = zb;
    }
}

softact_result softact_exact_n(softact_state *st, softact_real target) {
    softact_result res = {0, 0, 0, 0};
    softact_real zl[SOFTACT_NRUN + 1], zh[SOFTACT_NRUN + 1];
    const int nz = z_roots(target, zl, zh);
    const softact_real x0 = st->x;
    softact_real z0 = 0, x = x0, pref = 1;
    for (int i = 0; i < SOFTACT_NP; ++i) z0 += (softact_real)SOFTACT_W[i] * st->s[i];
    int found = 0, pieces = 0;
    for (int q = 0; q < nz; ++q)
        if (zl[q] <= z0 && z0 <= zh[q]) found = 1;       /* the previous input meets it */
    if (!found) {
        int more = 0;
        pref = target > dz_map(z0) ? 1 : -1;
        found = walk(pref, x0, z0, st, pref > 0 ? 1 : 0, zl, zh, nz, &x, &pieces);
        if (!found) {
            found = walk(-pref, x0, z0, st, pref > 0 ? 0 : 1, zl, zh, nz, &x, &more);
            pieces += more;
        }
    }
    if (!found) {
        softact_real best[3];
        best[0] = sabs(dz_map(z0) - target); best[1] = 0; best[2] = x0;
        walk_nearest(pref, x0, z0, st, pref > 0 ? 1 : 0, target, best);
        walk_nearest(-pref, x0, z0, st, pref > 0 ? 0 : 1, target, best);
        x = best[2];
        found = best[0] <= (softact_real)1e-12;          /* met to rounding at a range end */
    }
    softact_real z = 0;
    for (int i = 0; i < SOFTACT_NP; ++i) {
        const softact_real r = (softact_real)SOFTACT_R[i];
        st->s[i] = clamp(st->s[i], x - r, x + r);
        z += (softact_real)SOFTACT_W[i] * st->s[i];
    }
    st->x = x;
    res.x = x;
    res.y = dz_map(z);
    res.iterations = pieces;
    res.converged = found;
    return res;
}

static softact_real to_n(softact_real target) {
    return (target - (softact_real)SOFTACT_Y_MIN) / (softact_real)(SOFTACT_Y_MAX - SOFTACT_Y_MIN);
}

static softact_result to_physical(softact_result res) {
    res.x = (softact_real)SOFTACT_X_MIN + res.x * (softact_real)(SOFTACT_X_MAX - SOFTACT_X_MIN);
    res.y = (softact_real)SOFTACT_Y_MIN + res.y * (softact_real)(SOFTACT_Y_MAX - SOFTACT_Y_MIN);
    return res;
}

softact_result softact_command(softact_state *st, softact_real target, softact_real eps,
                               int max_iter) {
    const softact_real y_span = (softact_real)(SOFTACT_Y_MAX - SOFTACT_Y_MIN);
    return to_physical(softact_inverse_n(st, to_n(target), eps / y_span, max_iter));
}

softact_result softact_command_exact(softact_state *st, softact_real target) {
    return to_physical(softact_exact_n(st, to_n(target)));
}
