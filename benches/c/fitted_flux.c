/* The dry model's fitted-flux finite volumes (src/discretise/mod.rs) integrated by CVODE
 * with SUNDIALS' own serial vector, band matrix and band LU: the C program that
 * benches/rust_modules.rs and benches/work_precision.rs time grainsort against, linked once
 * against Debian's library and once against the -O2 build of benches/c/build-sundials.sh.
 *
 * Usage: fitted_flux FILE REPEATS. FILE, written by benches/common/mod.rs, holds
 *   n rtol atol tstop nout, then 2A and A tanh(Delta) per interior face (n-1 each),
 *   the cell weights W (n), X(0) (n) and the output times (nout).
 * Integrates to tstop with the same outputs, projection and Jacobian as grainsort's
 * bdf-band (but no event functions), and prints
 *   steps fastest-seconds rhs-evals jacobian-evals lu-setups cpu-seconds
 * (the CPU time of the fastest run), then X(tstop) on one line, then one line per output
 * time reached, `t X(t)`.
 *
 * For the step-count study of benches/equal_error.rs, environment variables change CVODE's
 * settings from grainsort's: FF_MAXORD (CVodeSetMaxOrd), FF_MAXSTEP (CVodeSetMaxStep),
 * FF_NLSCOEF (CVodeSetNonlinConvCoef), FF_LSETUP (CVodeSetLSetupFrequency), FF_JACFREQ
 * (CVodeSetJacEvalFrequency), FF_MAXNLITERS (CVodeSetMaxNonlinIters), FF_ETAMAX
 * (CVodeSetEtaMax), and FF_MAXNORM=1 the weights sqrt(N)/(rtol|y| + atol) of grainsort's
 * `solver.norm = "max"`. */
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <stdio.h>
#include <stdlib.h>
#include <sunlinsol/sunlinsol_band.h>
#include <sunmatrix/sunmatrix_band.h>
#include <math.h>
#include <time.h>

typedef struct {
  int n, nout;
  double rtol, atol, tstop;
  double *fa, *ft, *w, *inv_w, *x0, *tout;
  /* The output times reached and X there (nout rows of n), and how many rows are filled. */
  double *ts, *xs;
  int nxs;
} Data;

static double *read_array(FILE *f, int n) {
  double *a = malloc(sizeof(double) * (n > 0 ? n : 1));
  for (int i = 0; i < n; i++)
    if (fscanf(f, "%lf", &a[i]) != 1) { fprintf(stderr, "short input\n"); exit(2); }
  return a;
}

static double flux(const Data *d, int f, double xl, double xr) {
  return -d->fa[f] * (xr - xl) - d->ft[f] * (1.0 - 4.0 * xl * xr);
}

static int rhs(realtype t, N_Vector y, N_Vector ydot, void *user) {
  const Data *d = user;
  const double *x = N_VGetArrayPointer(y);
  double *dx = N_VGetArrayPointer(ydot), below = 0.0, check = 0.0;
  int n = d->n;
  for (int i = 0; i < n - 1; i++) {
    double above = flux(d, i, x[i], x[i + 1]);
    dx[i] = (below - above) * d->inv_w[i];
    check += dx[i];
    below = above;
  }
  dx[n - 1] = below * d->inv_w[n - 1];
  check += dx[n - 1];
  return check - check == 0.0 ? 0 : 1; /* NaN or infinity: recoverable */
}

static int jac(realtype t, N_Vector y, N_Vector fy, SUNMatrix J, void *user, N_Vector t1,
               N_Vector t2, N_Vector t3) {
  const Data *d = user;
  const double *x = N_VGetArrayPointer(y);
  int n = d->n;
  for (int i = 0; i < n; i++) {
    double diag = 0.0;
    if (i > 0) {
      int f = i - 1;
      double d_right = -d->fa[f] + 4.0 * d->ft[f] * x[i - 1];
      double d_left = d->fa[f] + 4.0 * d->ft[f] * x[i];
      diag += d_right;
      SM_ELEMENT_B(J, i, i - 1) = d_left * d->inv_w[i];
    }
    if (i + 1 < n) {
      int f = i;
      double d_left = d->fa[f] + 4.0 * d->ft[f] * x[i + 1];
      double d_right = -d->fa[f] + 4.0 * d->ft[f] * x[i];
      diag -= d_left;
      SM_ELEMENT_B(J, i, i + 1) = -d_right * d->inv_w[i];
    }
    SM_ELEMENT_B(J, i, i) = diag * d->inv_w[i];
  }
  return 0;
}

/* FiniteVolume::place_near: adds mass (removes it, if negative) to the cells nearest cell i
 * with room before the bound, at most LOCAL_REACH cells away; returns what is left. */
