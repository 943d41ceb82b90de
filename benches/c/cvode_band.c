/* The wrapper-overhead peer of the work-precision benchmark: Debian's CVODE (SUNDIALS 6)
 * driven directly from C on grainsort's finite-volume discretisation, BDF with the band
 * matrix, band LU and the analytic tridiagonal Jacobian, as grainsort's `bdf-band`.
 *
 * Input (stdin, whitespace-separated): n rtol atol tend nout, then 1/W_i (n values),
 * 2A per face (n-1), A tanh(Delta) per face (n-1) and X(0) (n), as written by the bench
 * from FiniteVolume. Output (stdout): steps rhs_evals jac_evals lu wall_seconds, then X(tend).
 * Outputs are at tend*k/nout, k = 1..nout. Build: see benches/work_precision.rs. */
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_band.h>
#include <sunmatrix/sunmatrix_band.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

typedef struct {
  long n;
  double *inv_w, *a, *t;
} Data;

static int rhs(realtype tau, N_Vector y, N_Vector ydot, void *user) {
  const Data *d = user;
  const double *x = N_VGetArrayPointer(y);
  double *dx = N_VGetArrayPointer(ydot);
  double below = 0.0;
  for (long i = 0; i + 1 < d->n; i++) {
    double above = -d->a[i] * (x[i + 1] - x[i]) - d->t[i] * (1.0 - 4.0 * x[i] * x[i + 1]);
    dx[i] = (below - above) * d->inv_w[i];
    below = above;
  }
  dx[d->n - 1] = below * d->inv_w[d->n - 1];
  return 0;
}

static int jac(realtype tau, N_Vector y, N_Vector fy, SUNMatrix J, void *user, N_Vector t1, N_Vector t2,
               N_Vector t3) {
  const Data *d = user;
  const double *x = N_VGetArrayPointer(y);
  for (long i = 0; i < d->n; i++) {
    double diag = 0.0;
    if (i > 0) {
      long f = i - 1;
      diag += -d->a[f] + 4.0 * d->t[f] * x[i - 1];
      SM_ELEMENT_B(J, i, i - 1) = (d->a[f] + 4.0 * d->t[f] * x[i]) * d->inv_w[i];
    }
    if (i + 1 < d->n) {
      long f = i;
      diag -= d->a[f] + 4.0 * d->t[f] * x[i + 1];
      SM_ELEMENT_B(J, i, i + 1) = -(-d->a[f] + 4.0 * d->t[f] * x[i]) * d->inv_w[i];
    }
    SM_ELEMENT_B(J, i, i) = diag * d->inv_w[i];
  }
  return 0;
}

static double *read_values(long count) {
  double *v = malloc(count * sizeof(double));
  for (long i = 0; i < count; i++)
    if (!v || scanf("%lf", &v[i]) != 1) {
      fprintf(stderr, "cvode_band: short input\n");
      exit(2);
    }
  return v;
}

#define CHECK(call)                                                                               \
  do {                                                                                            \
    if ((call) < 0) {                                                                             \
      fprintf(stderr, "cvode_band: %s failed\n", #call);                                          \
      return 1;                                                                                   \
    }                                                                                             \
  } while (0)

int main(void) {
  Data d;
  double rtol, atol, tend;
  long nout;
  if (scanf("%ld %lf %lf %lf %ld", &d.n, &rtol, &atol, &tend, &nout) != 5) {
    fprintf(stderr, "cvode_band: bad header\n");
    return 2;
  }
  d.inv_w = read_values(d.n);
  d.a = read_values(d.n - 1);
  d.t = read_values(d.n - 1);
  double *x0 = read_values(d.n);

  struct timespec start, end;
  clock_gettime(CLOCK_MONOTONIC, &start);
  SUNContext ctx;
  CHECK(SUNContext_Create(NULL, &ctx));
  N_Vector y = N_VNew_Serial(d.n, ctx);
  for (long i = 0; i < d.n; i++) NV_Ith_S(y, i) = x0[i];
  void *mem = CVodeCreate(CV_BDF, ctx);
  CHECK(CVodeInit(mem, rhs, 0.0, y));
  CHECK(CVodeSStolerances(mem, rtol, atol));
  CHECK(CVodeSetUserData(mem, &d));
  CHECK(CVodeSetMaxNumSteps(mem, 1000000));
  SUNMatrix A = SUNBandMatrix(d.n, 1, 1, ctx);
  SUNLinearSolver ls = SUNLinSol_Band(y, A, ctx);
  CHECK(CVodeSetLinearSolver(mem, ls, A));
  CHECK(CVodeSetJacFn(mem, jac));
  double tau = 0.0;
  for (long k = 1; k <= nout; k++) {
    double tout = k == nout ? tend : tend * (double)k / (double)nout;
    CHECK(CVode(mem, tout, y, &tau, CV_NORMAL));
  }
  clock_gettime(CLOCK_MONOTONIC, &end);
  long steps, nfe, nje, nsetups, nfels;
  CVodeGetNumSteps(mem, &steps);
  CVodeGetNumRhsEvals(mem, &nfe);
  CVodeGetNumJacEvals(mem, &nje);
  CVodeGetNumLinSolvSetups(mem, &nsetups);
  CVodeGetNumLinRhsEvals(mem, &nfels);
  double wall = (end.tv_sec - start.tv_sec) + 1e-9 * (end.tv_nsec - start.tv_nsec);
  printf("%ld %ld %ld %ld %.9e\n", steps, nfe + nfels, nje, nsetups, wall);
  for (long i = 0; i < d.n; i++) printf("%.17e\n", NV_Ith_S(y, i));
  CVodeFree(&mem);
  SUNLinSolFree(ls);
  SUNMatDestroy(A);
  N_VDestroy(y);
  SUNContext_Free(&ctx);
  return 0;
}
