/* Compiled hot path of fila_petsc: grand mobility, constrained right-hand side, one step of a
 * fixed-step geometric BDF formula (any order: its history comes in precomputed) solved by Broyden's method, and the step's linearisation with the tangent of a recorded flow
 * (integrate/tangent.py).
 *
 * The same as the NumPy references, which the tests check them against to round-off: the mobility
 * (model/mobility_ref.py), the tangents, centres, loads and constrained velocities
 * (model/filament_ref.py), the step's residual and Broyden's iteration (integrate/bdf_ref.py).
 * Different: the approximate Jacobian Broyden starts from. Both are forward differences of the
 * residual with steps 1e-7 (1 + |z_j|), but bdf_ref's takes the free-space self mobility ("local",
 * the paper's choice) in place of the model's, while approximate_jacobian here evaluates the model's
 * mobility once, at the positions of the starting guess, and holds it fixed (far fewer iterations,
 * docs/model.md). So the two are the same function (up to the rounding of the differences) for
 * mobility "local" only; the converged steps agree to the solver's tolerance for every model.
 *
 * The dense LU and Cholesky factorisations call LAPACK's dgetrf and dpotrf when linalg.py hands them
 * over (set_lapack: the LAPACK PETSc links, checked on test matrices), else the loops below.
 *
 * Arrays cross the Python boundary through the buffer protocol as C-contiguous float64, so the
 * build needs Python's headers only (no NumPy headers: Debian's NumPy 1.24 stays untouched).
 * Parameters cross by name, never by position: a FilamentParams is read once per Filament into a
 * capsule (params), and a step's data from a StepProblem (integrate/bdf.py) at each call.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

enum { MOB_RPY_WALL, MOB_RPY, MOB_LOCAL };
static const char *const MOBILITY_NAMES[] = {"rpy-wall", "rpy", "local"};   /* params.MODELS */
enum { FRAME_MATERIAL, FRAME_LAB };
static const char *const FRAME_NAMES[] = {"material", "lab"};                /* params.FRAMES */

/* A FilamentParams, field by field under its names (KT, follower_magnitude and kappa_strain are its
 * derived properties; link_k, link_kt and link_b its link_stiffness, link_twist and link_beta: N - 1
 * factors each, held after the struct), and the layout of the unknowns it implies. */
typedef struct {
    int N, planar, mobility, frame;
    double dL, a, eta, KB, KT, follower_magnitude, kappa_strain, beta, barrier;
    const double *link_k, *link_kt, *link_b;
    int nseg, ntr, nrot, nlam, nu, n;  /* components per segment, unknowns */
    int comp[6], tdim[3], rdim[3];
} fil_t;

static void fil_layout(fil_t *F)
{
    if (F->planar) {
        int c[3] = {0, 2, 4};
        F->nseg = 3; F->ntr = 2; F->nrot = 1;
        memcpy(F->comp, c, sizeof c);
        F->tdim[0] = 0; F->tdim[1] = 2; F->rdim[0] = 1;
    } else {
        F->nseg = 6; F->ntr = 3; F->nrot = 3;
        for (int k = 0; k < 6; k++) F->comp[k] = k;
        for (int k = 0; k < 3; k++) F->tdim[k] = F->rdim[k] = k;
    }
    F->nlam = F->N * F->ntr + F->nrot;
    F->nu = (F->N - 1) * F->nrot;
    F->n = F->N * F->nseg;
}

/* ---------------------------------------------------------------- quaternions */

static void qmul(const double *p, const double *q, double *r)
{
    double r0 = p[0]*q[0] - p[1]*q[1] - p[2]*q[2] - p[3]*q[3];
    double r1 = p[0]*q[1] + q[0]*p[1] + p[2]*q[3] - p[3]*q[2];
    double r2 = p[0]*q[2] + q[0]*p[2] + p[3]*q[1] - p[1]*q[3];
    double r3 = p[0]*q[3] + q[0]*p[3] + p[1]*q[2] - p[2]*q[1];
    r[0] = r0; r[1] = r1; r[2] = r2; r[3] = r3;
}

static void qexp(const double *u, double *q)
{
    double th = sqrt(u[0]*u[0] + u[1]*u[1] + u[2]*u[2]);
    double s = th < 1e-4 ? 0.5 - th*th/48.0 : sin(0.5*th)/th;
    q[0] = cos(0.5*th); q[1] = s*u[0]; q[2] = s*u[1]; q[3] = s*u[2];
}

/* The rotation vector of a unit quaternion with q0 >= 0 (quaternion.qlog). */
static void qlog(const double *q, double *u)
{
    double s = sqrt(q[1]*q[1] + q[2]*q[2] + q[3]*q[3]);
    double c = s < 1e-12 ? 2.0 : 2.0*atan2(s, q[0])/s;
    u[0] = c*q[1]; u[1] = c*q[2]; u[2] = c*q[3];
}

/* Increments w (nu) of q1 about q0, q1 = q0 (+) w: the rotation vectors of q1_i (x) conj(q0_i) in the
 * hemisphere r0 >= 0 (Filament.difference; the BDF history's chart offsets, every step). */
static void difference(const fil_t *F, const double *q1, const double *q0, double *w)
{
    for (int i = 1; i < F->N; i++) {
        double c[4] = {q0[4*i], -q0[4*i+1], -q0[4*i+2], -q0[4*i+3]}, r[4], u[3];
        qmul(q1 + 4*i, c, r);
        if (r[0] < 0) for (int k = 0; k < 4; k++) r[k] = -r[k];
        qlog(r, u);
        if (F->planar) w[i-1] = u[1];
        else memcpy(w + 3*(i-1), u, sizeof u);
    }
}

static void rotmat(const double *q, double *R)
{
    double w = q[0], x = q[1], y = q[2], z = q[3];
    R[0] = 1 - 2*(y*y + z*z); R[1] = 2*(x*y - w*z);     R[2] = 2*(x*z + w*y);
    R[3] = 2*(x*y + w*z);     R[4] = 1 - 2*(x*x + z*z); R[5] = 2*(y*z - w*x);
    R[6] = 2*(x*z - w*y);     R[7] = 2*(y*z + w*x);     R[8] = 1 - 2*(x*x + y*y);
}

static void cross(const double *a, const double *b, double *c)
{
    double c0 = a[1]*b[2] - a[2]*b[1], c1 = a[2]*b[0] - a[0]*b[2], c2 = a[0]*b[1] - a[1]*b[0];
    c[0] = c0; c[1] = c1; c[2] = c2;
}

static void dexpinv(const double *u, const double *v, double *out)
{
    double th = sqrt(u[0]*u[0] + u[1]*u[1] + u[2]*u[2]);
    double c = th < 1e-3 ? 1.0/12.0 + th*th/720.0 : (1.0 - 0.5*th/tan(0.5*th))/(th*th);
    double uv[3], uuv[3];
    cross(u, v, uv); cross(u, uv, uuv);
    for (int k = 0; k < 3; k++) out[k] = v[k] - 0.5*uv[k] + c*uuv[k];
}

/* ---------------------------------------------------------------- mobility blocks */
/* Each writes a 3x3 row-major block; conventions of mobility_ref.py. */

static void rpy_pair(const double *r, double a, double eta, double *uf, double *wt, double *wf)
{
    double d = sqrt(r[0]*r[0] + r[1]*r[1] + r[2]*r[2]), id = 1/d, id2 = id*id, id3 = id2*id;
    double e[3] = {r[0]*id, r[1]*id, r[2]*id};
    double ci, ce, ri, re, c, k8 = 1/(8*M_PI*eta);
    if (d > 2*a) {
        ci = (1 + 2*a*a*id2/3)*k8*id;
        ce = (1 - 2*a*a*id2)*k8*id;
    } else {
        ci = (1 - 9*d/(32*a))/(6*M_PI*eta*a);
        ce = (3*d/(32*a))/(6*M_PI*eta*a);
    }
    if (d >= 2*a) {
        ri = -0.5*k8*id3;
        re = 1.5*k8*id3;
        c = k8*id3;
    } else {
        double s = d/a;
        ri = (1 - 27*s/32 + 5*s*s*s/64)/(8*M_PI*eta*a*a*a);
        re = (9*s/32 - 3*s*s*s/64)/(8*M_PI*eta*a*a*a);
        c = (1 - 3*d/(8*a))/(16*M_PI*eta*a*a*a);
    }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            uf[3*i+j] = (i == j)*ci + ce*e[i]*e[j];
            wt[3*i+j] = (i == j)*ri + re*e[i]*e[j];
        }
    /* W = c F x r = -c [r]_x F */
    wf[0] = 0;       wf[1] = c*r[2];  wf[2] = -c*r[1];
    wf[3] = -c*r[2]; wf[4] = 0;       wf[5] = c*r[0];
    wf[6] = c*r[1];  wf[7] = -c*r[0]; wf[8] = 0;
}

static void wall_self(double h, double a, double eta, double *uf, double *wt, double *wf)
{
    double x = a/h, x3 = x*x*x, x5 = x3*x*x;
    memset(uf, 0, 9*sizeof(double)); memset(wt, 0, 9*sizeof(double)); memset(wf, 0, 9*sizeof(double));
    uf[0] = uf[4] = -(9*x - 2*x3 + x5)/12/(8*M_PI*eta*a);
    uf[8] = -(9*x - 4*x3 + x5)/6/(8*M_PI*eta*a);
    wt[0] = wt[4] = -5*x3/16/(8*M_PI*eta*a*a*a);
    wt[8] = -x3/8/(8*M_PI*eta*a*a*a);
    double c = x3*x/(64*M_PI*eta*a*a);
    wf[1] = -c; wf[3] = c;
}

/* Image-system geometry of a pair: unit vector and length (in a) of (x_i - x_j, y_i - y_j, z_i + z_j),
 * its inverse powers, and h_hat = z_j / (z_i + z_j). */
typedef struct { double e[3], d, i1, i2, i3, i4, i5, hh; } wall_geom;

static wall_geom wall_geometry(const double *xi, const double *xj, double a)
{
    wall_geom g;
    double R[3] = {(xi[0]-xj[0])/a, (xi[1]-xj[1])/a, (xi[2]+xj[2])/a};
    g.d = sqrt(R[0]*R[0] + R[1]*R[1] + R[2]*R[2]);
    g.i1 = 1/g.d; g.i2 = g.i1*g.i1; g.i3 = g.i2*g.i1; g.i4 = g.i2*g.i2; g.i5 = g.i4*g.i1;
    for (int k = 0; k < 3; k++) g.e[k] = R[k]*g.i1;
    g.hh = xj[2]/(xi[2] + xj[2]);
    return g;
}

/* The geometry of the pair (j, i) from that of (i, j): the in-plane direction reversed, h_hat -> 1 - h_hat. */
static wall_geom wall_swapped(wall_geom g, const double *xi, const double *xj)
{
    g.e[0] = -g.e[0]; g.e[1] = -g.e[1];
    g.hh = xi[2]/(xi[2] + xj[2]);
    return g;
}

/* Wall corrections to U_i <- F_j and W_i <- T_j (each the transpose of its (j, i) block). */
static void wall_pair_symmetric(const wall_geom *g, double a, double eta, double *uf, double *wt)
{
    const double *e = g->e;
    double ex = e[0], ey = e[1], ez = e[2], hh = g->hh, i1 = g->i1, i3 = g->i3, i5 = g->i5, ez2 = ez*ez;
    double nt = 1/(8*M_PI*eta*a), nr = nt/(a*a);

    double f1 = -(3*(1 + 2*hh*(1 - hh)*ez2)*i1 + 2*(1 - 3*ez2)*i3 - 2*(1 - 5*ez2)*i5)/3;
    double f2 = -(3*(1 - 6*hh*(1 - hh)*ez2)*i1 - 6*(1 - 5*ez2)*i3 + 10*(1 - 7*ez2)*i5)/3;
    double f3 = ez*(3*hh*(1 - 6*(1 - hh)*ez2)*i1 - 6*(1 - 5*ez2)*i3 + 10*(2 - 7*ez2)*i5)*2/3;
    double f4 = ez*(3*hh*i1 - 10*i5)*2/3;
    double f5 = -(3*hh*hh*ez2*i1 + 3*ez2*i3 + (2 - 15*ez2)*i5)*4/3;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            uf[3*i+j] = nt*((i == j)*f1 + f2*e[i]*e[j] + (j == 2)*f3*e[i] + (i == 2)*f4*e[j]
                            + (i == 2 && j == 2)*f5);

    double g1 = 0.5*(1 - 6*ez2)*i3, g2 = -1.5*i3, g3 = 3*ez*i3, g4 = 3*i3;
    double zxe[3] = {-ey, ex, 0};
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            wt[3*i+j] = nr*((i == j)*g1 + g2*e[i]*e[j] + g4*zxe[i]*zxe[j] + (i == 2)*g3*e[j]);

}

/* Wall correction to W_i <- F_j (not related to W_j <- F_i by symmetry). */
static void wall_pair_rot_trans(const wall_geom *g, double a, double eta, double *wf)
{
    double ex = g->e[0], ey = g->e[1], ez = g->e[2], hh = g->hh, i2 = g->i2, i4 = g->i4, ez2 = ez*ez;
    double nc = 1/(8*M_PI*eta*a*a);
    double h1 = i2, h2 = 2*(6*hh*ez2*i2 + (1 - 10*ez2)*i4);
    double h3 = -2*ez*(3*hh*i2 - 5*i4), h4 = -2*ez*(hh*i2 - i4);
    wf[0] = nc*(h3*ex*ey);
    wf[1] = nc*(-h1*ez + h3*ey*ey - h4);
    wf[2] = nc*((h1 + h2)*ey + h3*ey*ez);
    wf[3] = nc*(h1*ez - h3*ex*ex + h4);
    wf[4] = nc*(-h3*ex*ey);
    wf[5] = nc*(-(h1 + h2)*ex - h3*ex*ez);
    wf[6] = nc*(-h1*ey);
    wf[7] = nc*(h1*ex);
    wf[8] = 0;
}

/* The self blocks of particle at height h: U <- F, W <- T, W <- F (U <- T is its transpose). */
static void self_blocks(double h, double a, double eta, int model, double *uf, double *wt, double *wf)
{
    double suf[9], swt[9], swf[9];
    memset(uf, 0, 9*sizeof(double)); memset(wt, 0, 9*sizeof(double)); memset(wf, 0, 9*sizeof(double));
    for (int k = 0; k < 3; k++) {
        uf[4*k] = 1/(6*M_PI*eta*a);
        wt[4*k] = 1/(8*M_PI*eta*a*a*a);
    }
    if (model == MOB_RPY_WALL) {
        wall_self(h, a, eta, suf, swt, swf);
        for (int k = 0; k < 9; k++) { uf[k] += suf[k]; wt[k] += swt[k]; wf[k] += swf[k]; }
    }
}