#define LOCAL_REACH 32
static double place_near(const Data *d, double *x, int i, double mass) {
  double bound = mass > 0.0 ? 0.5 : -0.5;
  for (int k = 1; k <= LOCAL_REACH; k++) {
    int js[2] = {i - k, i + k};
    for (int s = 0; s < 2; s++) {
      int j = js[s];
      if (j < 0 || j >= d->n) continue;
      double room = d->w[j] * (bound - x[j]);
      if (room * (mass > 0.0 ? 1.0 : -1.0) <= 0.0) continue;
      if (fabs(mass) <= fabs(room)) {
        x[j] += mass * d->inv_w[j];
        return 0.0;
      }
      x[j] = bound;
      mass -= room;
    }
    if (k >= i && i + k + 1 >= d->n) break;
  }
  return mass;
}

/* FiniteVolume::project_bounds: clip to [-1/2, 1/2], the clipped mass to the nearest cells
 * with room, and what they cannot take shared over the layer in proportion to the room. */
static int project(realtype t, N_Vector ycur, N_Vector corr, realtype eps, N_Vector err, void *user) {
  const Data *d = user;
  const double *y = N_VGetArrayPointer(ycur);
  double *x = N_VGetArrayPointer(corr), unplaced = 0.0, capacity = 0.0;
  int n = d->n, outside = 0;
  for (int i = 0; i < n; i++) {
    x[i] = y[i];
    outside |= y[i] > 0.5 || y[i] < -0.5;
  }
  if (!outside) {
    for (int i = 0; i < n; i++) x[i] = 0.0;
    return 0;
  }
  for (int i = 0; i < n; i++) {
    double c = x[i] < -0.5 ? -0.5 : (x[i] > 0.5 ? 0.5 : x[i]);
    if (c != x[i]) {
      double excess = d->w[i] * (x[i] - c);
      x[i] = c;
      unplaced += place_near(d, x, i, excess);
    }
  }
  if (unplaced != 0.0) {
    for (int i = 0; i < n; i++) capacity += d->w[i] * (unplaced > 0.0 ? 0.5 - x[i] : x[i] + 0.5);
    if (capacity > 0.0) {
      double scale = unplaced / capacity;
      for (int i = 0; i < n; i++) x[i] += scale * (unplaced > 0.0 ? 0.5 - x[i] : x[i] + 0.5);
    }
  }
  for (int i = 0; i < n; i++) x[i] -= y[i];
  return 0;
}

/* The value of environment variable `name`, or `fallback`. */
static double setting(const char *name, double fallback) {
  const char *v = getenv(name);
  return v && *v ? atof(v) : fallback;
}

/* grainsort's max norm: the RMS test with weights sqrt(N)/(rtol|y_i| + atol). */
static int max_norm_weights(N_Vector y, N_Vector w, void *user) {
  const Data *d = user;
  const double *x = N_VGetArrayPointer(y);
  double *wt = N_VGetArrayPointer(w), scale = sqrt((double)d->n);
  for (int i = 0; i < d->n; i++) wt[i] = scale / (d->rtol * fabs(x[i]) + d->atol);
  return 0;
}

