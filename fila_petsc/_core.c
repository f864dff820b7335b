/* Compiled hot path of fila_petsc: grand mobility, constrained right-hand side, and one geometric
 * BDF2 step solved by Broyden's method.
 *
 * The same as the NumPy references, which the tests check them against to round-off: the mobility
 * (model/mobility_ref.py), the tangents, centres, loads and constrained velocities
 * (model/filament_ref.py), the step's residual and Broyden's iteration (integrate/bdf2_ref.py).
 * Different: the approximate Jacobian Broyden starts from. Both are forward differences of the
 * residual with steps 1e-7 (1 + |z_j|), but bdf2_ref's takes the free-space self mobility ("local",
 * the paper's choice) in place of the model's, while approximate_jacobian here evaluates the model's
 * mobility once, at the positions of the starting guess, and holds it fixed (far fewer iterations,
 * docs/model.md). So the two are the same function (up to the rounding of the differences) for
 * mobility "local" only; the converged steps agree to the solver's tolerance for every model.
 *
 * Arrays cross the Python boundary through the buffer protocol as C-contiguous float64, so the
 * build needs Python's headers only (no NumPy headers: Debian's NumPy 1.24 stays untouched).
 * Parameters cross by name, never by position: a FilamentParams is read once per Filament into a
 * capsule (params), and a step's data from a StepProblem (integrate/bdf2.py) at each call.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

enum { MOB_RPY_WALL, MOB_RPY, MOB_LOCAL };
static const char *const MOBILITY_NAMES[] = {"rpy-wall", "rpy", "local"};   /* params.MODELS */
enum { FRAME_MATERIAL, FRAME_LAB };
static const char *const FRAME_NAMES[] = {"material", "lab"};                /* params.FRAMES */

/* A FilamentParams, field by field under its names (KT, follower_magnitude and kappa_strain are its
 * derived properties), and the layout of the unknowns it implies. */