/* The pair blocks of particles i != j: U_i <- F_j, W_i <- T_j, W_i <- F_j, and W_j <- F_i (the (j, i)
 * blocks are their transposes, M = M^T, but for W_j <- F_i, which is computed on its own). */
static void pair_blocks(const double *xi, const double *xj, double a, double eta, int model,
                        double *uf, double *wt, double *wf, double *wfji)
{
    double r[3] = {xi[0]-xj[0], xi[1]-xj[1], xi[2]-xj[2]}, suf[9], swt[9], swf[9];
    rpy_pair(r, a, eta, uf, wt, wf);
    for (int k = 0; k < 9; k++) wfji[k] = -wf[k];        /* free-space part is odd in r */
    if (model == MOB_RPY_WALL) {
        wall_geom g = wall_geometry(xi, xj, a), gs = wall_swapped(g, xi, xj);
        wall_pair_symmetric(&g, a, eta, suf, swt);
        wall_pair_rot_trans(&g, a, eta, swf);
        for (int k = 0; k < 9; k++) { uf[k] += suf[k]; wt[k] += swt[k]; wf[k] += swf[k]; }
        wall_pair_rot_trans(&gs, a, eta, swf);
        for (int k = 0; k < 9; k++) wfji[k] += swf[k];
    }
}

/* Full 6n x 6n grand mobility, particle-interleaved rows [U, W], columns [F, T]. */
static void grand_mobility(int n, const double *x, double a, double eta, int model, double *M)
{
    int ld = 6*n;
    double uf[9], wt[9], wf[9], wfji[9];
    memset(M, 0, sizeof(double)*ld*ld);
#define BLK(row, col, r, c) M[((size_t)(row) + (r))*ld + (col) + (c)]
    for (int i = 0; i < n; i++) {
        self_blocks(x[3*i+2], a, eta, model, uf, wt, wf);
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++) {
                BLK(6*i, 6*i, r, c) = uf[3*r+c];
                BLK(6*i + 3, 6*i + 3, r, c) = wt[3*r+c];
                BLK(6*i + 3, 6*i, r, c) = wf[3*r+c];
                BLK(6*i, 6*i + 3, c, r) = wf[3*r+c];
            }
    }
    if (model == MOB_LOCAL) return;
    for (int i = 0; i < n; i++)
        for (int j = i + 1; j < n; j++) {
            pair_blocks(x + 3*i, x + 3*j, a, eta, model, uf, wt, wf, wfji);
            for (int rr = 0; rr < 3; rr++)
                for (int c = 0; c < 3; c++) {
                    BLK(6*i, 6*j, rr, c) = BLK(6*j, 6*i, c, rr) = uf[3*rr+c];
                    BLK(6*i + 3, 6*j + 3, rr, c) = BLK(6*j + 3, 6*i + 3, c, rr) = wt[3*rr+c];
                    BLK(6*i + 3, 6*j, rr, c) = BLK(6*j, 6*i + 3, c, rr) = wf[3*rr+c];
                    BLK(6*j + 3, 6*i, rr, c) = BLK(6*i, 6*j + 3, c, rr) = wfji[3*rr+c];
                }
        }
#undef BLK
}

/* Which groups of particles the mobility couples: the particles in groups of `per` (a filament's
 * segments), coupled[g*groups + h] nonzero where groups g and h interact. NULL couples every pair. */
typedef struct {
    int per, groups;
    const unsigned char *coupled;
} coupling_t;

/* The grand mobility's product [U; W] = M [F; T] for n particles (layouts as grand_mobility), matrix-free:
 * every pair's blocks computed once and applied both ways, O(n^2) work and O(n) memory; the pairs of
 * groups that `c` (if not NULL) leaves uncoupled are skipped (their blocks taken as zero). */
static void mobility_product_part(int n, const double *x, const double *ft, int i0, int i1, double a, double eta,
                                  int model, const coupling_t *c, double *uw);

static void mobility_product(int n, const double *x, const double *ft, double a, double eta, int model,
                             const coupling_t *c, double *uw)
{
    mobility_product_part(n, x, ft, 0, n, a, eta, model, c, uw);
}

/* The part of the product from the rows i0 <= i < i1: their self blocks and their pairs with every j > i
 * (applied both ways). Parts over a partition of the rows sum to the product: ranks split its pairs. */
static void mobility_product_part(int n, const double *x, const double *ft, int i0, int i1, double a, double eta,
                                  int model, const coupling_t *c, double *uw)
{
    double uf[9], wt[9], wf[9], wfji[9];
    memset(uw, 0, 6*(size_t)n*sizeof(double));
    for (int i = i0; i < i1; i++) {
        const double *fi = ft + 6*i, *ti = fi + 3;
        double *ui = uw + 6*i, *wi = ui + 3;
        self_blocks(x[3*i+2], a, eta, model, uf, wt, wf);
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++) {
                ui[r] += uf[3*r+c]*fi[c] + wf[3*c+r]*ti[c];
                wi[r] += wt[3*r+c]*ti[c] + wf[3*r+c]*fi[c];
            }
    }
    if (model == MOB_LOCAL) return;
    for (int i = i0; i < i1; i++)
        for (int j = i + 1; j < n; j++) {
            if (c && c->coupled && !c->coupled[(i/c->per)*c->groups + j/c->per]) {
                j = (j/c->per + 1)*c->per - 1;            /* the rest of j's group */
                continue;
            }
            const double *fi = ft + 6*i, *ti = fi + 3, *fj = ft + 6*j, *tj = fj + 3;
            double *ui = uw + 6*i, *wi = ui + 3, *uj = uw + 6*j, *wj = uj + 3;
            pair_blocks(x + 3*i, x + 3*j, a, eta, model, uf, wt, wf, wfji);
            for (int r = 0; r < 3; r++)
                for (int c = 0; c < 3; c++) {
                    ui[r] += uf[3*r+c]*fj[c] + wfji[3*c+r]*tj[c];
                    wi[r] += wt[3*r+c]*tj[c] + wf[3*r+c]*fj[c];
                    uj[r] += uf[3*c+r]*fi[c] + wf[3*c+r]*ti[c];
                    wj[r] += wt[3*c+r]*ti[c] + wfji[3*r+c]*fi[c];
                }
        }
}

/* ---------------------------------------------------------------- the filament */

typedef struct {
    double *t, *Y, *F, *T, *fext, *M6, *M, *B, *A, *U, *rhs;
} work_t;

static double *wk_alloc(work_t *w, const fil_t *F)
{
    int N = F->N, n = F->n, nl = F->nlam;
    size_t sz = 3*N + 3*N + 3*N + 3*N + n + 36*(size_t)N*N + (size_t)n*n + (size_t)n*nl
                + (size_t)nl*nl + n + nl;
    double *base = malloc(sz*sizeof(double)), *p = base;
    if (!base) return NULL;
    w->t = p; p += 3*N; w->Y = p; p += 3*N; w->F = p; p += 3*N; w->T = p; p += 3*N;
    w->fext = p; p += n; w->M6 = p; p += 36*(size_t)N*N; w->M = p; p += (size_t)n*n;
    w->B = p; p += (size_t)n*nl; w->A = p; p += (size_t)nl*nl; w->U = p; p += n; w->rhs = p;
    return base;
}

static void tangents_positions(const fil_t *F, const double *q, double *t, double *Y)
{
    double R[9];
    for (int i = 0; i < F->N; i++) {
        rotmat(q + 4*i, R);
        t[3*i] = R[0]; t[3*i+1] = R[3]; t[3*i+2] = R[6];
    }
    Y[0] = 0; Y[1] = 0; Y[2] = 0.5*F->dL;
    for (int i = 0; i + 1 < F->N; i++)
        for (int k = 0; k < 3; k++)
            Y[3*(i+1)+k] = Y[3*i+k] + 0.5*F->dL*(t[3*i+k] + t[3*(i+1)+k]);
}

static double barrier_mag(double s, double cut, double strength)
{
    double x = (cut*cut - s*s)/(cut*cut);
    if (x <= 0) return 0;
    return strength*x*x*x*x;
}

/* Link moment M_{i+1/2} (lab frame) from q_i, q_{i+1}. */
static void link_moment(const fil_t *F, const double *qi, const double *qj, int link, double *Mout)
{
    double qc[4] = {qi[0], -qi[1], -qi[2], -qi[3]}, p[4], s[4], qm[4], dq[4], qmc[4], b4[4], R[9];
    qmul(qj, qc, p);
    double c = sqrt(0.5*(1 + p[0]));
    s[0] = c; s[1] = p[1]/(2*c); s[2] = p[2]/(2*c); s[3] = p[3]/(2*c);
    qmul(s, qi, qm);
    for (int k = 0; k < 4; k++) dq[k] = qj[k] - qi[k];
    qmc[0] = qm[0]; qmc[1] = -qm[1]; qmc[2] = -qm[2]; qmc[3] = -qm[3];
    qmul(qmc, dq, b4);
    double b1 = 2*b4[1]/F->dL, b2 = 2*b4[2]/F->dL, b3 = 2*b4[3]/F->dL;
    double intrinsic = F->frame == FRAME_MATERIAL ? F->kappa_strain : 0.0;   /* lab frame: below */
    double kb = F->KB*F->link_k[link];
    double body[3] = {F->KT*F->link_kt[link]*b1, kb*(b2 - intrinsic), F->beta*F->link_b[link]*F->KB*F->link_k[link]*b3};
    rotmat(qm, R);
    for (int k = 0; k < 3; k++) Mout[k] = R[3*k]*body[0] + R[3*k+1]*body[1] + R[3*k+2]*body[2];
    if (F->frame == FRAME_LAB) Mout[1] -= kb*F->kappa_strain;
}

/* External loads (everything but the constraint reactions) in the compact layout. */
static void external_loads(const fil_t *F, const double *q, const double *t, const double *Y,
                           const double *extra, double *Fo, double *To, double *fext)
{
    int N = F->N;
    double scale = F->barrier*F->KB/(F->a*F->a), cut2 = 2.2*F->a*2.2*F->a, Mlk[3];
    memset(Fo, 0, 3*N*sizeof(double)); memset(To, 0, 3*N*sizeof(double));
    for (int i = 0; i < N; i++) {
        Fo[3*i+2] += barrier_mag(Y[3*i+2], 1.1*F->a, scale);
        for (int j = i + 2; j < N; j++) {
            double r[3] = {Y[3*i]-Y[3*j], Y[3*i+1]-Y[3*j+1], Y[3*i+2]-Y[3*j+2]};
            double d2 = r[0]*r[0] + r[1]*r[1] + r[2]*r[2];
            if (d2 >= cut2) continue;                /* out of contact: no square root */
            double d = sqrt(d2), m = barrier_mag(d, 2.2*F->a, scale);
            if (m == 0) continue;
            for (int k = 0; k < 3; k++) { Fo[3*i+k] += m*r[k]/d; Fo[3*j+k] -= m*r[k]/d; }
        }
    }
    for (int k = 0; k < 3; k++) Fo[3*(N-1)+k] -= F->follower_magnitude*t[3*(N-1)+k];
    if (extra) for (int k = 0; k < 3*N; k++) Fo[k] += extra[k];
    for (int i = 0; i + 1 < N; i++) {
        link_moment(F, q + 4*i, q + 4*(i+1), i, Mlk);
        for (int k = 0; k < 3; k++) { To[3*i+k] += Mlk[k]; To[3*(i+1)+k] -= Mlk[k]; }
    }
    for (int i = 0; i < N; i++) {
        for (int k = 0; k < F->ntr; k++) fext[i*F->nseg + k] = Fo[3*i + F->tdim[k]];
        for (int k = 0; k < F->nrot; k++) fext[i*F->nseg + F->ntr + k] = To[3*i + F->rdim[k]];
    }
}

/* Column k of G^T (loads of a unit multiplier): up to 8 (index, coefficient) entries. */
static int gt_column(const fil_t *F, const double *t, int k, int *idx, double *cf)
{
    int ns = F->nseg, nt = F->ntr, nr = F->nrot;
    if (k < nt) { idx[0] = k; cf[0] = 1; return 1; }
    if (k < nt + nr) { idx[0] = k; cf[0] = 1; return 1; }
    int l = (k - nt - nr)/nt, c = (k - nt - nr) % nt, m = 0;
    double e[3] = {0, 0, 0}, h = 0.5*F->dL, tx[3];
    e[F->tdim[c]] = 1;
    idx[m] = l*ns + c; cf[m++] = -1;
    idx[m] = (l+1)*ns + c; cf[m++] = 1;
    for (int s = 0; s < 2; s++) {
        cross(t + 3*(l + s), e, tx);
        for (int r = 0; r < nr; r++) { idx[m] = (l + s)*ns + nt + r; cf[m++] = -h*tx[F->rdim[r]]; }
    }
    return m;
}

static void reduced_mobility(const fil_t *F, const double *Y, int model, work_t *w)
{
    int n = F->n, ns = F->nseg, N = F->N;
    if (!F->planar) { grand_mobility(N, Y, F->a, F->eta, model, w->M); return; }
    grand_mobility(N, Y, F->a, F->eta, model, w->M6);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++)
            w->M[i*n + j] = w->M6[(6*(i/ns) + F->comp[i % ns])*6*N + 6*(j/ns) + F->comp[j % ns]];
}

/* a . b over n entries in four interleaved sums: strict C evaluation order keeps one running sum from
 * vectorising, and these dot products are a fifth of a time step. */
static double dot(int n, const double *a, const double *b)
{
    double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    int k = 0;
    for (; k + 3 < n; k += 4) {
        s0 += a[k]*b[k]; s1 += a[k+1]*b[k+1]; s2 += a[k+2]*b[k+2]; s3 += a[k+3]*b[k+3];
    }
    for (; k < n; k++) s0 += a[k]*b[k];
    return (s0 + s1) + (s2 + s3);
}

static void matvec(int n, const double *M, const double *x, double *y)
{
    for (int i = 0; i < n; i++) y[i] = dot(n, M + (size_t)i*n, x);
}

/* ---------------------------------------------------------------- dense factorisations */

/* LAPACK's Fortran interface with 32-bit integers (and the hidden length of a character argument);
 * NULL until set_lapack installs checked routines. */
typedef void lapack_dgetrf(const int *m, const int *n, double *a, const int *lda, int *ipiv, int *info);
typedef void lapack_dpotrf(const char *uplo, const int *n, double *a, const int *lda, int *info, size_t uplo_len);
static lapack_dgetrf *dgetrf_fn = NULL;
static lapack_dpotrf *dpotrf_fn = NULL;