#define CHECK(call)                                                     \
  do {                                                                  \
    if ((call) < 0) { fprintf(stderr, "%s failed\n", #call); exit(1); } \
  } while (0)

typedef struct {
  long steps, nfe, nje, nsetups;
} Counters;

/* One whole run; X(tstop) into x. */
static Counters run(Data *d, double *x) {
  SUNContext ctx;
  CHECK(SUNContext_Create(NULL, &ctx));
  N_Vector y = N_VNew_Serial(d->n, ctx);
  for (int i = 0; i < d->n; i++) NV_Ith_S(y, i) = d->x0[i];
  void *mem = CVodeCreate(CV_BDF, ctx);
  SUNMatrix A = SUNBandMatrix(d->n, 1, 1, ctx);
  SUNLinearSolver LS = SUNLinSol_Band(y, A, ctx);
  if (!y || !mem || !A || !LS) { fprintf(stderr, "allocation failed\n"); exit(1); }
  CHECK(CVodeInit(mem, rhs, 0.0, y));
  if (setting("FF_MAXNORM", 0.0) != 0.0)
    CHECK(CVodeWFtolerances(mem, max_norm_weights));
  else
    CHECK(CVodeSStolerances(mem, d->rtol, d->atol));
  CHECK(CVodeSetUserData(mem, d));
  CHECK(CVodeSetMaxOrd(mem, (int)setting("FF_MAXORD", 5)));
  CHECK(CVodeSetMaxStep(mem, setting("FF_MAXSTEP", 0.0)));
  CHECK(CVodeSetNonlinConvCoef(mem, setting("FF_NLSCOEF", 0.1)));
  CHECK(CVodeSetLSetupFrequency(mem, (long)setting("FF_LSETUP", 20)));
  CHECK(CVodeSetMaxNonlinIters(mem, (int)setting("FF_MAXNLITERS", 3)));
  CHECK(CVodeSetEtaMax(mem, setting("FF_ETAMAX", 10.0)));
  CHECK(CVodeSetStabLimDet(mem, 0));
  CHECK(CVodeSetMaxNumSteps(mem, 1000000));
  CHECK(CVodeSetLinearSolver(mem, LS, A));
  CHECK(CVodeSetJacFn(mem, jac));
  /* grainsort's default solver.jacobian_steps, DEFAULT_JACOBIAN_STEPS in src/solver/mod.rs. */
  CHECK(CVodeSetJacEvalFrequency(mem, (long)setting("FF_JACFREQ", 1)));
  CHECK(CVodeSetProjFn(mem, project));
  CHECK(CVodeSetProjErrEst(mem, 0));
  /* The same touts as grainsort. The first sets CVODE's initial step, and so does a stop
   * time set before it: the stop time, which ends the run where grainsort's event did, is
   * set after the first step. A run that ends at its last tout needs none: like grainsort's,
   * it then steps past tstop and interpolates. */
  double t = 0.0;
  int k = 0;
  while (k < d->nout && d->tout[k] <= 0.0) k++;
  if (k < d->nout) {
    CHECK(CVode(mem, d->tout[k], y, &t, CV_ONE_STEP));
    if (d->tstop < d->tout[d->nout - 1]) CHECK(CVodeSetStopTime(mem, d->tstop));
  }
  d->nxs = 0;
  for (; k < d->nout && t < d->tstop; k++) {
    if (d->tout[k] <= t) continue;
    CHECK(CVode(mem, d->tout[k], y, &t, CV_NORMAL));
    for (int i = 0; i < d->n; i++) d->xs[(long)d->nxs * d->n + i] = NV_Ith_S(y, i);
    d->ts[d->nxs] = t;
    d->nxs++;
  }
  Counters c;
  long nfels = 0;
  CHECK(CVodeGetNumSteps(mem, &c.steps));
  CHECK(CVodeGetNumRhsEvals(mem, &c.nfe));
  CHECK(CVodeGetNumLinRhsEvals(mem, &nfels));
  CHECK(CVodeGetNumJacEvals(mem, &c.nje));
  CHECK(CVodeGetNumLinSolvSetups(mem, &c.nsetups));
  c.nfe += nfels;
  for (int i = 0; i < d->n; i++) x[i] = NV_Ith_S(y, i);
  CVodeFree(&mem);
  SUNLinSolFree(LS);
  SUNMatDestroy(A);
  N_VDestroy(y);
  SUNContext_Free(&ctx);
  return c;
}

int main(int argc, char **argv) {
  if (argc != 3) { fprintf(stderr, "usage: %s FILE REPEATS\n", argv[0]); return 2; }
  FILE *f = fopen(argv[1], "r");
  Data d;
  if (!f || fscanf(f, "%d %lf %lf %lf %d", &d.n, &d.rtol, &d.atol, &d.tstop, &d.nout) != 5) {
    fprintf(stderr, "cannot read %s\n", argv[1]);
    return 2;
  }
  d.fa = read_array(f, d.n - 1);
  d.ft = read_array(f, d.n - 1);
  d.w = read_array(f, d.n);
  d.x0 = read_array(f, d.n);
  d.tout = read_array(f, d.nout);
  fclose(f);
  d.inv_w = malloc(sizeof(double) * d.n);
  d.ts = malloc(sizeof(double) * (d.nout > 0 ? d.nout : 1));
  d.xs = malloc(sizeof(double) * d.n * (d.nout > 0 ? d.nout : 1));
  for (int i = 0; i < d.n; i++) d.inv_w[i] = 1.0 / d.w[i];
  int repeats = atoi(argv[2]);
  if (repeats < 1) repeats = 1;
  double best = 0.0, best_cpu = 0.0, *x = malloc(sizeof(double) * d.n);
  Counters c;
  for (int r = 0; r < repeats; r++) {
    struct timespec a, b, ca, cb;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ca);
    clock_gettime(CLOCK_MONOTONIC, &a);
    c = run(&d, x);
    clock_gettime(CLOCK_MONOTONIC, &b);
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &cb);
    double seconds = (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec);
    if (r == 0 || seconds < best) {
      best = seconds;
      best_cpu = (cb.tv_sec - ca.tv_sec) + 1e-9 * (cb.tv_nsec - ca.tv_nsec);
    }
  }
  printf("%ld %.9e %ld %ld %ld %.9e\n", c.steps, best, c.nfe, c.nje, c.nsetups, best_cpu);
  for (int i = 0; i < d.n; i++) printf("%.17e%c", x[i], i + 1 < d.n ? ' ' : '\n');
  for (int k = 0; k < d.nxs; k++) {
    printf("%.17e", d.ts[k]);
    for (int i = 0; i < d.n; i++) printf(" %.17e", d.xs[(long)k * d.n + i]);
    printf("\n");
  }
  return 0;
}