typedef struct {
    int N, planar, mobility, frame;
    double dL, a, eta, KB, KT, follower_magnitude, kappa_strain, beta, barrier;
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
    double d = sqrt(r[0]*r[0] + r[1]*r[1] + r[2]*r[2]);
    double e[3] = {r[0]/d, r[1]/d, r[2]/d};
    double ci, ce, ri, re, c;
    if (d > 2*a) {
        ci = (1 + 2*a*a/(3*d*d))/(8*M_PI*eta*d);
        ce = (1 - 2*a*a/(d*d))/(8*M_PI*eta*d);
    } else {
        ci = (1 - 9*d/(32*a))/(6*M_PI*eta*a);
        ce = (3*d/(32*a))/(6*M_PI*eta*a);
    }
    if (d >= 2*a) {
        ri = -1/(16*M_PI*eta*d*d*d);
        re = 3/(16*M_PI*eta*d*d*d);
        c = 1/(8*M_PI*eta*d*d*d);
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
 * and h_hat = z_j / (z_i + z_j). */
typedef struct { double e[3], d, hh; } wall_geom;

static wall_geom wall_geometry(const double *xi, const double *xj, double a)
{
    wall_geom g;
    double R[3] = {(xi[0]-xj[0])/a, (xi[1]-xj[1])/a, (xi[2]+xj[2])/a};
    g.d = sqrt(R[0]*R[0] + R[1]*R[1] + R[2]*R[2]);
    for (int k = 0; k < 3; k++) g.e[k] = R[k]/g.d;
    g.hh = xj[2]/(xi[2] + xj[2]);
    return g;
}

/* Wall corrections to U_i <- F_j and W_i <- T_j (each the transpose of its (j, i) block). */
static void wall_pair_symmetric(const double *xi, const double *xj, double a, double eta,
                                double *uf, double *wt)
{
    wall_geom g = wall_geometry(xi, xj, a);
    const double *e = g.e;
    double ex = e[0], ey = e[1], ez = e[2], hh = g.hh, d = g.d;
    double d3 = d*d*d, d5 = d3*d*d, ez2 = ez*ez;
    double nt = 1/(8*M_PI*eta*a), nr = 1/(8*M_PI*eta*a*a*a);

    double f1 = -(3*(1 + 2*hh*(1 - hh)*ez2)/d + 2*(1 - 3*ez2)/d3 - 2*(1 - 5*ez2)/d5)/3;
    double f2 = -(3*(1 - 6*hh*(1 - hh)*ez2)/d - 6*(1 - 5*ez2)/d3 + 10*(1 - 7*ez2)/d5)/3;
    double f3 = ez*(3*hh*(1 - 6*(1 - hh)*ez2)/d - 6*(1 - 5*ez2)/d3 + 10*(2 - 7*ez2)/d5)*2/3;
    double f4 = ez*(3*hh/d - 10/d5)*2/3;
    double f5 = -(3*hh*hh*ez2/d + 3*ez2/d3 + (2 - 15*ez2)/d5)*4/3;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            uf[3*i+j] = nt*((i == j)*f1 + f2*e[i]*e[j] + (j == 2)*f3*e[i] + (i == 2)*f4*e[j]
                            + (i == 2 && j == 2)*f5);

    double g1 = 0.5*(1 - 6*ez2)/d3, g2 = -1.5/d3, g3 = 3*ez/d3, g4 = 3/d3;
    double zxe[3] = {-ey, ex, 0};
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            wt[3*i+j] = nr*((i == j)*g1 + g2*e[i]*e[j] + g4*zxe[i]*zxe[j] + (i == 2)*g3*e[j]);

}

/* Wall correction to W_i <- F_j (not related to W_j <- F_i by symmetry). */
static void wall_pair_rot_trans(const double *xi, const double *xj, double a, double eta, double *wf)
{
    wall_geom g = wall_geometry(xi, xj, a);
    double ex = g.e[0], ey = g.e[1], ez = g.e[2], hh = g.hh;
    double d2 = g.d*g.d, d4 = d2*d2, ez2 = ez*ez;
    double nc = 1/(8*M_PI*eta*a*a);
    double h1 = 1/d2, h2 = 2*(6*hh*ez2/d2 + (1 - 10*ez2)/d4);
    double h3 = -2*ez*(3*hh/d2 - 5/d4), h4 = -2*ez*(hh/d2 - 1/d4);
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

/* Full 6n x 6n grand mobility, particle-interleaved rows [U, W], columns [F, T]. */
static void grand_mobility(int n, const double *x, double a, double eta, int model, double *M)
{
    int ld = 6*n;
    double uf[9], wt[9], wf[9], wfji[9], suf[9], swt[9], swf[9];
    memset(M, 0, sizeof(double)*ld*ld);
#define BLK(row, col, r, c) M[((size_t)(row) + (r))*ld + (col) + (c)]
    for (int i = 0; i < n; i++) {
        memset(uf, 0, sizeof uf); memset(wt, 0, sizeof wt); memset(wf, 0, sizeof wf);
        for (int k = 0; k < 3; k++) {
            uf[4*k] = 1/(6*M_PI*eta*a);
            wt[4*k] = 1/(8*M_PI*eta*a*a*a);
        }
        if (model == MOB_RPY_WALL) {
            wall_self(x[3*i+2], a, eta, suf, swt, swf);
            for (int k = 0; k < 9; k++) { uf[k] += suf[k]; wt[k] += swt[k]; wf[k] += swf[k]; }
        }
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++) {
                BLK(6*i, 6*i, r, c) = uf[3*r+c];
                BLK(6*i + 3, 6*i + 3, r, c) = wt[3*r+c];
                BLK(6*i + 3, 6*i, r, c) = wf[3*r+c];
                BLK(6*i, 6*i + 3, c, r) = wf[3*r+c];
            }
    }
    if (model == MOB_LOCAL) return;
    /* pairs i < j; the (j, i) blocks follow from M = M^T, except W_j <- F_i, computed on its own */
    for (int i = 0; i < n; i++)
        for (int j = i + 1; j < n; j++) {
            double r[3] = {x[3*i]-x[3*j], x[3*i+1]-x[3*j+1], x[3*i+2]-x[3*j+2]};
            rpy_pair(r, a, eta, uf, wt, wf);
            for (int k = 0; k < 9; k++) wfji[k] = -wf[k];        /* free-space part is odd in r */
            if (model == MOB_RPY_WALL) {
                wall_pair_symmetric(x + 3*i, x + 3*j, a, eta, suf, swt);
                wall_pair_rot_trans(x + 3*i, x + 3*j, a, eta, swf);
                for (int k = 0; k < 9; k++) { uf[k] += suf[k]; wt[k] += swt[k]; wf[k] += swf[k]; }
                wall_pair_rot_trans(x + 3*j, x + 3*i, a, eta, swf);
                for (int k = 0; k < 9; k++) wfji[k] += swf[k];
            }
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
static void link_moment(const fil_t *F, const double *qi, const double *qj, double *Mout)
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
    double body[3] = {F->KT*b1, F->KB*(b2 - intrinsic), F->beta*F->KB*b3};
    rotmat(qm, R);
    for (int k = 0; k < 3; k++) Mout[k] = R[3*k]*body[0] + R[3*k+1]*body[1] + R[3*k+2]*body[2];
    if (F->frame == FRAME_LAB) Mout[1] -= F->KB*F->kappa_strain;
}

/* External loads (everything but the constraint reactions) in the compact layout. */
static void external_loads(const fil_t *F, const double *q, const double *t, const double *Y,
                           const double *extra, double *Fo, double *To, double *fext)
{
    int N = F->N;
    double scale = F->barrier*F->KB/(F->a*F->a), Mlk[3];
    memset(Fo, 0, 3*N*sizeof(double)); memset(To, 0, 3*N*sizeof(double));
    for (int i = 0; i < N; i++) {
        Fo[3*i+2] += barrier_mag(Y[3*i+2], 1.1*F->a, scale);
        for (int j = i + 2; j < N; j++) {
            double r[3] = {Y[3*i]-Y[3*j], Y[3*i+1]-Y[3*j+1], Y[3*i+2]-Y[3*j+2]};
            double d = sqrt(r[0]*r[0] + r[1]*r[1] + r[2]*r[2]);
            double m = barrier_mag(d, 2.2*F->a, scale);
            if (m == 0) continue;
            for (int k = 0; k < 3; k++) { Fo[3*i+k] += m*r[k]/d; Fo[3*j+k] -= m*r[k]/d; }
        }
    }
    for (int k = 0; k < 3; k++) Fo[3*(N-1)+k] -= F->follower_magnitude*t[3*(N-1)+k];
    if (extra) for (int k = 0; k < 3*N; k++) Fo[k] += extra[k];
    for (int i = 0; i + 1 < N; i++) {
        link_moment(F, q + 4*i, q + 4*(i+1), Mlk);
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

static void matvec(int n, const double *M, const double *x, double *y)
{
    for (int i = 0; i < n; i++) {
        double s = 0;
        const double *row = M + (size_t)i*n;
        for (int j = 0; j < n; j++) s += row[j]*x[j];
        y[i] = s;
    }
}

static int cholesky(int n, double *A)
{
    for (int j = 0; j < n; j++) {
        double s = A[j*n + j];
        for (int k = 0; k < j; k++) s -= A[j*n + k]*A[j*n + k];
        if (!(s > 0)) return -1;
        double d = sqrt(s);
        A[j*n + j] = d;
        for (int i = j + 1; i < n; i++) {
            double v = A[i*n + j];
            for (int k = 0; k < j; k++) v -= A[i*n + k]*A[j*n + k];
            A[i*n + j] = v/d;
        }
    }
    return 0;
}

static void cholesky_solve(int n, const double *A, double *b)
{
    for (int i = 0; i < n; i++) {
        double s = b[i];
        for (int k = 0; k < i; k++) s -= A[i*n + k]*b[k];
        b[i] = s/A[i*n + i];
    }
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

/* ---------------------------------------------------------------- BDF2 step */

/* What one step's residual depends on besides its unknowns (a StepProblem of integrate/bdf2.py). */
typedef struct {
    const fil_t *F;
    const double *qn, *un, *Yn, *Ynm1, *extra_force;   /* extra_force may be NULL */
    double dt, a1, a2, b, g;                           /* the scheme's coefficients */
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
            R[i*ns + k] = Y[3*i+d] - S->a1*S->Yn[3*i+d] - S->a2*S->Ynm1[3*i+d] - bdt*U[i*ns + k];
        }
    for (int k = 0; k < nr; k++) R[nt + k] = bdt*U[nt + k];
    for (int i = 1; i < F->N; i++) {
        if (F->planar) {
            R[i*ns + 2] = u[i-1] - S->g*S->un[i-1] - bdt*U[i*ns + 2];
        } else {
            const double *ui = u + 3*(i-1);
            double di[3];
            dexpinv(ui, U + i*ns + 3, di);
            for (int k = 0; k < 3; k++)
                R[i*ns + 3 + k] = ui[k] - S->g*S->un[3*(i-1)+k] - bdt*di[k];
        }
    }
}

/* Total loads f + G^T lam at state q (t given). */
static void total_loads(const step_t *S, const double *q, const double *lam, work_t *w)
{
    const fil_t *F = S->F;
    int idx[8];
    double cf[8];
    external_loads(F, q, w->t, w->Y, S->extra_force, w->F, w->T, w->fext);
    for (int k = 0; k < F->nlam; k++) {
        int m = gt_column(F, w->t, k, idx, cf);
        for (int e = 0; e < m; e++) w->fext[idx[e]] += cf[e]*lam[k];
    }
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

static int lu_factor(int n, double *A, int *piv)
{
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
    for (int i = 0; i < n; i++) { double s = b[i]; for (int k = 0; k < i; k++) s -= A[i*n + k]*b[k]; b[i] = s; }
    for (int i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (int k = i + 1; k < n; k++) s -= A[i*n + k]*b[k];
        b[i] = s/A[i*n + i];
    }
}

/* Approximate Jacobian at z0: forward differences of the residual with the mobility frozen at the
 * positions of z0 (not bdf2_ref's, see the top of this file). A perturbation changes the loads of a
 * few segments only, so each column costs O(N) plus one sparse mobility product. J is returned
 * LU-factored. */
static int approximate_jacobian(const step_t *S, const double *z0, double *J, int *piv)
{
    const fil_t *F = S->F;
    int n = F->n, nl = F->nlam;
    work_t w;
    double *base = wk_alloc(&w, F);
    double *scratch = malloc(sizeof(double)*(4*n + 8*F->N));
    double *U0 = malloc(n*sizeof(double));
    if (!base || !scratch || !U0) { free(base); free(scratch); free(U0); return -2; }
    double *z = scratch, *f0 = z + n, *U = f0 + n, *R = U + n, *q = R + n, *Yc = q + 4*F->N;
    memcpy(z, z0, n*sizeof(double));
    apply_increments(S, z + nl, q);
    tangents_positions(F, q, w.t, w.Y);
    reduced_mobility(F, w.Y, F->mobility, &w);
    total_loads(S, q, z, &w);
    memcpy(f0, w.fext, n*sizeof(double));
    matvec(n, w.M, f0, U0);
    for (int j = 0; j < n; j++) {
        double h = 1e-7*(1 + fabs(z0[j]));
        z[j] = z0[j] + h;
        apply_increments(S, z + nl, q);
        tangents_positions(F, q, w.t, w.Y);
        memcpy(Yc, w.Y, 3*F->N*sizeof(double));
        total_loads(S, q, z, &w);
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

/* Good Broyden, full steps, Kelley's recursion (bdf2_ref.broyden). z in: guess, out: solution. */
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

/* ---------------------------------------------------------------- tangent-linear step */

/* A direction of the step's inputs: lab rotations dw (N x 3) of q^n, du of u^n, dY, dYprev of the
 * centres Y^n, Y^{n-1}, and ddt of the step. */
typedef struct { const double *dw, *du, *dY, *dYprev; double ddt; } step_dir_t;

/* The inputs moved by e along D, into buf (10N + nu doubles). */
static void moved_inputs(const step_t *S, const step_dir_t *D, double e, step_t *out, double *buf)
{
    const fil_t *F = S->F;
    int N = F->N;
    double *q = buf, *u = q + 4*N, *Y = u + F->nu, *Yp = Y + 3*N;
    for (int i = 0; i < N; i++) {
        double w[3] = {e*D->dw[3*i], e*D->dw[3*i+1], e*D->dw[3*i+2]}, r[4];
        qexp(w, r);
        qmul(r, S->qn + 4*i, q + 4*i);
    }
    for (int k = 0; k < F->nu; k++) u[k] = S->un[k] + e*D->du[k];
    for (int k = 0; k < 3*N; k++) { Y[k] = S->Yn[k] + e*D->dY[k]; Yp[k] = S->Ynm1[k] + e*D->dYprev[k]; }
    *out = *S;
    out->qn = q; out->un = u; out->Yn = Y; out->Ynm1 = Yp;
    out->dt = S->dt + e*D->ddt;
}

typedef struct {
    const step_t *S;
    const double *z;
    double *zp, *rp, *rm, *q, *buf;
    work_t w;
} tangent_ctx;

/* R(z + s e v; inputs moved by s e along D) into r. */
static void moved_residual(tangent_ctx *c, const double *v, const step_dir_t *D, double se, double *r)
{
    const step_t *S = c->S;
    int n = S->F->n;
    step_t Sm = *S;
    if (D) moved_inputs(S, D, se, &Sm, c->buf);
    for (int i = 0; i < n; i++) c->zp[i] = c->z[i] + (v ? se*v[i] : 0);
    residual(&Sm, c->zp, c->q, r, &c->w);
}

/* out = the derivative of R along (v, D): fourth-order central differences, (8 [R(e) - R(-e)] -
 * [R(2e) - R(-2e)]) / 12e, e = 1e-3 / the largest entry. Measured against fourth-order differences of
 * the flow over 50 steps: 2e-11 relative (1e-10 at kappa0 = 3pi/4). Second order (h = 1e-5) costs 0.75
 * times as much but its noise, ~2e-10 relative, stalls GMRES above rtol = 1e-10 on some steps. */
static void residual_derivative(tangent_ctx *c, const double *v, const step_dir_t *D, double *out)
{
    const step_t *S = c->S;
    const fil_t *F = S->F;
    int n = F->n, N = F->N;
    double scale = 0;
    if (v) for (int i = 0; i < n; i++) scale = fmax(scale, fabs(v[i]));
    if (D) {
        for (int i = 0; i < 3*N; i++) scale = fmax(scale, fmax(fabs(D->dw[i]), fmax(fabs(D->dY[i]), fabs(D->dYprev[i]))));
        for (int i = 0; i < F->nu; i++) scale = fmax(scale, fabs(D->du[i]));
        scale = fmax(scale, fabs(D->ddt)/S->dt);
    }
    if (scale == 0) { memset(out, 0, n*sizeof(double)); return; }
    double e = 1e-3/scale;
    moved_residual(c, v, D, e, c->rp);
    moved_residual(c, v, D, -e, c->rm);
    for (int i = 0; i < n; i++) out[i] = 8*(c->rp[i] - c->rm[i]);
    moved_residual(c, v, D, 2*e, c->rp);
    moved_residual(c, v, D, -2*e, c->rm);
    for (int i = 0; i < n; i++) out[i] = (out[i] - (c->rp[i] - c->rm[i]))/(12*e);
}

/* GMRES(m) for R_z dz = -R_x D, right-preconditioned by the step's LU factors; dz out. Returns 0 when
 * the residual fell below rtol |R_x D|, 1 if not within maxit iterations, -2 out of memory. */
static int tangent_solve(const step_t *S, const step_dir_t *D, const double *z, const double *J,
                         const int *piv, double rtol, int maxit, double *dz, int *iters,
                         double *relres)
{
    const fil_t *F = S->F;
    int n = F->n, N = F->N, m = maxit < 60 ? maxit : 60;
    tangent_ctx c = {S, z};
    double *base = wk_alloc(&c.w, F);
    size_t need = 4*(size_t)n + 4*N + (10*N + F->nu) + (size_t)(m + 1)*n + (size_t)(m + 1)*m + 3*(m + 1) + n;
    double *mem = malloc(need*sizeof(double));
    if (!base || !mem) { free(base); free(mem); return -2; }
    c.zp = mem; c.rp = c.zp + n; c.rm = c.rp + n; c.q = c.rm + n; c.buf = c.q + 4*N;
    double *V = c.buf + (10*N + F->nu), *Hm = V + (size_t)(m + 1)*n, *cs = Hm + (size_t)(m + 1)*m,
           *sn = cs + (m + 1), *g = sn + (m + 1), *tmp = g + (m + 1);
    /* b = -R_x D */
    double *rhs = malloc(n*sizeof(double));
    if (!rhs) { free(base); free(mem); return -2; }
    residual_derivative(&c, NULL, D, rhs);
    for (int i = 0; i < n; i++) rhs[i] = -rhs[i];
    double bnorm = 0;
    for (int i = 0; i < n; i++) bnorm += rhs[i]*rhs[i];
    bnorm = sqrt(bnorm);
    memset(dz, 0, n*sizeof(double));
    *iters = 0;
    *relres = 0;
    int status = 1;
    if (bnorm == 0) { status = 0; goto out; }
    while (*iters < maxit) {
        /* r = rhs - A dz */
        double *r = V;
        if (*iters == 0) memcpy(r, rhs, n*sizeof(double));
        else {
            residual_derivative(&c, dz, NULL, r);
            for (int i = 0; i < n; i++) r[i] = rhs[i] - r[i];
        }
        double beta = 0;
        for (int i = 0; i < n; i++) beta += r[i]*r[i];
        beta = sqrt(beta);
        *relres = beta/bnorm;
        if (beta <= rtol*bnorm) { status = 0; break; }
        for (int i = 0; i < n; i++) V[i] = r[i]/beta;
        memset(g, 0, (m + 1)*sizeof(double));
        g[0] = beta;
        int k = 0;
        for (; k < m && *iters < maxit; k++) {
            double *vk = V + (size_t)k*n, *vn = vk + n;
            memcpy(tmp, vk, n*sizeof(double));
            lu_solve(n, J, piv, tmp);
            residual_derivative(&c, tmp, NULL, vn);
            (*iters)++;
            for (int j = 0; j <= k; j++) {           /* modified Gram-Schmidt */
                double *vj = V + (size_t)j*n, d = 0;
                for (int i = 0; i < n; i++) d += vj[i]*vn[i];
                Hm[j*m + k] = d;
                for (int i = 0; i < n; i++) vn[i] -= d*vj[i];
            }
            double hn = 0;
            for (int i = 0; i < n; i++) hn += vn[i]*vn[i];
            hn = sqrt(hn);
            Hm[(k + 1)*m + k] = hn;
            if (hn > 0) for (int i = 0; i < n; i++) vn[i] /= hn;
            for (int j = 0; j < k; j++) {             /* earlier rotations */
                double a = Hm[j*m + k], bb = Hm[(j + 1)*m + k];
                Hm[j*m + k] = cs[j]*a + sn[j]*bb;
                Hm[(j + 1)*m + k] = -sn[j]*a + cs[j]*bb;
            }
            double a = Hm[k*m + k], bb = Hm[(k + 1)*m + k], rr = hypot(a, bb);
            cs[k] = rr > 0 ? a/rr : 1; sn[k] = rr > 0 ? bb/rr : 0;
            Hm[k*m + k] = rr; Hm[(k + 1)*m + k] = 0;
            g[k + 1] = -sn[k]*g[k]; g[k] = cs[k]*g[k];
            if (fabs(g[k + 1]) <= rtol*bnorm || hn == 0) { k++; break; }
        }
        /* y = H^-1 g, dz += M^-1 V y */
        for (int j = k - 1; j >= 0; j--) {
            double s = g[j];
            for (int l = j + 1; l < k; l++) s -= Hm[j*m + l]*g[l];
            g[j] = s/Hm[j*m + j];
        }
        memset(tmp, 0, n*sizeof(double));
        for (int j = 0; j < k; j++) for (int i = 0; i < n; i++) tmp[i] += g[j]*V[(size_t)j*n + i];
        lu_solve(n, J, piv, tmp);
        for (int i = 0; i < n; i++) dz[i] += tmp[i];
    }
    if (status == 1) {                                  /* the true residual at the last restart */
        double *r = V, rn = 0;
        residual_derivative(&c, dz, NULL, r);
        for (int i = 0; i < n; i++) { r[i] = rhs[i] - r[i]; rn += r[i]*r[i]; }
        *relres = sqrt(rn)/bnorm;
        if (*relres <= rtol) status = 0;
    }
out:
    free(rhs); free(base); free(mem);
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

/* The fields of a FilamentParams, by name. */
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
    fil_layout(F);
    return 0;
}

/* The parameters as the core holds them: read once per Filament, then passed as an opaque capsule. */
static const char PARAMS_CAPSULE[] = "fila_petsc._core.params";

static void free_params(PyObject *capsule) { free(PyCapsule_GetPointer(capsule, PARAMS_CAPSULE)); }

static PyObject *py_params(PyObject *self, PyObject *p)
{
    fil_t *F = malloc(sizeof *F);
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

/* The arrays of a StepProblem, held while the core reads them. */
typedef struct { Py_buffer qn, un, Yn, Ynm1, extra_force; } step_buffers;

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
    rel(&h->qn); rel(&h->un); rel(&h->Yn); rel(&h->Ynm1); rel(&h->extra_force);
}

/* A StepProblem, by name: coeffs (a1, a2, b, g), dt, qn, un, Yn, Ynm1, extra_force (or None). */
static int read_step(PyObject *problem, const fil_t *F, step_t *S, step_buffers *h)
{
    memset(h, 0, sizeof *h);
    PyObject *coeffs = PyObject_GetAttrString(problem, "coeffs");
    if (!coeffs) return -1;
    int ok = PyTuple_Check(coeffs);
    if (!ok) PyErr_SetString(PyExc_TypeError, "coeffs must be a tuple (a1, a2, b, g)");
    else ok = PyArg_ParseTuple(coeffs, "dddd;coeffs must be (a1, a2, b, g)", &S->a1, &S->a2, &S->b, &S->g);
    Py_DECREF(coeffs);
    if (!ok || attr_double(problem, "dt", &S->dt)
        || attr_buf(problem, "qn", &h->qn, 4*F->N, 0) || attr_buf(problem, "un", &h->un, F->nu, 0)
        || attr_buf(problem, "Yn", &h->Yn, 3*F->N, 0) || attr_buf(problem, "Ynm1", &h->Ynm1, 3*F->N, 0)
        || attr_buf(problem, "extra_force", &h->extra_force, 3*F->N, 1)) {
        release_step(h);
        return -1;
    }
    S->F = F;
    S->qn = h->qn.buf; S->un = h->un.buf; S->Yn = h->Yn.buf; S->Ynm1 = h->Ynm1.buf;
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
 * step_solve zeroes), for directional derivatives of the step (integrate/tangent.py). */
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

/* The tangent of the state after the step: lab rotations dw_out of q^{n+1} = qexp(u) (x) q^n from those
 * of q^n (D->dw) and du = the increments' part of dz, and dY_out of its centres (the robot arm's). */
static void tangent_state(const step_t *S, const step_dir_t *D, const double *z, const double *dz,
                          double *dw_out, double *dY_out)
{
    const fil_t *F = S->F;
    int nl = F->nlam;
    double prev[3] = {0, 0, 0};
    for (int i = 0; i < F->N; i++) {
        double q[4], R[9], t[3], dt[3];
        if (i == 0) {                        /* the clamped base */
            memcpy(q, S->qn, sizeof q);
            memset(dw_out, 0, 3*sizeof(double));
        } else {
            double u[3] = {0, 0, 0}, du[3] = {0, 0, 0}, e[4], a[3];
            if (F->planar) { u[1] = z[nl + i - 1]; du[1] = dz[nl + i - 1]; }
            else for (int k = 0; k < 3; k++) { u[k] = z[nl + 3*(i-1) + k]; du[k] = dz[nl + 3*(i-1) + k]; }
            dexp(u, du, a);
            qexp(u, e);
            rotmat(e, R);
            const double *w = D->dw + 3*i;
            for (int k = 0; k < 3; k++) dw_out[3*i + k] = a[k] + R[3*k]*w[0] + R[3*k+1]*w[1] + R[3*k+2]*w[2];
            qmul(e, S->qn + 4*i, q);
        }
        rotmat(q, R);
        t[0] = R[0]; t[1] = R[3]; t[2] = R[6];
        cross(dw_out + 3*i, t, dt);
        for (int k = 0; k < 3; k++)
            dY_out[3*i + k] = i == 0 ? 0 : dY_out[3*(i-1) + k] + 0.5*F->dL*(prev[k] + dt[k]);
        memcpy(prev, dt, sizeof prev);
    }
}

/* step_tangent(params, problem, direction, z, J, piv, rtol, maxit, dz_out, dw_out, dY_out) -> (status,
 * iterations, relative residual): the derivative dz of the step's solution z along `direction`
 * (attributes dw (N x 3 lab rotations of qn), du, dY, dYprev, ddt), by GMRES on R_z dz = -R_x direction
 * preconditioned by the step's factorisation, products by central differences of the residual
 * (residual_derivative); and the tangent of the new state, dw_out (N x 3) and dY_out (N x 3). Status 0:
 * converged to rtol; 1: not within maxit products. */
static PyObject *py_step_tangent(PyObject *self, PyObject *args)
{
    PyObject *po, *problem, *dir, *zo, *jo, *pvo, *dzo, *dwo, *dyo;
    double rtol;
    int maxit;
    if (!PyArg_ParseTuple(args, "OOOOOOdiOOO", &po, &problem, &dir, &zo, &jo, &pvo, &rtol, &maxit, &dzo, &dwo, &dyo))
        return NULL;
    const fil_t *F = params_of(po);
    if (!F) return NULL;
    if (maxit < 1 || !(rtol > 0)) {
        PyErr_SetString(PyExc_ValueError, "step_tangent: maxit >= 1 and rtol > 0 are needed");
        return NULL;
    }
    step_t S;
    step_buffers hb;
    if (read_step(problem, F, &S, &hb)) return NULL;
    Py_buffer zb = {0}, jb = {0}, pb = {0}, db = {0}, wb = {0}, ub = {0}, yb = {0}, ypb = {0}, wob = {0},
              yob = {0};
    PyObject *ret = NULL;
    step_dir_t D;
    int status, iters = 0;
    double relres = 0;
    if (attr_double(dir, "ddt", &D.ddt) || attr_buf(dir, "dw", &wb, 3*F->N, 0)
        || attr_buf(dir, "du", &ub, F->nu, 0) || attr_buf(dir, "dY", &yb, 3*F->N, 0)
        || attr_buf(dir, "dYprev", &ypb, 3*F->N, 0)
        || get_buf(zo, &zb, F->n, 0, "z") || get_buf(jo, &jb, (Py_ssize_t)F->n*F->n, 0, "J")
        || get_pivots(pvo, &pb, F->n, 0) || get_buf(dzo, &db, F->n, 1, "dz_out")
        || get_buf(dwo, &wob, 3*F->N, 1, "dw_out") || get_buf(dyo, &yob, 3*F->N, 1, "dY_out"))
        goto done;
    if (!valid_pivots(pb.buf, F->n)) {
        PyErr_SetString(PyExc_ValueError, "piv: not the pivots of a factorisation (step_factor gives them)");
        goto done;
    }
    D.dw = wb.buf; D.du = ub.buf; D.dY = yb.buf; D.dYprev = ypb.buf;
    Py_BEGIN_ALLOW_THREADS
    status = tangent_solve(&S, &D, zb.buf, jb.buf, pb.buf, rtol, maxit, db.buf, &iters, &relres);
    if (status == 0) tangent_state(&S, &D, zb.buf, db.buf, wob.buf, yob.buf);
    Py_END_ALLOW_THREADS
    ret = status == -2 ? PyErr_NoMemory() : Py_BuildValue("iid", status, iters, relres);
done:
    release_step(&hb); rel(&zb); rel(&jb); rel(&pb); rel(&db); rel(&wb); rel(&ub); rel(&yb); rel(&ypb);
    rel(&wob); rel(&yob);
    return ret;
}

static PyMethodDef methods[] = {
    {"grand_mobility", py_grand_mobility, METH_VARARGS,
     "grand_mobility(n, positions, a, eta, model, out): fill the 6n x 6n mobility of model "
     "(a name in params.MODELS)."},
    {"params", py_params, METH_O,
     "params(filament_params): the FilamentParams as the core holds it (read by name), "
     "for the functions below."},
    {"velocities", py_velocities, METH_VARARGS,
     "velocities(params, q, extra_force|None, U_out, lam_out): constrained velocities."},
    {"step_factor", py_step_factor, METH_VARARGS,
     "step_factor(params, problem, z, J, piv) -> status: factor the step's approximate Jacobian at z."},
    {"step_solve", py_step_solve, METH_VARARGS,
     "step_solve(params, problem, z, J, piv, tol, maxit, q_out, Y_out) -> (status, iterations, |R|): "
     "solve the step by Broyden from z."},
    {"step_residual", py_step_residual, METH_VARARGS,
     "step_residual(params, problem, z, R_out): the step's residual at z."},
    {"step_tangent", py_step_tangent, METH_VARARGS,
     "step_tangent(params, problem, direction, z, J, piv, rtol, maxit, dz_out, dw_out, dY_out) -> (status, "
     "iterations, relative residual): the derivative of the step's solution and new state along a "
     "direction of its inputs."},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef moddef = {PyModuleDef_HEAD_INIT, "_core", "fila_petsc compiled core", -1, methods};

PyMODINIT_FUNC PyInit__core(void) { return PyModule_Create(&moddef); }