static void transpose(int n, double *A)
{
    for (int i = 0; i < n; i++)
        for (int j = i + 1; j < n; j++) { double t = A[i*n + j]; A[i*n + j] = A[j*n + i]; A[j*n + i] = t; }
}

/* Lower Cholesky factor L of a symmetric A in place (row-major lower triangle, A = L L^T). Row-major
 * lower is column-major upper: dpotrf("U") writes the same layout. */
static int cholesky(int n, double *A)
{
    if (dpotrf_fn) {
        int info;
        dpotrf_fn("U", &n, A, &n, &info, 1);
        return info ? -1 : 0;
    }
    for (int j = 0; j < n; j++) {
        double s = A[j*n + j] - dot(j, A + j*n, A + j*n);
        if (!(s > 0)) return -1;
        double d = sqrt(s);
        A[j*n + j] = d;
        for (int i = j + 1; i < n; i++) A[i*n + j] = (A[i*n + j] - dot(j, A + i*n, A + j*n))/d;
    }
    return 0;
}

static void cholesky_solve(int n, const double *A, double *b)
{
    for (int i = 0; i < n; i++) b[i] = (b[i] - dot(i, A + i*n, b))/A[i*n + i];
    for (int i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (int k = i + 1; k < n; k++) s -= A[k*n + i]*b[k];
        b[i] = s/A[i*n + i];
    }
}

/* Constrained velocities U (compact, N*nseg) and multipliers: U = M (f + G^T lam), G U = 0. */
static int velocities(const fil_t *F, const double *q, const double *extra, double *U, double *lam)
{
    work_t w;
    double *base = wk_alloc(&w, F);
    if (!base) return -2;
    int n = F->n, nl = F->nlam, idx[8], idx2[8];
    double cf[8], cf2[8];
    tangents_positions(F, q, w.t, w.Y);
    if (F->mobility == MOB_RPY_WALL)
        for (int i = 0; i < F->N; i++) if (!(w.Y[3*i+2] > 0)) { free(base); return -3; }
    external_loads(F, q, w.t, w.Y, extra, w.F, w.T, w.fext);
    reduced_mobility(F, w.Y, F->mobility, &w);
    for (int k = 0; k < nl; k++) {           /* B = M G^T, stored column-major (nl x n); M = M^T */
        int m = gt_column(F, w.t, k, idx, cf);
        double *col = w.B + (size_t)k*n;
        memset(col, 0, n*sizeof(double));
        for (int e = 0; e < m; e++) {
            const double *row = w.M + (size_t)idx[e]*n;
            for (int i = 0; i < n; i++) col[i] += cf[e]*row[i];
        }
    }
    for (int k = 0; k < nl; k++) {           /* A = G M G^T */
        int m = gt_column(F, w.t, k, idx2, cf2);
        for (int l = 0; l < nl; l++) {
            double s = 0;
            for (int e = 0; e < m; e++) s += cf2[e]*w.B[(size_t)l*n + idx2[e]];
            w.A[k*nl + l] = s;
        }
    }
    matvec(n, w.M, w.fext, U);
    for (int k = 0; k < nl; k++) {
        int m = gt_column(F, w.t, k, idx, cf);
        double s = 0;
        for (int e = 0; e < m; e++) s += cf[e]*U[idx[e]];
        w.rhs[k] = -s;
    }
    if (cholesky(nl, w.A)) { free(base); return -1; }
    cholesky_solve(nl, w.A, w.rhs);
    for (int k = 0; k < nl; k++) {
        const double *col = w.B + (size_t)k*n;
        for (int i = 0; i < n; i++) U[i] += col[i]*w.rhs[k];
    }
    memcpy(lam, w.rhs, nl*sizeof(double));
    free(base);
    return 0;
}

/* ---------------------------------------------------------------- BDF step */

/* What one step's residual depends on besides its unknowns (a StepProblem of integrate/bdf.py): the
 * orientations q^n the increments are taken about, the history of the fixed-step BDF formula
 * y^{n+1} = sum_j a_j y^{n+1-j} + b dt f^{n+1} (Htr: sum_j a_j Y^{n+1-j}, N x 3; Hrot: the rotational
 * part in the chart about q^n, nu), b and dt. */
typedef struct {
    const fil_t *F;
    const double *qn, *Htr, *Hrot, *extra_force;   /* extra_force may be NULL */
    double dt, b;
} step_t;

/* New orientations from increments u (nu) about q^n. */
static void apply_increments(const step_t *S, const double *u, double *q)
{
    const fil_t *F = S->F;
    memcpy(q, S->qn, 4*sizeof(double));
    for (int i = 1; i < F->N; i++) {
        double w[3] = {0, 0, 0}, e[4];
        if (F->planar) w[1] = u[i-1];
        else { w[0] = u[3*(i-1)]; w[1] = u[3*(i-1)+1]; w[2] = u[3*(i-1)+2]; }
        qexp(w, e);
        qmul(e, S->qn + 4*i, q + 4*i);
    }
}

/* Residual from velocities U at the state given by u (q, Y already computed). */
static void residual_from_velocities(const step_t *S, const double *u, const double *Y,
                                     const double *U, double *R)
{
    const fil_t *F = S->F;
    int ns = F->nseg, nt = F->ntr, nr = F->nrot;
    double bdt = S->b*S->dt;
    for (int i = 0; i < F->N; i++)
        for (int k = 0; k < nt; k++) {
            int d = F->tdim[k];
            R[i*ns + k] = Y[3*i+d] - S->Htr[3*i+d] - bdt*U[i*ns + k];
        }
    for (int k = 0; k < nr; k++) R[nt + k] = bdt*U[nt + k];
    for (int i = 1; i < F->N; i++) {
        if (F->planar) {
            R[i*ns + 2] = u[i-1] - S->Hrot[i-1] - bdt*U[i*ns + 2];
        } else {
            const double *ui = u + 3*(i-1);
            double di[3];
            dexpinv(ui, U + i*ns + 3, di);
            for (int k = 0; k < 3; k++)
                R[i*ns + 3 + k] = ui[k] - S->Hrot[3*(i-1)+k] - bdt*di[k];
        }
    }
}

/* f += G^T lam at tangents t: gt_column's entries summed in closed form, the link multipliers as one
 * vector L per link (a pull -L on segment l, +L on l + 1, moments -h t x L on both). */
static void add_multiplier_loads(const fil_t *F, const double *lam, const double *t, double *f)
{
    int ns = F->nseg, nt = F->ntr, nr = F->nrot;
    double h = 0.5*F->dL;
    for (int k = 0; k < nt + nr; k++) f[k] += lam[k];
    for (int l = 0; l + 1 < F->N; l++) {
        const double *ll = lam + nt + nr + l*nt;
        double L[3] = {0, 0, 0}, tx[3];
        for (int c = 0; c < nt; c++) {
            L[F->tdim[c]] = ll[c];
            f[l*ns + c] -= ll[c];
            f[(l+1)*ns + c] += ll[c];
        }
        for (int s = 0; s < 2; s++) {
            cross(t + 3*(l + s), L, tx);
            for (int r = 0; r < nr; r++) f[(l + s)*ns + nt + r] -= h*tx[F->rdim[r]];
        }
    }
}

/* Total loads f + G^T lam at state q (t and Y given). */
static void total_loads(const step_t *S, const double *q, const double *lam, work_t *w)
{
    external_loads(S->F, q, w->t, w->Y, S->extra_force, w->F, w->T, w->fext);
    add_multiplier_loads(S->F, lam, w->t, w->fext);
}

/* Full residual at z = (lam, u); recomputes the mobility at the new positions. */
static void residual(const step_t *S, const double *z, double *q, double *R, work_t *w)
{
    const fil_t *F = S->F;
    const double *u = z + F->nlam;
    apply_increments(S, u, q);
    tangents_positions(F, q, w->t, w->Y);
    total_loads(S, q, z, w);
    reduced_mobility(F, w->Y, F->mobility, w);
    matvec(F->n, w->M, w->fext, w->U);
    residual_from_velocities(S, u, w->Y, w->U, R);
}

/* The filaments' orientations q (M N x 4) and tangents t after the increments in z, their centres Y in
 * their own frames and X in the lab. */
static void array_positions(int M, const step_t *S, const double *rot, const double *off, const double *z,
                            double *q, double *t, double *Y, double *X)
{
    const fil_t *F = S[0].F;
    int N = F->N, nl = F->nlam, nu = F->nu;
    for (int m = 0; m < M; m++) {
        const double *Rm = rot + 9*m, *u = z + (size_t)M*nl + (size_t)m*nu;
        apply_increments(&S[m], u, q + 4*N*m);
        tangents_positions(F, q + 4*N*m, t + 3*N*m, Y + 3*N*m);
        for (int i = 0; i < N; i++)
            for (int r = 0; r < 3; r++) {
                const double *y = Y + 3*(N*m + i);
                X[3*(N*m + i) + r] = off[3*m + r] + Rm[3*r]*y[0] + Rm[3*r+1]*y[1] + Rm[3*r+2]*y[2];
            }
    }
}

/* The contact (lab) on the segments of filaments m0 .. m0 + count - 1 of an array of Mall, from the lab
 * centres X of all (Mall N x 3) at bases off (Mall x 3): the barrier between segments of two filaments
 * closer than 2.2 a, each segment's terms summed over the other filaments in their order (the same sums
 * for any split of the filaments). */
static void array_contact(const fil_t *F, int Mall, const double *off, const double *X, int m0, int count,
                          double *extra)
{
    int N = F->N;
    double scale = F->barrier*F->KB/(F->a*F->a), cut = 2.2*F->a;
    double reach = 2*N*F->dL + cut;          /* filaments whose bases are farther apart cannot touch */
    memset(extra, 0, 3*(size_t)count*N*sizeof(double));
    for (int ma = m0; ma < m0 + count; ma++)
        for (int mb = 0; mb < Mall; mb++) {
            double e[2] = {off[3*ma] - off[3*mb], off[3*ma+1] - off[3*mb+1]};
            if (mb == ma || e[0]*e[0] + e[1]*e[1] > reach*reach) continue;
            for (int a = ma*N; a < (ma + 1)*N; a++) {
                double *ea = extra + 3*(a - m0*N);
                for (int b = mb*N; b < (mb + 1)*N; b++) {
                    int lo = ma < mb ? a : b, hi = ma < mb ? b : a;
                    double d[3] = {X[3*lo]-X[3*hi], X[3*lo+1]-X[3*hi+1], X[3*lo+2]-X[3*hi+2]};
                    double d2 = d[0]*d[0] + d[1]*d[1] + d[2]*d[2];
                    if (d2 >= cut*cut) continue;
                    double dist = sqrt(d2), mag = barrier_mag(dist, cut, scale);
                    if (ma < mb) for (int k = 0; k < 3; k++) ea[k] += mag*d[k]/dist;
                    else for (int k = 0; k < 3; k++) ea[k] -= mag*d[k]/dist;
                }
            }
        }
}

/* The loads g in the lab (M N x 6: everything but the mobility) of M filaments at q, t, Y (array_positions)
 * with the contact `extra` (lab, M N x 3; overwritten) and the multipliers in z. */
static void array_own_loads(int M, const step_t *S, const double *rot, const double *z, const double *q,
                            const double *t, const double *Y, double *extra, double *g)
{
    const fil_t *F = S[0].F;
    int N = F->N, n = F->n, nl = F->nlam;
    double fm[n], Fo[3*N], To[3*N];
    for (int m = 0; m < M; m++) {
        const double *Rm = rot + 9*m;
        double *e = extra + 3*N*m;
        for (int i = 0; i < N; i++) {                     /* the contact, lab -> own frame, and the step's */
            double v[3] = {e[3*i], e[3*i+1], e[3*i+2]};
            for (int c = 0; c < 3; c++)
                e[3*i+c] = Rm[c]*v[0] + Rm[3+c]*v[1] + Rm[6+c]*v[2]
                           + (S[m].extra_force ? S[m].extra_force[3*i+c] : 0.0);
        }
        external_loads(F, q + 4*N*m, t + 3*N*m, Y + 3*N*m, e, Fo, To, fm);
        add_multiplier_loads(F, z + (size_t)m*nl, t + 3*N*m, fm);
        for (int i = 0; i < 2*N; i++)                     /* own frame -> lab, each 3-vector */
            for (int r = 0; r < 3; r++)
                g[6*N*m + 3*i + r] = Rm[3*r]*fm[3*i] + Rm[3*r+1]*fm[3*i+1] + Rm[3*r+2]*fm[3*i+2];
    }
}

/* An array's step (model/array.py): M filaments of one model, filament m's step S[m] in its own frame,
 * turned by rot + 9m (row-major) and standing at off + 3m in the lab; z = (every filament's multipliers,
 * then every filament's increments). array_loads gives, at z, each filament's centres Y in its own
 * frame (M N x 3), all centres X in the lab and their loads g in the lab (M N x 6: everything but the
 * mobility; segments of two filaments closer than 2.2 a repel as within one); array_finish the residual
 * R (filament after filament, F->n each) from the lab velocities U = M g of the coupled mobility. The
 * 3D model only (an array's filaments leave any common plane). array_part_loads is array_loads for the
 * filaments m0 .. m0 + M - 1 of an array of Mall (a rank's share), given the lab centres X of all. */
static int array_loads(int M, const step_t *S, const double *rot, const double *off, const double *z, double *Y,
                       double *X, double *g)
{
    int N = S[0].F->N, NB = M*N;
    double *base = malloc((size_t)NB*(4 + 3 + 3)*sizeof(double));
    if (!base) return -2;
    double *q = base, *t = q + 4*NB, *extra = t + 3*NB;
    array_positions(M, S, rot, off, z, q, t, Y, X);
    array_contact(S[0].F, M, off, X, 0, M, extra);
    array_own_loads(M, S, rot, z, q, t, Y, extra, g);
    free(base);
    return 0;
}

static int array_part_loads(int M, const step_t *S, const double *rot, const double *off_all, int Mall, int m0,
                            const double *X_all, const double *z, double *Y, double *g)
{
    int N = S[0].F->N, NB = M*N;
    double *base = malloc((size_t)NB*(4 + 3 + 3 + 3)*sizeof(double));
    if (!base) return -2;
    double *q = base, *t = q + 4*NB, *extra = t + 3*NB, *X = extra + 3*NB;
    array_positions(M, S, rot, off_all + 3*m0, z, q, t, Y, X);
    array_contact(S[0].F, Mall, off_all, X_all, m0, M, extra);
    array_own_loads(M, S, rot, z, q, t, Y, extra, g);
    free(base);
    return 0;
}

static int array_finish(int M, const step_t *S, const double *rot, const double *z, const double *Y,
                        const double *U, double *R)
{
    const fil_t *F = S[0].F;
    int N = F->N, n = F->n, nl = F->nlam, nu = F->nu;
    double *Um = malloc(6*(size_t)N*sizeof(double));      /* one filament's velocities in its own frame */
    if (!Um) return -2;
    for (int m = 0; m < M; m++) {
        const double *Rm = rot + 9*m, *u = z + (size_t)M*nl + (size_t)m*nu;
        for (int i = 0; i < 2*N; i++)
            for (int c = 0; c < 3; c++) {
                const double *v = U + 6*N*m + 3*i;
                Um[3*i + c] = Rm[c]*v[0] + Rm[3+c]*v[1] + Rm[6+c]*v[2];
            }
        residual_from_velocities(&S[m], u, Y + 3*N*m, Um, R + (size_t)m*n);
    }
    free(Um);
    return 0;
}

static int array_residual(int M, const step_t *S, const double *rot, const double *off, const double *z,
                          const unsigned char *coupled, double *R)
{
    const fil_t *F = S[0].F;
    size_t NB = (size_t)M*F->N;
    double *base = malloc(NB*(3 + 3 + 6 + 6)*sizeof(double));
    if (!base) return -2;
    double *Y = base, *X = Y + 3*NB, *g = X + 3*NB, *U = g + 6*NB;
    int err = array_loads(M, S, rot, off, z, Y, X, g);
    if (!err) {
        coupling_t c = {F->N, M, coupled};
        mobility_product((int)NB, X, g, F->a, F->eta, F->mobility, &c, U);
        err = array_finish(M, S, rot, z, Y, U, R);
    }
    free(base);
    return err;
}

/* Partial-pivoting LU of a row-major A in place: unit lower L below the diagonal, U on and above, row
 * k swapped with row piv[k] >= k at step k (0-based). dgetrf, which works column-major, gets the
 * transpose's memory and hands back the same layout once transposed again (its pivots 1-based). */
static int lu_factor(int n, double *A, int *piv)
{
    if (dgetrf_fn) {
        int info;
        transpose(n, A);
        dgetrf_fn(&n, &n, A, &n, piv, &info);
        transpose(n, A);
        for (int k = 0; k < n; k++) piv[k] -= 1;
        return info ? -1 : 0;
    }
    for (int k = 0; k < n; k++) {
        int p = k;
        double mx = fabs(A[k*n + k]);
        for (int i = k + 1; i < n; i++) if (fabs(A[i*n + k]) > mx) { mx = fabs(A[i*n + k]); p = i; }
        piv[k] = p;
        if (mx == 0) return -1;
        if (p != k) for (int j = 0; j < n; j++) { double tmp = A[k*n + j]; A[k*n + j] = A[p*n + j]; A[p*n + j] = tmp; }
        double inv = 1/A[k*n + k];
        for (int i = k + 1; i < n; i++) {
            double l = A[i*n + k] *= inv;
            if (l == 0) continue;
            double *ri = A + i*n, *rk = A + k*n;
            for (int j = k + 1; j < n; j++) ri[j] -= l*rk[j];
        }
    }
    return 0;
}

static void lu_solve(int n, const double *A, const int *piv, double *b)
{
    for (int k = 0; k < n; k++) { double t = b[k]; b[k] = b[piv[k]]; b[piv[k]] = t; }
    for (int i = 0; i < n; i++) b[i] -= dot(i, A + (size_t)i*n, b);
    for (int i = n - 1; i >= 0; i--) b[i] = (b[i] - dot(n - i - 1, A + (size_t)i*n + i + 1, b + i + 1))/A[i*n + i];
}

/* Approximate Jacobian at z0: forward differences of the residual with the mobility frozen at the
 * positions of z0 (not bdf_ref's, see the top of this file). A perturbation changes the loads of a
 * few segments only, so each column costs O(N) plus one sparse mobility product. J is returned
 * LU-factored. */
static int approximate_jacobian(const step_t *S, const double *z0, double *J, int *piv)
{
    const fil_t *F = S->F;
    int n = F->n, nl = F->nlam;
    work_t w;
    double *base = wk_alloc(&w, F);
    double *scratch = malloc(sizeof(double)*(5*n + 8*F->N));
    double *U0 = malloc(n*sizeof(double));
    if (!base || !scratch || !U0) { free(base); free(scratch); free(U0); return -2; }
    double *z = scratch, *f0 = z + n, *U = f0 + n, *R = U + n, *e0 = R + n, *q = e0 + n, *Yc = q + 4*F->N;
    memcpy(z, z0, n*sizeof(double));
    apply_increments(S, z + nl, q);
    tangents_positions(F, q, w.t, w.Y);
    memcpy(Yc, w.Y, 3*F->N*sizeof(double));
    reduced_mobility(F, w.Y, F->mobility, &w);
    external_loads(F, q, w.t, w.Y, S->extra_force, w.F, w.T, e0);
    memcpy(f0, e0, n*sizeof(double));
    add_multiplier_loads(F, z, w.t, f0);
    matvec(n, w.M, f0, U0);
    for (int j = 0; j < n; j++) {
        double h = 1e-7*(1 + fabs(z0[j]));
        z[j] = z0[j] + h;
        if (j < nl) {                        /* a multiplier: the state, and so its own loads, stay */
            memcpy(w.fext, e0, n*sizeof(double));
            add_multiplier_loads(F, z, w.t, w.fext);
        } else {                             /* an increment: the multiplier columns are done */
            apply_increments(S, z + nl, q);
            tangents_positions(F, q, w.t, w.Y);
            memcpy(Yc, w.Y, 3*F->N*sizeof(double));
            total_loads(S, q, z, &w);
        }
        memcpy(U, U0, n*sizeof(double));
        for (int c = 0; c < n; c++) {        /* U0 + M df, df sparse; M = M^T */
            double df = w.fext[c] - f0[c];
            if (df == 0) continue;
            const double *row = w.M + (size_t)c*n;
            for (int i = 0; i < n; i++) U[i] += row[i]*df;
        }
        residual_from_velocities(S, z + nl, Yc, U, R);
        for (int i = 0; i < n; i++) J[(size_t)i*n + j] = R[i];
        z[j] = z0[j];
    }
    /* subtract the unperturbed residual column by column */
    apply_increments(S, z + nl, q);
    tangents_positions(F, q, w.t, w.Y);
    residual_from_velocities(S, z + nl, w.Y, U0, R);
    for (int j = 0; j < n; j++) {
        double h = 1e-7*(1 + fabs(z0[j]));
        for (int i = 0; i < n; i++) J[(size_t)i*n + j] = (J[(size_t)i*n + j] - R[i])/h;
    }
    int err = lu_factor(n, J, piv);
    free(U0); free(base); free(scratch);
    return err ? -1 : 0;
}

/* Good Broyden, full steps, Kelley's recursion (bdf_ref.broyden). z in: guess, out: solution. */
static int broyden(const step_t *S, double *z, const double *J, const int *piv, double tol, int maxit,
                   int *iters, double *rnorm)
{
    const fil_t *F = S->F;
    int n = F->n;
    work_t w;
    double *base = wk_alloc(&w, F);
    double *steps = malloc(sizeof(double)*((size_t)(maxit + 1)*n + n + 4*F->N));
    double *ss = malloc(sizeof(double)*(maxit + 1));
    if (!base || !steps || !ss) { free(base); free(steps); free(ss); return -2; }
    double *v = steps + (size_t)(maxit + 1)*n, *q = v + n;
    int status = 1;
    double rn = INFINITY;
    residual(S, z, q, v, &w);
    lu_solve(n, J, piv, v);
    for (int i = 0; i < n; i++) steps[i] = -v[i];
    for (int it = 1; it <= maxit; it++) {
        double *s = steps + (size_t)(it - 1)*n;
        double s2 = 0;
        for (int i = 0; i < n; i++) { z[i] += s[i]; s2 += s[i]*s[i]; }
        ss[it - 1] = s2;
        residual(S, z, q, v, &w);
        rn = 0;
        for (int i = 0; i < n; i++) if (fabs(v[i]) > rn) rn = fabs(v[i]);
        if (!isfinite(rn)) { *iters = it; status = 2; break; }
        if (rn <= tol) { *iters = it; status = 0; break; }
        lu_solve(n, J, piv, v);
        for (int i = 0; i < n; i++) v[i] = -v[i];
        for (int k = 0; k + 1 < it; k++) {
            double *sk = steps + (size_t)k*n, *sk1 = sk + n, d = 0;
            for (int i = 0; i < n; i++) d += sk[i]*v[i];
            d /= ss[k];
            for (int i = 0; i < n; i++) v[i] += sk1[i]*d;
        }
        double d = 0;
        for (int i = 0; i < n; i++) d += s[i]*v[i];
        double fac = 1/(1 - d/s2);
        double *sn = s + n;
        for (int i = 0; i < n; i++) sn[i] = v[i]*fac;
        *iters = it;
    }
    *rnorm = rn;
    free(base); free(steps); free(ss);
    return status;
}

/* Orientations and centres at the unknowns z. */
static int step_state(const step_t *S, const double *z, double *q, double *Y)
{
    double *t = malloc(3*S->F->N*sizeof(double));
    if (!t) return -2;
    apply_increments(S, z + S->F->nlam, q);
    tangents_positions(S->F, q, t, Y);
    free(t);
    return 0;
}

/* ---------------------------------------------------------------- the step's linearisation */

/* dexp_u(v) = v + (1 - cos th)/th^2 u x v + (th - sin th)/th^3 u x (u x v), th = |u|: the lab rotation
 * of qexp(u + eps v) (x) qexp(u)^-1 per unit eps (the inverse of dexpinv). */
static void dexp(const double *u, const double *v, double *out)
{
    double th = sqrt(u[0]*u[0] + u[1]*u[1] + u[2]*u[2]), a, b;
    if (th < 1e-3) { a = 0.5 - th*th/24.0; b = 1.0/6.0 - th*th/120.0; }
    else { a = (1 - cos(th))/(th*th); b = (th - sin(th))/(th*th*th); }
    double uv[3], uuv[3];
    cross(u, v, uv); cross(u, uv, uuv);
    for (int k = 0; k < 3; k++) out[k] = v[k] + a*uv[k] + b*uuv[k];
}

/* The derivative of dexpinv(u, v) in u along du (v fixed), differentiating the same closed form and
 * series that dexpinv evaluates: -1/2 du x v + c (du x (u x v) + u x (du x v)) + (c'/th)(u . du) u x (u x v). */
static void dexpinv_du(const double *u, const double *v, const double *du, double *out)
{
    double th = sqrt(u[0]*u[0] + u[1]*u[1] + u[2]*u[2]), c, dc;   /* dc = c'(th)/th */
    if (th < 1e-3) { c = 1.0/12.0 + th*th/720.0; dc = 1.0/360.0; }
    else {
        double h = 0.5*th, cot = 1/tan(h), g = 1 - h*cot, dg = -0.5*cot + 0.5*h/(sin(h)*sin(h));
        c = g/(th*th);
        dc = (dg/(th*th) - 2*g/(th*th*th))/th;
    }
    double uv[3], uuv[3], duv[3], a[3], b[3], dv[3];
    cross(u, v, uv); cross(u, uv, uuv); cross(du, v, duv);
    cross(du, uv, a); cross(u, duv, b);
    double ud = u[0]*du[0] + u[1]*du[1] + u[2]*du[2];
    for (int k = 0; k < 3; k++) dv[k] = -0.5*duv[k] + c*(a[k] + b[k]) + dc*ud*uuv[k];
    memcpy(out, dv, sizeof dv);
}

/* The robot arm's tangent: dY (N x 3) of the centres of q for lab rotations dw (N x 3), dw_0 = 0. */
static void arm_tangent(const fil_t *F, const double *q, const double *dw, double *dY)
{
    double prev[3] = {0, 0, 0}, R[9], t[3], dt[3];
    for (int i = 0; i < F->N; i++) {
        rotmat(q + 4*i, R);
        t[0] = R[0]; t[1] = R[3]; t[2] = R[6];
        cross(dw + 3*i, t, dt);
        for (int k = 0; k < 3; k++) dY[3*i + k] = i == 0 ? 0 : dY[3*(i-1) + k] + 0.5*F->dL*(prev[k] + dt[k]);
        memcpy(prev, dt, sizeof prev);
    }
}

/* V_i += M_ij f_j and V_j += M_ji f_i (6-vectors [U, W] and [F, T]) for the pair i < j at xi, xj, with the
 * blocks and their roles exactly as grand_mobility assembles them. */
static void add_pair_product(const fil_t *F, const double *xi, const double *xj, const double *fi,
                             const double *fj, double *Vi, double *Vj)
{
    double uf[9], wt[9], wf[9], wfji[9];
    pair_blocks(xi, xj, F->a, F->eta, F->mobility, uf, wt, wf, wfji);
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) {
            Vi[r] += uf[3*r+c]*fj[c] + wfji[3*c+r]*fj[3+c];       /* U_i <- F_j, T_j */
            Vi[3+r] += wf[3*r+c]*fj[c] + wt[3*r+c]*fj[3+c];       /* W_i <- F_j, T_j */
            Vj[r] += uf[3*c+r]*fi[c] + wf[3*c+r]*fi[3+c];         /* U_j <- F_i, T_i */
            Vj[3+r] += wfji[3*r+c]*fi[c] + wt[3*c+r]*fi[3+c];     /* W_j <- F_i, T_i */
        }
}

/* K (n x N ntr, row-major) = d(M(Y) f)/dY at fixed loads f (compact): one column per centre coordinate
 * (segment k, translational component c), by central differences, step 1e-5 a, of the
 * blocks that involve centre k alone (smooth functions of the pair's centres; the rest of M does not
 * move with Y_k). f6 and V: 6N doubles of scratch. */
static void mobility_derivative(const fil_t *F, const double *Y, const double *f, double *K, double *f6,
                                double *V)
{
    int N = F->N, n = F->n, ns = F->nseg, nt = F->ntr, ncol = N*nt;
    double e = 1e-5*F->a, uf[9], wt[9], wf[9], xk[3];
    memset(K, 0, (size_t)n*ncol*sizeof(double));
    if (F->mobility == MOB_LOCAL) return;
    memset(f6, 0, 6*N*sizeof(double));
    for (int i = 0; i < N; i++) for (int k = 0; k < ns; k++) f6[6*i + F->comp[k]] = f[i*ns + k];
    for (int k = 0; k < N; k++)
        for (int c = 0; c < nt; c++) {
            int col = k*nt + c;
            for (int s = 0; s < 2; s++) {
                memcpy(xk, Y + 3*k, sizeof xk);
                xk[F->tdim[c]] += s ? -e : e;
                memset(V, 0, 6*N*sizeof(double));
                double *Vk = V + 6*k, *fk = f6 + 6*k;
                self_blocks(xk[2], F->a, F->eta, F->mobility, uf, wt, wf);
                for (int r = 0; r < 3; r++)
                    for (int cc = 0; cc < 3; cc++) {
                        Vk[r] += uf[3*r+cc]*fk[cc] + wf[3*cc+r]*fk[3+cc];
                        Vk[3+r] += wf[3*r+cc]*fk[cc] + wt[3*r+cc]*fk[3+cc];
                    }
                for (int j = 0; j < N; j++) {
                    if (j < k) add_pair_product(F, Y + 3*j, xk, f6 + 6*j, fk, V + 6*j, Vk);
                    else if (j > k) add_pair_product(F, xk, Y + 3*j, fk, f6 + 6*j, Vk, V + 6*j);
                }
                double wgt = (s ? -1 : 1)/(2*e);
                for (int i = 0; i < N; i++)
                    for (int m = 0; m < ns; m++) K[(size_t)(i*ns + m)*ncol + col] += wgt*V[6*i + F->comp[m]];
            }
        }
}

/* Column `col` (stride ld) of the residual's derivative from the derivative dU of the velocities and
 * dY (N x 3, or NULL) of the centres, the unknowns z held: R is Y - ... - b dt U in the translational
 * rows, b dt U in the base's rotational rows, u - ... - b dt dexpinv(u, Omega) in the others. */
static void residual_column(const fil_t *F, double bdt, const double *u, const double *dU, const double *dY,
                            double *J, int ld, int col)
{
    int ns = F->nseg, nt = F->ntr, nr = F->nrot;
    for (int i = 0; i < F->N; i++)
        for (int k = 0; k < nt; k++)
            J[(size_t)(i*ns + k)*ld + col] = (dY ? dY[3*i + F->tdim[k]] : 0) - bdt*dU[i*ns + k];
    for (int k = 0; k < nr; k++) J[(size_t)(nt + k)*ld + col] = bdt*dU[nt + k];
    for (int i = 1; i < F->N; i++) {
        if (F->planar) { J[(size_t)(i*ns + 2)*ld + col] = -bdt*dU[i*ns + 2]; continue; }
        double d[3];
        dexpinv(u + 3*(i-1), dU + i*ns + 3, d);
        for (int k = 0; k < 3; k++) J[(size_t)(i*ns + 3 + k)*ld + col] = -bdt*d[k];
    }
}

/* The step's linearisation at its solution z: R_z (n x n) LU-factored into Jz and piv, and Jq (n x (nu + 1),
 * row-major): the residual's derivative along lab rotations of the new orientations (column (i - 1) nrot + r
 * turns segment i about axis rdim[r]), the explicit dependence on u held, and in its last column along
 * dt. What depends on the state is differentiated in pieces: the loads by central differences (step
 * 1e-5 rad) under the mobility at the solution, the mobility's own change by mobility_derivative, the
 * robot arm, dexp and dexpinv exactly; nothing iterative is differenced. Measured against fourth-order
 * differences of the whole residual: 1e-11 of R_z's largest entry (tests/test_tangent.py); fourth-order
 * differences of the pieces cost 1.4 times as much for no measurable gain. Returns 0, -1 if R_z is
 * singular, -2 out of memory. */
static int step_linearise(const step_t *S, const double *z, double *Jz, int *piv, double *Jq)
{
    const fil_t *F = S->F;
    int N = F->N, n = F->n, nl = F->nlam, nu = F->nu, ns = F->nseg, nt = F->ntr, nr = F->nrot;
    int ncol = N*nt, ldq = nu + 1, idx[8];
    double cf[8], e = 1e-5, bdt = S->b*S->dt;
    const double *u = z + nl;
    work_t w;
    double *base = wk_alloc(&w, F);
    size_t need = 8*(size_t)N + 6*(size_t)N + 3*(size_t)N + 5*(size_t)n + 2*(size_t)n*ncol + 12*(size_t)N;
    double *mem = malloc(need*sizeof(double));
    if (!base || !mem) { free(base); free(mem); return -2; }
    double *q = mem, *q2 = q + 4*N, *t0 = q2 + 4*N, *Y0 = t0 + 3*N, *dY = Y0 + 3*N, *f0 = dY + 3*N,
           *df = f0 + n, *U0 = df + n, *dU = U0 + n, *col = dU + n, *K = col + n, *Ks = K + (size_t)n*ncol,
           *f6 = Ks + (size_t)n*ncol, *V = f6 + 6*N;
    apply_increments(S, u, q);
    tangents_positions(F, q, w.t, w.Y);
    memcpy(t0, w.t, 3*N*sizeof(double)); memcpy(Y0, w.Y, 3*N*sizeof(double));
    total_loads(S, q, z, &w);
    memcpy(f0, w.fext, n*sizeof(double));
    reduced_mobility(F, Y0, F->mobility, &w);
    matvec(n, w.M, f0, U0);
    mobility_derivative(F, Y0, f0, K, f6, V);
    for (int r = 0; r < n; r++) {                 /* Ks[:, k] = sum of K[:, j] over segments j > k */
        double *kr = K + (size_t)r*ncol, *sr = Ks + (size_t)r*ncol;
        for (int c = 0; c < nt; c++) sr[(N-1)*nt + c] = 0;
        for (int k = N - 2; k >= 0; k--)
            for (int c = 0; c < nt; c++) sr[k*nt + c] = sr[(k+1)*nt + c] + kr[(k+1)*nt + c];
    }
    for (int i = 1; i < N; i++)
        for (int r = 0; r < nr; r++) {
            int ax = F->rdim[r];
            memset(df, 0, n*sizeof(double));
            for (int s = 0; s < 2; s++) {
                double a[3] = {0, 0, 0}, ex[4];
                a[ax] = s ? -e : e;
                qexp(a, ex);
                memcpy(q2, q, 4*N*sizeof(double));
                qmul(ex, q + 4*i, q2 + 4*i);
                tangents_positions(F, q2, w.t, w.Y);
                total_loads(S, q2, z, &w);
                for (int c = 0; c < n; c++) df[c] += (s ? -1 : 1)*w.fext[c];
            }
            memset(dU, 0, n*sizeof(double));
            for (int c = 0; c < n; c++) {            /* M df, df sparse; M = M^T */
                double d = df[c]/(2*e);
                if (d == 0) continue;
                const double *row = w.M + (size_t)c*n;
                for (int m = 0; m < n; m++) dU[m] += row[m]*d;
            }
            double axis[3] = {0, 0, 0}, dti[3];
            axis[ax] = 1;
            cross(axis, t0 + 3*i, dti);              /* the arm: dY_j = dL/2 dt_i at j = i, dL dt_i beyond */
            memset(dY, 0, 3*N*sizeof(double));
            for (int j = i; j < N; j++)
                for (int k = 0; k < 3; k++) dY[3*j + k] = (j == i ? 0.5 : 1.0)*F->dL*dti[k];
            for (int m = 0; m < n; m++) {
                const double *km = K + (size_t)m*ncol + i*nt, *sm = Ks + (size_t)m*ncol + i*nt;
                double s = 0;
                for (int c = 0; c < nt; c++) s += F->dL*dti[F->tdim[c]]*(0.5*km[c] + sm[c]);
                dU[m] += s;
            }
            residual_column(F, bdt, u, dU, dY, Jq, ldq, (i-1)*nr + r);
        }
    for (int m = 0; m < n; m++) dU[m] = U0[m]/S->dt;     /* along dt: R is linear in it */
    residual_column(F, bdt, u, dU, NULL, Jq, ldq, nu);
    for (int k = 0; k < nl; k++) {                       /* R_z along the multipliers: M G^T e_k */
        int m = gt_column(F, t0, k, idx, cf);
        memset(dU, 0, n*sizeof(double));
        for (int l = 0; l < m; l++) {
            const double *row = w.M + (size_t)idx[l]*n;
            for (int c = 0; c < n; c++) dU[c] += cf[l]*row[c];
        }
        residual_column(F, bdt, u, dU, NULL, Jz, n, k);
    }
    for (int i = 1; i < N; i++)                          /* along the increments: the rotation dexp_u du */
        for (int c = 0; c < nr; c++) {
            int cz = nl + (i-1)*nr + c;
            if (F->planar) {
                for (int m = 0; m < n; m++) Jz[(size_t)m*n + cz] = Jq[(size_t)m*ldq + (i-1)];
                Jz[(size_t)(i*ns + 2)*n + cz] += 1;
                continue;
            }
            double unit[3] = {0, 0, 0}, a[3], d[3];
            unit[c] = 1;
            dexp(u + 3*(i-1), unit, a);
            for (int m = 0; m < n; m++) {
                const double *jr = Jq + (size_t)m*ldq + 3*(i-1);
                Jz[(size_t)m*n + cz] = jr[0]*a[0] + jr[1]*a[1] + jr[2]*a[2];
            }
            dexpinv_du(u + 3*(i-1), U0 + i*ns + 3, unit, d);
            for (int k = 0; k < 3; k++) Jz[(size_t)(i*ns + 3 + k)*n + cz] += (k == c) - bdt*d[k];
        }
    int err = lu_factor(n, Jz, piv);
    free(base); free(mem);
    return err ? -1 : 0;
}

enum { BDF_MAX = 6 };   /* the highest order of a linearised step's BDF formula */

/* A linearised step, as flow_tangent reads it: the inputs' orientations q^n, the solution z, the BDF
 * formula's order k and coefficients a_0..a_{k-1} (a_j multiplies the set j steps back, 0 being q^n), the
 * chart offsets W_j = q^{n-j} (-) q^n (j = 1..k-1, nu each, row j - 1) its rotational history was made of,
 * and step_linearise's factors. */
typedef struct { const double *qn, *z, *a, *W, *Jz, *Jq; const int *piv; int order; } linear_step_t;

/* One tangent step: the lab rotations dw_out (N x 3) of q^{n+1} from those of the sets the step's history
 * holds, dw[j] and their centres' dY[j] (j steps back), and a change ddt of the step:
 * dz = -R_z^-1 (R_q dtheta + R_dt ddt - dHtr - dHrot), dtheta_i = R(qexp(u_i)) dw[0]_i the lab rotation of
 * q^{n+1}_i that turning q^n_i causes, dHtr = sum_j a_j dY[j], and dHrot = sum_j a_j dW_j with
 * dW_j = dexpinv_{W_j}(dw[j] - R(W_j) dw[0]) (qexp(W_j + dW_j) = qexp(dw[j]) qexp(W_j) qexp(-dw[0])).
 * The new orientations turn by dexp_u(du) + dtheta. */
static void tangent_step(const fil_t *F, const linear_step_t *L, double *const *dw, double *const *dY,
                         double ddt, double *dw_out, double *scratch)
{
    int N = F->N, n = F->n, nl = F->nlam, nu = F->nu, ns = F->nseg, nt = F->ntr, nr = F->nrot, ldq = nu + 1;
    double *dth = scratch, *rhs = dth + nu;
    const double *u = L->z + nl;
    for (int i = 1; i < N; i++) {
        double ex[4], R[9];
        const double *wi = dw[0] + 3*i;
        if (F->planar) { dth[i-1] = wi[1]; continue; }
        qexp(u + 3*(i-1), ex); rotmat(ex, R);
        for (int k = 0; k < 3; k++) dth[3*(i-1) + k] = R[3*k]*wi[0] + R[3*k+1]*wi[1] + R[3*k+2]*wi[2];
    }
    for (int m = 0; m < n; m++) {
        const double *jr = L->Jq + (size_t)m*ldq;
        rhs[m] = -(jr[nu]*ddt + dot(nu, jr, dth));
    }
    for (int j = 0; j < L->order; j++)
        for (int i = 0; i < N; i++)
            for (int k = 0; k < nt; k++) rhs[i*ns + k] += L->a[j]*dY[j][3*i + F->tdim[k]];
    for (int j = 1; j < L->order; j++) {
        const double *W = L->W + (size_t)(j-1)*nu;
        for (int i = 1; i < N; i++) {
            const double *w0 = dw[0] + 3*i, *wj = dw[j] + 3*i;
            if (F->planar) { rhs[i*ns + 2] += L->a[j]*(wj[1] - w0[1]); continue; }
            double ex[4], R[9], v[3], d[3];
            qexp(W + 3*(i-1), ex); rotmat(ex, R);
            for (int k = 0; k < 3; k++) v[k] = wj[k] - (R[3*k]*w0[0] + R[3*k+1]*w0[1] + R[3*k+2]*w0[2]);
            dexpinv(W + 3*(i-1), v, d);
            for (int k = 0; k < nr; k++) rhs[i*ns + 3 + k] += L->a[j]*d[k];
        }
    }
    lu_solve(n, L->Jz, L->piv, rhs);
    const double *du = rhs + nl;
    memset(dw_out, 0, 3*sizeof(double));
    for (int i = 1; i < N; i++) {
        if (F->planar) { dw_out[3*i] = dw_out[3*i + 2] = 0; dw_out[3*i + 1] = du[i-1] + dth[i-1]; continue; }
        double a[3];
        dexp(u + 3*(i-1), du + 3*(i-1), a);
        for (int k = 0; k < 3; k++) dw_out[3*i + k] = a[k] + dth[3*(i-1) + k];
    }
}

/* The tangent of a recorded flow of `steps` linearised steps: lab rotations dw_out (N x 3) of its end along
 * lab rotations dw0 (sets x N x 3, the most recent first) of the sets the first step's history holds
 * (sets = its order; rows 0, the clamped base, ignored) and a change ddt of every step. Returns 0, 1 if
 * the tangent is not finite, -2 out of memory. */
static int flow_tangent(const fil_t *F, int steps, const linear_step_t *L, int sets, const double *dw0,
                        double ddt, double *dw_out)
{
    int N = F->N, nu = F->nu, n = F->n;
    double *mem = malloc((6*(size_t)BDF_MAX*N + 6*(size_t)N + nu + n + 4*(size_t)N)*sizeof(double));
    if (!mem) return -2;
    double *dw[BDF_MAX + 1], *dY[BDF_MAX + 1], *q = mem + 6*(size_t)(BDF_MAX + 1)*N, *scratch = q + 4*N;
    for (int j = 0; j <= BDF_MAX; j++) { dw[j] = mem + 6*(size_t)j*N; dY[j] = dw[j] + 3*N; }
    for (int j = 0; j < sets; j++) {            /* the start's sets, their orientations from the chart */
        step_t S = {F, L[0].qn};
        memcpy(dw[j], dw0 + 3*(size_t)j*N, 3*N*sizeof(double));
        memset(dw[j], 0, 3*sizeof(double));
        if (j == 0) memcpy(q, L[0].qn, 4*N*sizeof(double));
        else apply_increments(&S, L[0].W + (size_t)(j-1)*nu, q);
        arm_tangent(F, q, dw[j], dY[j]);
    }
    for (int s = 0; s < steps; s++) {
        step_t S = {F, L[s].qn};
        double *nw = dw[BDF_MAX], *nY = dY[BDF_MAX];
        tangent_step(F, L + s, dw, dY, ddt, nw, scratch);
        apply_increments(&S, L[s].z + F->nlam, q);
        arm_tangent(F, q, nw, nY);
        for (int j = BDF_MAX; j > 0; j--) { dw[j] = dw[j-1]; dY[j] = dY[j-1]; }
        dw[0] = nw; dY[0] = nY;
    }
    int status = 0;
    for (int k = 0; k < 3*N; k++) if (!isfinite(dw[0][k])) status = 1;
    memcpy(dw_out, dw[0], 3*N*sizeof(double));
    free(mem);
    return status;
}

/* ---------------------------------------------------------------- Python bindings */

/* A C-contiguous buffer of n items of `size` bytes each; errors name the argument. */
static int get_items(PyObject *o, Py_buffer *b, Py_ssize_t n, size_t size, int writable, const char *what,
                     const char *items)
{
    b->obj = NULL;
    if (PyObject_GetBuffer(o, b, writable ? PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS : PyBUF_C_CONTIGUOUS) < 0) {
        PyErr_Format(PyExc_TypeError, "%s: expected a C-contiguous%s array of %zd %s", what,
                     writable ? ", writable" : "", n, items);
        return -1;
    }
    if (b->len != n*(Py_ssize_t)size) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd %s, got %zd bytes", what, n, items, b->len);
        PyBuffer_Release(b);
        b->obj = NULL;
        return -1;
    }
    return 0;
}

static int get_buf(PyObject *o, Py_buffer *b, Py_ssize_t n, int writable, const char *what)
{
    return get_items(o, b, n, sizeof(double), writable, what, "float64 values");
}

/* As get_buf, read-only, with None for "absent" (a NULL buffer). */
static int get_optional_buf(PyObject *o, Py_buffer *b, Py_ssize_t n, const char *what)
{
    if (o == Py_None) { b->buf = NULL; b->obj = NULL; return 0; }
    return get_buf(o, b, n, 0, what);
}

static int get_pivots(PyObject *o, Py_buffer *b, Py_ssize_t n, int writable)
{
    return get_items(o, b, n, sizeof(int), writable, "piv", "C ints");
}

static void rel(Py_buffer *b) { if (b->obj) PyBuffer_Release(b); }

/* Row k swaps with row piv[k] >= k of an n x n factorisation: lu_solve indexes with these. */
static int valid_pivots(const int *piv, int n)
{
    for (int k = 0; k < n; k++) if (piv[k] < k || piv[k] >= n) return 0;
    return 1;
}

static int name_index(const char *s, const char *const *names, int count)
{
    for (int k = 0; k < count; k++) if (!strcmp(s, names[k])) return k;
    return -1;
}

/* Attribute `name` of o as a double, an int, a truth value, or the index of its string among names. */
static int attr_double(PyObject *o, const char *name, double *out)
{
    PyObject *v = PyObject_GetAttrString(o, name);
    if (!v) return -1;
    *out = PyFloat_AsDouble(v);
    Py_DECREF(v);
    return *out == -1.0 && PyErr_Occurred() ? -1 : 0;
}

static int attr_int(PyObject *o, const char *name, int *out)
{
    PyObject *v = PyObject_GetAttrString(o, name);
    if (!v) return -1;
    long x = PyLong_AsLong(v);
    Py_DECREF(v);
    if (x == -1 && PyErr_Occurred()) return -1;
    if (x < INT_MIN || x > INT_MAX) { PyErr_Format(PyExc_OverflowError, "%s = %ld", name, x); return -1; }
    *out = (int)x;
    return 0;
}

static int attr_bool(PyObject *o, const char *name, int *out)
{
    PyObject *v = PyObject_GetAttrString(o, name);
    if (!v) return -1;
    *out = PyObject_IsTrue(v);
    Py_DECREF(v);
    return *out < 0 ? -1 : 0;
}

static int attr_choice(PyObject *o, const char *name, const char *const *names, int count, int *out)
{
    PyObject *v = PyObject_GetAttrString(o, name);
    if (!v) return -1;
    const char *s = PyUnicode_Check(v) ? PyUnicode_AsUTF8(v) : NULL;
    *out = s ? name_index(s, names, count) : -1;
    if (*out < 0 && !PyErr_Occurred())
        PyErr_Format(PyExc_ValueError, "%s = %R is unknown to the compiled core", name, v);
    Py_DECREF(v);
    return *out < 0 ? -1 : 0;
}

/* n floats of the sequence attribute `name` into out. */
static int attr_doubles(PyObject *o, const char *name, int n, double *out)
{
    PyObject *v = PyObject_GetAttrString(o, name);
    if (!v) return -1;
    PyObject *seq = PySequence_Fast(v, name);
    Py_DECREF(v);
    if (!seq) return -1;
    int err = 0;
    if (PySequence_Fast_GET_SIZE(seq) != n) {
        PyErr_Format(PyExc_ValueError, "%s: %d values expected, got %zd", name, n, PySequence_Fast_GET_SIZE(seq));
        err = -1;
    }
    for (int i = 0; !err && i < n; i++) {
        out[i] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(seq, i));
        if (out[i] == -1.0 && PyErr_Occurred()) err = -1;
    }
    Py_DECREF(seq);
    return err;
}

/* The fields of a FilamentParams, by name, into F (room for its 3 (N - 1) link factors after it). */
static int read_params(PyObject *p, fil_t *F)
{
    if (attr_int(p, "N", &F->N) || attr_bool(p, "planar", &F->planar)
        || attr_choice(p, "mobility", MOBILITY_NAMES, 3, &F->mobility)
        || attr_choice(p, "frame", FRAME_NAMES, 2, &F->frame)
        || attr_double(p, "dL", &F->dL) || attr_double(p, "a", &F->a) || attr_double(p, "eta", &F->eta)
        || attr_double(p, "KB", &F->KB) || attr_double(p, "KT", &F->KT)
        || attr_double(p, "follower_magnitude", &F->follower_magnitude)
        || attr_double(p, "kappa_strain", &F->kappa_strain) || attr_double(p, "beta", &F->beta)
        || attr_double(p, "barrier", &F->barrier))
        return -1;
    if (F->N < 2) { PyErr_Format(PyExc_ValueError, "N = %d must be >= 2", F->N); return -1; }
    double *links = (double *)(F + 1);
    F->link_k = links; F->link_kt = links + (F->N - 1); F->link_b = links + 2*(F->N - 1);
    if (attr_doubles(p, "link_stiffness", F->N - 1, links) || attr_doubles(p, "link_twist", F->N - 1, links + F->N - 1)
        || attr_doubles(p, "link_beta", F->N - 1, links + 2*(F->N - 1)))
        return -1;
    fil_layout(F);
    return 0;
}

/* The parameters as the core holds them: read once per Filament, then passed as an opaque capsule. */
static const char PARAMS_CAPSULE[] = "fila_petsc._core.params";

static void free_params(PyObject *capsule) { free(PyCapsule_GetPointer(capsule, PARAMS_CAPSULE)); }

static PyObject *py_params(PyObject *self, PyObject *p)
{
    int N;
    if (attr_int(p, "N", &N)) return NULL;
    if (N < 2) return PyErr_Format(PyExc_ValueError, "N = %d must be >= 2", N);
    fil_t *F = malloc(sizeof *F + 3*(size_t)(N - 1)*sizeof(double));
    if (!F) return PyErr_NoMemory();
    if (read_params(p, F)) { free(F); return NULL; }
    PyObject *capsule = PyCapsule_New(F, PARAMS_CAPSULE, free_params);
    if (!capsule) free(F);
    return capsule;
}

static const fil_t *params_of(PyObject *capsule)
{
    return PyCapsule_GetPointer(capsule, PARAMS_CAPSULE);
}

static PyObject *py_grand_mobility(PyObject *self, PyObject *args)
{
    PyObject *xo, *mo;
    int n;
    double a, eta;
    const char *name;
    if (!PyArg_ParseTuple(args, "iOddsO", &n, &xo, &a, &eta, &name, &mo)) return NULL;
    int model = name_index(name, MOBILITY_NAMES, 3);
    if (model < 0) return PyErr_Format(PyExc_ValueError, "mobility model %s is unknown", name);
    Py_buffer xb, mb;
    if (get_buf(xo, &xb, 3*(Py_ssize_t)n, 0, "positions")) return NULL;
    if (get_buf(mo, &mb, 36*(Py_ssize_t)n*n, 1, "out")) { rel(&xb); return NULL; }
    Py_BEGIN_ALLOW_THREADS
    grand_mobility(n, xb.buf, a, eta, model, mb.buf);
    Py_END_ALLOW_THREADS
    rel(&xb); rel(&mb);
    Py_RETURN_NONE;
}

static PyObject *py_mobility_product(PyObject *self, PyObject *args)
{
    PyObject *xo, *fo, *uo;
    int n;
    double a, eta;
    const char *name;
    int i0 = 0, i1 = -1, per = 1;
    PyObject *co = Py_None;
    if (!PyArg_ParseTuple(args, "iOOddsO|iiOi", &n, &xo, &fo, &a, &eta, &name, &uo, &i0, &i1, &co, &per)) return NULL;
    if (i1 < 0) i1 = n;
    if (!(0 <= i0 && i0 <= i1 && i1 <= n)) return PyErr_Format(PyExc_ValueError, "rows [%d, %d) of %d", i0, i1, n);
    if (per < 1 || n % per) return PyErr_Format(PyExc_ValueError, "groups of %d do not divide %d particles", per, n);
    coupling_t c = {per, n/per, NULL};
    Py_buffer cb = {0};
    if (co != Py_None) {
        if (get_items(co, &cb, (Py_ssize_t)c.groups*c.groups, 1, 0, "coupled", "uint8 values")) return NULL;
        c.coupled = cb.buf;
    }
    int model = name_index(name, MOBILITY_NAMES, 3);
    if (model < 0) return PyErr_Format(PyExc_ValueError, "mobility model %s is unknown", name);
    Py_buffer xb, fb, ub;
    if (get_buf(xo, &xb, 3*(Py_ssize_t)n, 0, "positions")) { rel(&cb); return NULL; }
    if (get_buf(fo, &fb, 6*(Py_ssize_t)n, 0, "loads")) { rel(&cb); rel(&xb); return NULL; }
    if (get_buf(uo, &ub, 6*(Py_ssize_t)n, 1, "out")) { rel(&cb); rel(&xb); rel(&fb); return NULL; }
    Py_BEGIN_ALLOW_THREADS
    mobility_product_part(n, xb.buf, fb.buf, i0, i1, a, eta, model, &c, ub.buf);
    Py_END_ALLOW_THREADS
    rel(&cb); rel(&xb); rel(&fb); rel(&ub);
    Py_RETURN_NONE;
}

static PyObject *py_velocities(PyObject *self, PyObject *args)
{
    PyObject *po, *qo, *eo, *uo, *lo;
    if (!PyArg_ParseTuple(args, "OOOOO", &po, &qo, &eo, &uo, &lo)) return NULL;
    const fil_t *F = params_of(po);
    if (!F) return NULL;
    Py_buffer qb, eb, ub, lb;
    if (get_buf(qo, &qb, 4*F->N, 0, "q")) return NULL;
    if (get_optional_buf(eo, &eb, 3*F->N, "extra_force")) { rel(&qb); return NULL; }
    if (get_buf(uo, &ub, F->n, 1, "U")) { rel(&qb); rel(&eb); return NULL; }
    if (get_buf(lo, &lb, F->nlam, 1, "lam")) { rel(&qb); rel(&eb); rel(&ub); return NULL; }
    int err;
    Py_BEGIN_ALLOW_THREADS
    err = velocities(F, qb.buf, eb.buf, ub.buf, lb.buf);
    Py_END_ALLOW_THREADS
    rel(&qb); rel(&eb); rel(&ub); rel(&lb);
    if (err == -2) return PyErr_NoMemory();
    if (err) {
        PyErr_SetString(PyExc_ArithmeticError, err == -3 ? "a segment centre is below the wall (z <= 0)"
                        : "constraint matrix G M G^T is not positive definite (overlapping or degenerate state)");
        return NULL;
    }
    Py_RETURN_NONE;
}

/* loads(params, q, extra_force|None, Y_out, f_out, Gt_out): a filament's centres, its loads other than
 * the constraint reactions (compact layout) and G^T (n x nlam, row-major): what a filament brings to an
 * array's coupled system, everything but the mobility. */
static PyObject *py_loads(PyObject *self, PyObject *args)
{
    PyObject *po, *qo, *eo, *yo, *fo, *go;
    if (!PyArg_ParseTuple(args, "OOOOOO", &po, &qo, &eo, &yo, &fo, &go)) return NULL;
    const fil_t *F = params_of(po);
    if (!F) return NULL;
    Py_buffer qb = {0}, eb = {0}, yb = {0}, fb = {0}, gb = {0};
    PyObject *ret = NULL;
    int n = F->n, nl = F->nlam, idx[8];
    double cf[8], *t = NULL, *Fo = NULL, *To = NULL;
    if (get_buf(qo, &qb, 4*F->N, 0, "q") || get_optional_buf(eo, &eb, 3*F->N, "extra_force")
        || get_buf(yo, &yb, 3*F->N, 1, "Y") || get_buf(fo, &fb, n, 1, "f")
        || get_buf(go, &gb, (Py_ssize_t)n*nl, 1, "Gt"))
        goto done;
    t = malloc(9*F->N*sizeof(double));
    if (!t) { PyErr_NoMemory(); goto done; }
    Fo = t + 3*F->N; To = Fo + 3*F->N;
    tangents_positions(F, qb.buf, t, yb.buf);
    external_loads(F, qb.buf, t, yb.buf, eb.buf, Fo, To, fb.buf);
    double *Gt = gb.buf;
    memset(Gt, 0, (size_t)n*nl*sizeof(double));
    for (int k = 0; k < nl; k++) {
        int m = gt_column(F, t, k, idx, cf);
        for (int e = 0; e < m; e++) Gt[(size_t)idx[e]*nl + k] += cf[e];
    }
    ret = Py_None; Py_INCREF(ret);
done:
    free(t);
    rel(&qb); rel(&eb); rel(&yb); rel(&fb); rel(&gb);
    return ret;
}

/* Whether LAPACK routines at these addresses factor test matrices as the loops do: pivots and factors
 * alike (to 1e-13). Integer scalars go through zeroed 64-bit storage, which a LAPACK of either integer
 * width reads right (little-endian); one of 64-bit integers is refused, its pivots filling twice the
 * memory. Called with the routines not yet installed, so lu_factor and cholesky run the loops. */
static int lapack_agrees(lapack_dgetrf *getrf, lapack_dpotrf *potrf)
{
    enum { n = 4 };
    const double G[n*n] = {1, 2, 3, 4,  4, 1, 2, 3,  3, 4, 1, 2,  2, 3, 4, 5};
    const double P[n*n] = {4, 1, 0, 1,  1, 5, 2, 0,  0, 2, 6, 1,  1, 0, 1, 7};
    double A[n*n], B[n*n];
    int hand_piv[n];
    int32_t piv[2*n] = {0};
    int64_t n64 = n, info = 0;
    memcpy(A, G, sizeof A); memcpy(B, G, sizeof B);
    if (lu_factor(n, A, hand_piv)) return 0;
    transpose(n, B);
    getrf((int *)&n64, (int *)&n64, B, (int *)&n64, (int *)piv, (int *)&info);
    transpose(n, B);
    if (info != 0) return 0;
    for (int k = 0; k < 2*n; k++) if (piv[k] != (k < n ? hand_piv[k] + 1 : 0)) return 0;
    for (int k = 0; k < n*n; k++) if (!(fabs(A[k] - B[k]) <= 1e-13*(1 + fabs(A[k])))) return 0;
    memcpy(A, P, sizeof A); memcpy(B, P, sizeof B);
    if (cholesky(n, A)) return 0;
    potrf("U", (int *)&n64, B, (int *)&n64, (int *)&info, 1);
    if (info != 0) return 0;
    for (int i = 0; i < n; i++)
        for (int j = 0; j <= i; j++) if (!(fabs(A[i*n + j] - B[i*n + j]) <= 1e-13*(1 + fabs(A[i*n + j])))) return 0;
    return 1;
}

/* set_lapack(dgetrf_address, dpotrf_address) -> bool: install the routines if they pass lapack_agrees
 * (addresses 0: back to the loops). */
static PyObject *py_set_lapack(PyObject *self, PyObject *args)
{
    unsigned long long ga, pa;
    if (!PyArg_ParseTuple(args, "KK", &ga, &pa)) return NULL;
    dgetrf_fn = NULL; dpotrf_fn = NULL;
    if (!ga || !pa) Py_RETURN_FALSE;
    lapack_dgetrf *getrf = (lapack_dgetrf *)(uintptr_t)ga;
    lapack_dpotrf *potrf = (lapack_dpotrf *)(uintptr_t)pa;
    if (!lapack_agrees(getrf, potrf)) Py_RETURN_FALSE;
    dgetrf_fn = getrf; dpotrf_fn = potrf;
    Py_RETURN_TRUE;
}

/* difference(params, q1, q0, out): out[m] = q1[m] (-) q0 for a stack of m states (m x N x 4). */
static PyObject *py_difference(PyObject *self, PyObject *args)
{
    PyObject *po, *ao, *bo, *oo;
    int m;
    if (!PyArg_ParseTuple(args, "OiOOO", &po, &m, &ao, &bo, &oo)) return NULL;
    const fil_t *F = params_of(po);
    if (!F) return NULL;
    if (m < 0) return PyErr_Format(PyExc_ValueError, "difference: %d states", m);
    Py_buffer ab, bb, ob;
    if (get_buf(ao, &ab, 4*(Py_ssize_t)m*F->N, 0, "q1")) return NULL;
    if (get_buf(bo, &bb, 4*F->N, 0, "q0")) { rel(&ab); return NULL; }
    if (get_buf(oo, &ob, (Py_ssize_t)m*F->nu, 1, "out")) { rel(&ab); rel(&bb); return NULL; }
    for (int j = 0; j < m; j++)
        difference(F, (const double *)ab.buf + (size_t)4*j*F->N, bb.buf, (double *)ob.buf + (size_t)j*F->nu);
    rel(&ab); rel(&bb); rel(&ob);
    Py_RETURN_NONE;
}

/* The arrays of a StepProblem, held while the core reads them. */
typedef struct { Py_buffer qn, Htr, Hrot, extra_force; } step_buffers;

static int attr_buf(PyObject *o, const char *name, Py_buffer *b, Py_ssize_t n, int optional)
{
    PyObject *v = PyObject_GetAttrString(o, name);
    if (!v) return -1;
    int err = optional ? get_optional_buf(v, b, n, name) : get_buf(v, b, n, 0, name);
    Py_DECREF(v);                     /* the buffer holds its own reference */
    return err;
}

static void release_step(step_buffers *h)
{
    rel(&h->qn); rel(&h->Htr); rel(&h->Hrot); rel(&h->extra_force);
}

/* A StepProblem, by name: qn, Htr, Hrot, extra_force (or None), dt, b. */
static int read_step(PyObject *problem, const fil_t *F, step_t *S, step_buffers *h)
{
    memset(h, 0, sizeof *h);
    if (attr_double(problem, "dt", &S->dt) || attr_double(problem, "b", &S->b)
        || attr_buf(problem, "qn", &h->qn, 4*F->N, 0) || attr_buf(problem, "Htr", &h->Htr, 3*F->N, 0)
        || attr_buf(problem, "Hrot", &h->Hrot, F->nu, 0)
        || attr_buf(problem, "extra_force", &h->extra_force, 3*F->N, 1)) {
        release_step(h);
        return -1;
    }
    S->F = F;
    S->qn = h->qn.buf; S->Htr = h->Htr.buf; S->Hrot = h->Hrot.buf;
    S->extra_force = h->extra_force.buf;
    return 0;
}

/* step_factor(params, problem, z, J, piv) -> status: the step's approximate Jacobian at z, LU-factored
 * into J (n x n) and piv (n C ints); status 0, or 1 if it is singular. */
static PyObject *py_step_factor(PyObject *self, PyObject *args)
{
    PyObject *po, *problem, *zo, *jo, *pvo;
    if (!PyArg_ParseTuple(args, "OOOOO", &po, &problem, &zo, &jo, &pvo)) return NULL;
    const fil_t *F = params_of(po);
    if (!F) return NULL;
    step_t S;
    step_buffers h;
    if (read_step(problem, F, &S, &h)) return NULL;
    Py_buffer zb = {0}, jb = {0}, pb = {0};
    PyObject *ret = NULL;
    int err;
    if (get_buf(zo, &zb, F->n, 0, "z") || get_buf(jo, &jb, (Py_ssize_t)F->n*F->n, 1, "J")
        || get_pivots(pvo, &pb, F->n, 1))
        goto done;
    Py_BEGIN_ALLOW_THREADS
    err = approximate_jacobian(&S, zb.buf, jb.buf, pb.buf);
    Py_END_ALLOW_THREADS
    ret = err == -2 ? PyErr_NoMemory() : PyLong_FromLong(err ? 1 : 0);
done:
    release_step(&h); rel(&zb); rel(&jb); rel(&pb);
    return ret;
}

/* The array step's calls (array_loads, array_finish, array_residual above): (params, problems, rot, off,
 * z, ...) with problems a sequence of M StepProblems (each filament's, in its own frame), rot (M, 3, 3),
 * off (M, 3); then for ARRAY_RESIDUAL R_out[, coupled (M, M) uint8 or None: every pair];
 * ARRAY_LOADS Y_out, X_out, g_out; ARRAY_FINISH Y, U, R_out. */
enum { ARRAY_RESIDUAL, ARRAY_LOADS, ARRAY_FINISH };

/* The M StepProblems of an array's call (each filament's, in its own frame), read; close_steps releases
 * them, read or not. */
typedef struct {
    PyObject *seq;
    step_t *S;
    step_buffers *h;
    Py_ssize_t M, read;
} array_steps;

static const fil_t *open_steps(PyObject *po, PyObject *plist, array_steps *a)
{
    memset(a, 0, sizeof *a);
    const fil_t *F = params_of(po);
    if (!F) return NULL;
    if (F->planar) { PyErr_Format(PyExc_ValueError, "an array's step is of the 3D model"); return NULL; }
    a->seq = PySequence_Fast(plist, "problems must be a sequence of StepProblems");
    if (!a->seq) return NULL;
    a->M = PySequence_Fast_GET_SIZE(a->seq);
    a->S = calloc(a->M ? a->M : 1, sizeof(step_t));
    a->h = calloc(a->M ? a->M : 1, sizeof(step_buffers));
    if (!a->S || !a->h) { PyErr_NoMemory(); return NULL; }
    for (; a->read < a->M; a->read++)
        if (read_step(PySequence_Fast_GET_ITEM(a->seq, a->read), F, &a->S[a->read], &a->h[a->read])) return NULL;
    return F;
}

static void close_steps(array_steps *a)
{
    for (Py_ssize_t k = 0; k < a->read; k++) release_step(&a->h[k]);
    free(a->S); free(a->h);
    Py_XDECREF(a->seq);
}

static PyObject *array_call(PyObject *args, int kind)
{
    PyObject *po, *plist, *ro, *oo, *zo, *b1 = NULL, *b2 = Py_None, *b3 = NULL;
    if (!PyArg_ParseTuple(args, kind == ARRAY_RESIDUAL ? "OOOOOO|O" : "OOOOOOOO", &po, &plist, &ro, &oo, &zo, &b1,
                          &b2, &b3))
        return NULL;
    Py_buffer rb = {0}, ob = {0}, zb = {0}, x1 = {0}, x2 = {0}, x3 = {0};
    PyObject *ret = NULL;
    int err = 0;
    array_steps a;
    const fil_t *F = open_steps(po, plist, &a);
    if (!F) goto done;
    Py_ssize_t M = a.M, NB = M*F->N;
    step_t *S = a.S;
    if (get_buf(ro, &rb, 9*M, 0, "rot") || get_buf(oo, &ob, 3*M, 0, "off")
        || get_buf(zo, &zb, M*(F->nlam + F->nu), 0, "z"))
        goto done;
    if (kind == ARRAY_RESIDUAL && (get_buf(b1, &x1, M*F->n, 1, "R")
                                   || (b2 != Py_None && get_items(b2, &x2, M*M, 1, 0, "coupled", "uint8 values"))))
        goto done;
    if (kind == ARRAY_LOADS && (get_buf(b1, &x1, 3*NB, 1, "Y") || get_buf(b2, &x2, 3*NB, 1, "X")
                                || get_buf(b3, &x3, 6*NB, 1, "g")))
        goto done;
    if (kind == ARRAY_FINISH && (get_buf(b1, &x1, 3*NB, 0, "Y") || get_buf(b2, &x2, 6*NB, 0, "U")
                                 || get_buf(b3, &x3, M*F->n, 1, "R")))
        goto done;
    Py_BEGIN_ALLOW_THREADS
    if (kind == ARRAY_RESIDUAL) err = array_residual((int)M, S, rb.buf, ob.buf, zb.buf, x2.obj ? x2.buf : NULL, x1.buf);
    else if (kind == ARRAY_LOADS) err = array_loads((int)M, S, rb.buf, ob.buf, zb.buf, x1.buf, x2.buf, x3.buf);
    else err = array_finish((int)M, S, rb.buf, zb.buf, x1.buf, x2.buf, x3.buf);
    Py_END_ALLOW_THREADS
    if (err) { PyErr_NoMemory(); goto done; }
    ret = Py_None; Py_INCREF(ret);
done:
    close_steps(&a);
    rel(&rb); rel(&ob); rel(&zb); rel(&x1); rel(&x2); rel(&x3);
    return ret;
}

/* array_part_loads(params, problems, rot, off_all, m0, X_all, z, Y_out, g_out): problems, rot (M x 3 x 3)
 * and z those of the filaments m0 .. m0 + M - 1 of an array whose bases are off_all (Mall x 3) and lab
 * centres X_all (Mall N x 3). */
static PyObject *py_array_part_loads(PyObject *self, PyObject *args)
{
    PyObject *po, *plist, *ro, *oo, *xo, *zo, *yo, *go;
    int m0;
    if (!PyArg_ParseTuple(args, "OOOOiOOOO", &po, &plist, &ro, &oo, &m0, &xo, &zo, &yo, &go)) return NULL;
    Py_buffer rb = {0}, ob = {0}, xb = {0}, zb = {0}, yb = {0}, gb = {0};
    PyObject *ret = NULL;
    Py_ssize_t Mall = 0;
    int err = 0;
    array_steps a;
    const fil_t *F = open_steps(po, plist, &a);
    if (!F) goto done;
    Py_ssize_t M = a.M, NB = M*F->N;
    step_t *S = a.S;
    if (PyObject_GetBuffer(oo, &ob, PyBUF_C_CONTIGUOUS) < 0) goto done;
    Mall = ob.len/(3*(Py_ssize_t)sizeof(double));
    if (ob.len != Mall*3*(Py_ssize_t)sizeof(double) || m0 < 0 || m0 + M > Mall) {
        PyErr_Format(PyExc_ValueError, "filaments %d .. %zd of an array of %zd", m0, m0 + M - 1, Mall);
        goto done;
    }
    if (get_buf(ro, &rb, 9*M, 0, "rot") || get_buf(xo, &xb, 3*Mall*F->N, 0, "X_all")
        || get_buf(zo, &zb, M*(F->nlam + F->nu), 0, "z") || get_buf(yo, &yb, 3*NB, 1, "Y")
        || get_buf(go, &gb, 6*NB, 1, "g"))
        goto done;
    Py_BEGIN_ALLOW_THREADS
    err = array_part_loads((int)M, S, rb.buf, ob.buf, (int)Mall, m0, xb.buf, zb.buf, yb.buf, gb.buf);
    Py_END_ALLOW_THREADS
    if (err) { PyErr_NoMemory(); goto done; }
    ret = Py_None; Py_INCREF(ret);
done:
    close_steps(&a);
    rel(&rb); rel(&ob); rel(&xb); rel(&zb); rel(&yb); rel(&gb);
    return ret;
}

static PyObject *py_array_residual(PyObject *self, PyObject *args) { return array_call(args, ARRAY_RESIDUAL); }
static PyObject *py_array_loads(PyObject *self, PyObject *args) { return array_call(args, ARRAY_LOADS); }
static PyObject *py_array_finish(PyObject *self, PyObject *args) { return array_call(args, ARRAY_FINISH); }

/* lu_solve(n, J, piv, b): b <- J^{-1} b with the factorisation of step_factor (an array's block). */
static PyObject *py_lu_solve(PyObject *self, PyObject *args)
{
    PyObject *jo, *pvo, *bo;
    int n;
    if (!PyArg_ParseTuple(args, "iOOO", &n, &jo, &pvo, &bo)) return NULL;
    Py_buffer jb = {0}, pb = {0}, bb = {0};
    PyObject *ret = NULL;
    if (get_buf(jo, &jb, (Py_ssize_t)n*n, 0, "J") || get_pivots(pvo, &pb, n, 0) || get_buf(bo, &bb, n, 1, "b"))
        goto done;
    if (!valid_pivots(pb.buf, n)) { PyErr_SetString(PyExc_ValueError, "pivots out of range"); goto done; }
    lu_solve(n, jb.buf, pb.buf, bb.buf);
    ret = Py_None; Py_INCREF(ret);
done:
    rel(&jb); rel(&pb); rel(&bb);
    return ret;
}

/* step_solve(params, problem, z, J, piv, tol, maxit, q_out, Y_out) -> (status, iterations, |R|_inf):
 * Broyden's method from z (in/out) with the factorisation of step_factor. Status 0: converged, and
 * q_out (N x 4) and Y_out (N x 3) hold the new orientations and centres; 1: not within maxit
 * iterations; 2: a non-finite residual. */
static PyObject *py_step_solve(PyObject *self, PyObject *args)
{
    PyObject *po, *problem, *zo, *jo, *pvo, *qo, *yo;
    double tol;
    int maxit;
    if (!PyArg_ParseTuple(args, "OOOOOdiOO", &po, &problem, &zo, &jo, &pvo, &tol, &maxit, &qo, &yo))
        return NULL;
    const fil_t *F = params_of(po);
    if (!F) return NULL;
    if (maxit < 1) { PyErr_SetString(PyExc_ValueError, "maxit must be >= 1"); return NULL; }
    step_t S;
    step_buffers h;
    if (read_step(problem, F, &S, &h)) return NULL;
    Py_buffer zb = {0}, jb = {0}, pb = {0}, qb = {0}, yb = {0};
    PyObject *ret = NULL;
    int status, iters = 0;
    double rn = 0;
    if (get_buf(zo, &zb, F->n, 1, "z") || get_buf(jo, &jb, (Py_ssize_t)F->n*F->n, 0, "J")
        || get_pivots(pvo, &pb, F->n, 0)
        || get_buf(qo, &qb, 4*F->N, 1, "q_out") || get_buf(yo, &yb, 3*F->N, 1, "Y_out"))
        goto done;
    if (!valid_pivots(pb.buf, F->n)) {
        PyErr_SetString(PyExc_ValueError, "piv: not the pivots of a factorisation (step_factor gives them)");
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS
    status = broyden(&S, zb.buf, jb.buf, pb.buf, tol, maxit, &iters, &rn);
    if (status == 0) status = step_state(&S, zb.buf, qb.buf, yb.buf);
    Py_END_ALLOW_THREADS
    ret = status == -2 ? PyErr_NoMemory() : Py_BuildValue("iid", status, iters, rn);
done:
    release_step(&h); rel(&zb); rel(&jb); rel(&pb); rel(&qb); rel(&yb);
    return ret;
}

/* step_residual(params, problem, z, R_out) -> 0: the step's residual at z (the nonlinear function that
 * step_solve zeroes), against which the tests check step_linearise. */
static PyObject *py_step_residual(PyObject *self, PyObject *args)
{
    PyObject *po, *problem, *zo, *ro;
    if (!PyArg_ParseTuple(args, "OOOO", &po, &problem, &zo, &ro)) return NULL;
    const fil_t *F = params_of(po);
    if (!F) return NULL;
    step_t S;
    step_buffers h;
    if (read_step(problem, F, &S, &h)) return NULL;
    Py_buffer zb = {0}, rb = {0};
    PyObject *ret = NULL;
    if (get_buf(zo, &zb, F->n, 0, "z") || get_buf(ro, &rb, F->n, 1, "R_out")) goto done;
    work_t w;
    double *base = wk_alloc(&w, F), *q = malloc(4*F->N*sizeof(double));
    if (!base || !q) { free(base); free(q); ret = PyErr_NoMemory(); goto done; }
    Py_BEGIN_ALLOW_THREADS
    residual(&S, zb.buf, q, rb.buf, &w);
    Py_END_ALLOW_THREADS
    free(base); free(q);
    ret = PyLong_FromLong(0);
done:
    release_step(&h); rel(&zb); rel(&rb);
    return ret;
}

/* step_linearise(params, problem, z, Jz, piv, Jq) -> status: the step's linearisation at its solution z
 * (step_linearise above): R_z LU-factored into Jz (n x n) and piv (n C ints), and Jq (n x (nu + 1)).
 * Status 0, or 1 if R_z is singular. */
static PyObject *py_step_linearise(PyObject *self, PyObject *args)
{
    PyObject *po, *problem, *zo, *jo, *pvo, *qo;
    if (!PyArg_ParseTuple(args, "OOOOOO", &po, &problem, &zo, &jo, &pvo, &qo)) return NULL;
    const fil_t *F = params_of(po);
    if (!F) return NULL;
    step_t S;
    step_buffers h;
    if (read_step(problem, F, &S, &h)) return NULL;
    Py_buffer zb = {0}, jb = {0}, pb = {0}, qb = {0};
    PyObject *ret = NULL;
    int err;
    if (get_buf(zo, &zb, F->n, 0, "z") || get_buf(jo, &jb, (Py_ssize_t)F->n*F->n, 1, "Jz")
        || get_pivots(pvo, &pb, F->n, 1) || get_buf(qo, &qb, (Py_ssize_t)F->n*(F->nu + 1), 1, "Jq"))
        goto done;
    Py_BEGIN_ALLOW_THREADS
    err = step_linearise(&S, zb.buf, jb.buf, pb.buf, qb.buf);
    Py_END_ALLOW_THREADS
    ret = err == -2 ? PyErr_NoMemory() : PyLong_FromLong(err ? 1 : 0);
done:
    release_step(&h); rel(&zb); rel(&jb); rel(&pb); rel(&qb);
    return ret;
}

/* flow_tangent(params, qn, z, orders, coeffs, offsets, Jz, piv, Jq, dw0, ddt, dw_out) -> status: the tangent
 * of a recorded flow of S steps (flow_tangent above), the steps' inputs' orientations qn (S x N x 4),
 * solutions z (S x n), BDF orders (S C ints), coefficients (S x BDF_MAX), chart offsets
 * (S x (BDF_MAX - 1) x nu) and step_linearise's factors Jz (S x n x n), piv (S x n), Jq (S x n x (nu + 1));
 * dw0 (orders[0] x N x 3) and dw_out (N x 3). Status 0, or 1 if the tangent is not finite. */
static PyObject *py_flow_tangent(PyObject *self, PyObject *args)
{
    PyObject *po, *qo, *zo, *oo, *co, *wco, *jo, *pvo, *jqo, *wo, *woo;
    double ddt;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOdO", &po, &qo, &zo, &oo, &co, &wco, &jo, &pvo, &jqo, &wo, &ddt, &woo))
        return NULL;
    const fil_t *F = params_of(po);
    if (!F) return NULL;
    Py_buffer zb = {0}, qb = {0}, ob = {0}, cb = {0}, wcb = {0}, jb = {0}, pb = {0}, jqb = {0}, wb = {0}, wob = {0};
    PyObject *ret = NULL;
    linear_step_t *L = NULL;
    int status, n = F->n, nu = F->nu;
    if (PyObject_GetBuffer(zo, &zb, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    Py_ssize_t steps = zb.len/(Py_ssize_t)(n*sizeof(double));
    rel(&zb);
    if (steps < 1) { PyErr_SetString(PyExc_ValueError, "flow_tangent: z must hold at least one step"); return NULL; }
    if (get_buf(zo, &zb, steps*n, 0, "z") || get_buf(qo, &qb, steps*4*F->N, 0, "qn")
        || get_items(oo, &ob, steps, sizeof(int), 0, "orders", "C ints")
        || get_buf(co, &cb, steps*BDF_MAX, 0, "coeffs")
        || get_buf(wco, &wcb, steps*(BDF_MAX - 1)*nu, 0, "offsets") || get_buf(jo, &jb, steps*n*n, 0, "Jz")
        || get_pivots(pvo, &pb, steps*n, 0) || get_buf(jqo, &jqb, steps*n*(nu + 1), 0, "Jq"))
        goto done;
    const int *orders = ob.buf;
    for (Py_ssize_t s = 0; s < steps; s++)
        if (orders[s] < 1 || orders[s] > BDF_MAX || (s > 0 && orders[s] > orders[0] + s)) {
            PyErr_Format(PyExc_ValueError, "flow_tangent: step %zd has order %d: allowed 1..%d, at most the "
                         "sets known by then", s, orders[s], BDF_MAX);
            goto done;
        }
    if (get_buf(wo, &wb, (Py_ssize_t)orders[0]*3*F->N, 0, "dw0") || get_buf(woo, &wob, 3*F->N, 1, "dw_out"))
        goto done;
    L = malloc(steps*sizeof *L);
    if (!L) { ret = PyErr_NoMemory(); goto done; }
    for (Py_ssize_t s = 0; s < steps; s++) {
        L[s].qn = (const double *)qb.buf + s*4*F->N;
        L[s].z = (const double *)zb.buf + s*n;
        L[s].order = orders[s];
        L[s].a = (const double *)cb.buf + BDF_MAX*s;
        L[s].W = (const double *)wcb.buf + (BDF_MAX - 1)*nu*s;
        L[s].Jz = (const double *)jb.buf + s*n*n;
        L[s].piv = (const int *)pb.buf + s*n;
        L[s].Jq = (const double *)jqb.buf + s*n*(nu + 1);
        if (!valid_pivots(L[s].piv, n)) {
            PyErr_SetString(PyExc_ValueError, "piv: not the pivots of a factorisation (step_linearise gives them)");
            goto done;
        }
    }
    Py_BEGIN_ALLOW_THREADS
    status = flow_tangent(F, (int)steps, L, orders[0], wb.buf, ddt, wob.buf);
    Py_END_ALLOW_THREADS
    ret = status == -2 ? PyErr_NoMemory() : PyLong_FromLong(status);
done:
    free(L);
    rel(&zb); rel(&qb); rel(&ob); rel(&cb); rel(&wcb); rel(&jb); rel(&pb); rel(&jqb); rel(&wb); rel(&wob);
    return ret;
}

static PyMethodDef methods[] = {
    {"grand_mobility", py_grand_mobility, METH_VARARGS,
     "grand_mobility(n, positions, a, eta, model, out): fill the 6n x 6n mobility of model "
     "(a name in params.MODELS)."},
    {"mobility_product", py_mobility_product, METH_VARARGS,
     "mobility_product(n, positions, loads, a, eta, model, out[, i0, i1, coupled, per]): out = M loads for the "
     "6n x 6n mobility of model, without forming M; with rows i0, i1 the part of their self blocks and of their "
     "pairs with every later particle (parts over a partition of the rows sum to the product); with coupled "
     "(groups x groups uint8) the pairs of groups of per particles it leaves zero skipped."},
    {"params", py_params, METH_O,
     "params(filament_params): the FilamentParams as the core holds it (read by name), "
     "for the functions below."},
    {"set_lapack", py_set_lapack, METH_VARARGS,
     "set_lapack(dgetrf_address, dpotrf_address) -> bool: factorise with these LAPACK routines if they "
     "agree with the built-in LU and Cholesky on test matrices (0, 0: the built-in ones)."},
    {"difference", py_difference, METH_VARARGS,
     "difference(params, m, q1, q0, out): the increments out[j] (nu) of q1[j] about q0 for m states."},
    {"loads", py_loads, METH_VARARGS,
     "loads(params, q, extra_force|None, Y_out, f_out, Gt_out): centres, loads but the constraint "
     "reactions, and G^T of one filament."},
    {"velocities", py_velocities, METH_VARARGS,
     "velocities(params, q, extra_force|None, U_out, lam_out): constrained velocities."},
    {"step_factor", py_step_factor, METH_VARARGS,
     "step_factor(params, problem, z, J, piv) -> status: factor the step's approximate Jacobian at z."},
    {"step_solve", py_step_solve, METH_VARARGS,
     "step_solve(params, problem, z, J, piv, tol, maxit, q_out, Y_out) -> (status, iterations, |R|): "
     "solve the step by Broyden from z."},
    {"array_residual", py_array_residual, METH_VARARGS,
     "array_residual(params, problems, rot, off, z, R_out[, coupled]): the residual of an array's step "
     "(coupled: (M, M) uint8, the pairs of filaments the mobility couples; None: every pair)."},
    {"array_part_loads", py_array_part_loads, METH_VARARGS,
     "array_part_loads(params, problems, rot, off_all, m0, X_all, z, Y_out, g_out): array_loads for the filaments "
     "m0 .. m0 + M - 1 (M problems) of an array, given the lab centres X_all of every filament."},
    {"array_loads", py_array_loads, METH_VARARGS,
     "array_loads(params, problems, rot, off, z, Y_out, X_out, g_out): an array step's own-frame centres, lab "
     "centres and lab loads at z."},
    {"array_finish", py_array_finish, METH_VARARGS,
     "array_finish(params, problems, rot, off, z, Y, U, R_out): an array step's residual from the lab "
     "velocities U of its loads."},
    {"lu_solve", py_lu_solve, METH_VARARGS,
     "lu_solve(n, J, piv, b): b <- J^{-1} b for a factorisation of step_factor."},
    {"step_residual", py_step_residual, METH_VARARGS,
     "step_residual(params, problem, z, R_out): the step's residual at z."},
    {"step_linearise", py_step_linearise, METH_VARARGS,
     "step_linearise(params, problem, z, Jz, piv, Jq) -> status: the step's derivatives at its solution z "
     "(R_z factored, and along the new orientations and dt)."},
    {"flow_tangent", py_flow_tangent, METH_VARARGS,
     "flow_tangent(params, qn, z, orders, coeffs, offsets, Jz, piv, Jq, dw0, ddt, dw_out) -> status: the "
     "tangent of a recorded flow of linearised BDF steps along lab rotations of its start's sets and a "
     "change of the step."},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef moddef = {PyModuleDef_HEAD_INIT, "_core", "fila_petsc compiled core", -1, methods};

PyMODINIT_FUNC PyInit__core(void)
{
    PyObject *m = PyModule_Create(&moddef);
    if (m && PyModule_AddIntConstant(m, "BDF_MAX", BDF_MAX)) { Py_DECREF(m); return NULL; }
    return m;
}
