/* Small dense symmetric eigenproblems in bulk: see rctcert/native/kernels.py for the method,
   its accuracy and the Python side. Compiled once per machine by rctcert.native.build. */
#include <math.h>
#include <float.h>
#include <string.h>

#define NMAX 21
#define MAXIT 60
#define LAGUERRE_MAXIT 16

/* Tests set this to check the QL path on its own. */
static int force_ql = 0;
void rct_set_force_ql(int flag) { force_ql = flag; }

/* Power-of-two exponent e with max|x| * 2^-e in [1/2, 1); -1 for a zero or non-finite max. */
static int scale_exponent(double mx, int *ex) {
  if (mx == 0.0 || !(mx <= DBL_MAX)) { *ex = 0; return mx == 0.0 ? 0 : -1; }
  frexp(mx, ex);
  return 1;
}

/* Householder reduction of the symmetric s (n x n, row-major, lower triangle read and
   destroyed) to tridiagonal form: diagonal d[0..n-1], off-diagonal e[0..n-2] (e[i] couples
   i and i+1), e[n-1] = 0. */
static void tridiagonalise(double *s, int n, double *d, double *e) {
  double v[NMAX], p[NMAX];
  int k, i, j;
  for (k = 0; k < n - 2; ++k) {
    const int m = n - k - 1;
    double x0 = s[(k + 1) * n + k], sigma = 0.0, r, alpha, tau, kk;
    d[k] = s[k * n + k];
    for (i = 1; i < m; ++i) {
      v[i] = s[(k + 1 + i) * n + k];
      sigma += v[i] * v[i];
    }
    if (sigma == 0.0) { e[k] = x0; continue; }  /* column already reduced */
    r = sqrt(x0 * x0 + sigma);
    alpha = x0 > 0.0 ? -r : r;                /* x -> alpha e_1, no cancellation in v_0 */
    v[0] = x0 - alpha;
    tau = 1.0 / (r * (r + fabs(x0)));         /* 2 / (v'v) */
    e[k] = alpha;
    /* p = tau B v on the trailing block B = s[k+1.., k+1..] (lower triangle). */
    for (i = 0; i < m; ++i) p[i] = 0.0;
    for (i = 0; i < m; ++i) {
      const double *row = s + (k + 1 + i) * n + (k + 1);
      double acc = 0.0;
      for (j = 0; j < i; ++j) {
        acc += row[j] * v[j];
        p[j] += row[j] * v[i];
      }
      p[i] += acc + row[i] * v[i];
    }
    kk = 0.0;
    for (i = 0; i < m; ++i) { p[i] *= tau; kk += v[i] * p[i]; }
    kk *= 0.5 * tau;
    for (i = 0; i < m; ++i) p[i] -= kk * v[i];   /* w = p - (tau/2)(v'p) v */
    for (i = 0; i < m; ++i) {                    /* B -= v w' + w v' */
      double *row = s + (k + 1 + i) * n + (k + 1);
      for (j = 0; j <= i; ++j) row[j] -= v[i] * p[j] + p[i] * v[j];
    }
  }
  if (n >= 2) {
    d[n - 2] = s[(n - 2) * n + (n - 2)];
    e[n - 2] = s[(n - 1) * n + (n - 2)];
  }
  d[n - 1] = s[(n - 1) * n + (n - 1)];
  e[n - 1] = 0.0;
}

/* Eigenvalues of the symmetric tridiagonal (d, e) by implicit QL with Wilkinson shifts,
   overwriting d (unsorted). Off-diagonals below eps * max_i(|d_i| + |e_i|) are deflated.
   Returns 0, or 1 when an eigenvalue needed more than MAXIT iterations (non-finite input). */
static int tridiagonal_eigenvalues(double *d, double *e, int n) {
  double tnorm = 0.0, thresh;
  int l, m, i, iter;
  for (i = 0; i < n; ++i) {
    const double t = fabs(d[i]) + fabs(e[i]);
    if (t > tnorm || t != t) tnorm = t;  /* a NaN sticks */
  }
  thresh = DBL_EPSILON * tnorm;
  for (l = 0; l < n; ++l) {
    iter = 0;
    for (;;) {
      double g, r, s, c, p, f, b;
      for (m = l; m < n - 1; ++m)
        if (fabs(e[m]) <= thresh) break;
      if (m == l) break;
      if (++iter > MAXIT) return 1;
      g = (d[l + 1] - d[l]) / (2.0 * e[l]);
      r = sqrt(g * g + 1.0);
      g = d[m] - d[l] + e[l] / (g + (g >= 0.0 ? r : -r));
      s = c = 1.0;
      p = 0.0;
      for (i = m - 1; i >= l; --i) {
        f = s * e[i];
        b = c * e[i];
        r = sqrt(f * f + g * g);
        e[i + 1] = r;
        if (r == 0.0) { d[i + 1] -= p; e[m] = 0.0; break; }
        s = f / r;
        c = g / r;
        g = d[i + 1] - p;
        r = (d[i] - g) * s + 2.0 * c * b;
        p = s * r;
        d[i + 1] = g + p;
        g = c * r - b;
      }
      if (r == 0.0 && i >= l) continue;
      d[l] -= p;
      e[l] = g;
      e[m] = 0.0;
    }
  }
  return 0;
}

/* Largest eigenvalue of the unreduced symmetric tridiagonal block (d, e2 = squared
   off-diagonals, size m) by Laguerre's method from the Gershgorin bound `x`. For a
   polynomial with only real roots, Laguerre's iteration started above the largest root
   decreases monotonically to it, cubically for a simple root (linearly, ratio <= 1/2, in a
   cluster). The characteristic polynomial and its two derivatives come from the
   three-term recurrence (no division; T is scaled, so for m <= 16 nothing overflows).
   Stops when a step is below tol. Returns 0, or 1 without convergence. */
static int laguerre_top(const double *d, const double *e2, int m, double x, double tol,
                        double *out) {
  int it, i;
  if (m == 1) { *out = d[0]; return 0; }
  for (it = 0; it < LAGUERRE_MAXIT; ++it) {
    double p = d[0] - x, p1 = -1.0, p2 = 0.0, q = 1.0, q1 = 0.0, q2 = 0.0;
    double inv, g, h, disc, den, step;
    for (i = 1; i < m; ++i) {
      const double a = d[i] - x, b = e2[i - 1];
      const double np = a * p - b * q, np1 = a * p1 - p - b * q1,
                   np2 = a * p2 - 2.0 * p1 - b * q2;
      q = p; q1 = p1; q2 = p2;
      p = np; p1 = np1; p2 = np2;
    }
    if (p == 0.0) break;                      /* x is an eigenvalue: the largest */
    inv = 1.0 / p;
    g = p1 * inv;                             /* sum 1/(x - l_k) */
    h = g * g - p2 * inv;                     /* sum 1/(x - l_k)^2 */
    disc = (m - 1) * (m * h - g * g);
    disc = sqrt(disc > 0.0 ? disc : 0.0);
    den = g >= 0.0 ? g + disc : g - disc;     /* the larger |denominator|: nearest root */
    step = m / den;
    if (!(fabs(step) <= DBL_MAX)) return 1;  /* not finite */
    x -= step;
    if (fabs(step) <= tol) break;
  }
  if (it == LAGUERRE_MAXIT) return 1;
  *out = x;
  return 0;
}

/* Largest eigenvalue of the tridiagonal (d, e) (e[n-1] = 0): off-diagonals below
   n * eps * ||T|| are deflated (each an absolute perturbation of at most that; it splits
   exactly repeated eigenvalues apart, which Laguerre would approach only linearly), then
   each block whose Gershgorin bound exceeds the best value so far goes to laguerre_top. */
static int tridiagonal_top(const double *d, const double *e, int n, double *out) {
  double e2[NMAX], tnorm = 0.0, thresh, best = -HUGE_VAL;
  int i, lo;
  for (i = 0; i < n; ++i) {
    const double t = fabs(d[i]) + fabs(e[i]) + (i > 0 ? fabs(e[i - 1]) : 0.0);
    if (t > tnorm || t != t) tnorm = t;   /* a NaN sticks */
  }
  if (!(tnorm <= DBL_MAX)) return 1;
  thresh = n * DBL_EPSILON * tnorm;
  for (i = 0; i < n; ++i) e2[i] = fabs(e[i]) <= thresh ? 0.0 : e[i] * e[i];
  for (lo = 0; lo < n;) {
    double bound = -HUGE_VAL, top;
    int hi = lo;
    while (hi < n - 1 && e2[hi] != 0.0) ++hi;      /* block lo..hi */
    for (i = lo; i <= hi; ++i) {
      const double t = d[i] + (i < hi ? fabs(e[i]) : 0.0) + (i > lo ? fabs(e[i - 1]) : 0.0);
      if (t > bound) bound = t;
    }
    if (bound > best) {
      if (laguerre_top(d + lo, e2 + lo, hi - lo + 1, bound, DBL_EPSILON * tnorm, &top))
        return 1;
      if (top > best) best = top;
    }
    lo = hi + 1;
  }
  *out = best;
  return 0;
}

/* Smallest (want & 1) and largest (want & 2) eigenvalue of the symmetric s (lower
   triangle, scaled, destroyed): Laguerre on the tridiagonal form, implicit QL if that
   fails to converge. */
static int extremes(double *s, int n, int want, double *lo, double *hi) {
  double d[NMAX], e[NMAX], dn[NMAX];
  int i;
  tridiagonalise(s, n, d, e);
  if (force_ql) goto full;
  if (want & 2) {
    if (tridiagonal_top(d, e, n, hi)) goto full;
  }
  if (want & 1) {
    for (i = 0; i < n; ++i) dn[i] = -d[i];
    if (tridiagonal_top(dn, e, n, lo)) goto full;
    *lo = -*lo;
  }
  return 0;
full:
  if (tridiagonal_eigenvalues(d, e, n)) return 1;
  *lo = *hi = d[0];
  for (i = 1; i < n; ++i) {
    if (d[i] < *lo) *lo = d[i];
    if (d[i] > *hi) *hi = d[i];
  }
  return 0;
}

/* a = sum_j v_j g[:, :, j] for one n x n x n block g (row-major, j fastest). */
static void contract(const double *g, const double *v, int n, double *a) {
  int t, j;
  for (t = 0; t < n * n; ++t) {
    const double *row = g + t * n;
    double acc = 0.0;
    for (j = 0; j < n; ++j) acc += row[j] * v[j];
    a[t] = acc;
  }
}

static double max_abs(const double *a, int count) {
  double mx = 0.0;
  int t;
  for (t = 0; t < count; ++t) {
    const double x = fabs(a[t]);
    if (x > mx || x != x) mx = x;  /* a NaN sticks */
  }
  return mx;
}

/* out[b, p] = || sum_j v[p, j] gamma[b, :, :, j] ||_2. Returns the number of failures. */
long rct_vertex_spectral_norms(const double *gamma, const double *v, double *out,
                               long nb, long np, long n_) {
  const int n = (int)n_;
  double a[NMAX * NMAX], s[NMAX * NMAX];
  long b, q, failed = 0;
  for (b = 0; b < nb; ++b) {
    const double *g = gamma + b * n * n * n;
    for (q = 0; q < np; ++q) {
      double lo, hi, scale;
      int i, l, r, ex, st;
      contract(g, v + q * n, n, a);
      st = scale_exponent(max_abs(a, n * n), &ex);
      if (st <= 0) { out[b * np + q] = 0.0; failed += st < 0; continue; }
      scale = ldexp(1.0, -ex);
      for (i = 0; i < n * n; ++i) a[i] *= scale;
      for (i = 0; i < n; ++i)            /* s = a'a, lower triangle */
        for (l = 0; l <= i; ++l) {
          double acc = 0.0;
          for (r = 0; r < n; ++r) acc += a[r * n + i] * a[r * n + l];
          s[i * n + l] = acc;
        }
      if (extremes(s, n, 2, &lo, &hi)) { failed += 1; continue; }
      out[b * np + q] = ldexp(sqrt(hi > 0.0 ? hi : 0.0), ex);
    }
  }
  return failed;
}

/* Smallest and largest eigenvalue of each symmetric a[b] (lower triangle read). */
long rct_sym_eig_extremes(const double *a, double *lmin, double *lmax, long nb, long n_) {
  const int n = (int)n_;
  double s[NMAX * NMAX];
  long b, failed = 0;
  for (b = 0; b < nb; ++b) {
    const double *ab = a + b * n * n;
    double mx = 0.0, scale, lo, hi;
    int i, l, ex, st;
    for (i = 0; i < n; ++i)
      for (l = 0; l <= i; ++l) {
        const double x = fabs(ab[i * n + l]);
        if (x > mx || x != x) mx = x;  /* a NaN sticks */
      }
    st = scale_exponent(mx, &ex);
    if (st <= 0) { lmin[b] = lmax[b] = 0.0; failed += st < 0; continue; }
    scale = ldexp(1.0, -ex);
    for (i = 0; i < n; ++i)
      for (l = 0; l <= i; ++l) s[i * n + l] = ab[i * n + l] * scale;
    if (extremes(s, n, 3, &lo, &hi)) { failed += 1; continue; }
    lmin[b] = ldexp(lo, ex);
    lmax[b] = ldexp(hi, ex);
  }
  return failed;
}

/* out[b, p] = max |eig(sym(sum_j v[p, j] d[b, :, :, j]))|, sym(x) = (x + x') / 2. */
long rct_vertex_sym_abs_max(const double *dd, const double *v, double *out,
                            long nb, long np, long n_) {
  const int n = (int)n_;
  double a[NMAX * NMAX], s[NMAX * NMAX];
  long b, q, failed = 0;
  for (b = 0; b < nb; ++b) {
    const double *g = dd + b * n * n * n;
    for (q = 0; q < np; ++q) {
      double lo, hi, scale;
      int i, l, ex, st;
      contract(g, v + q * n, n, a);
      for (i = 0; i < n; ++i)
        for (l = 0; l <= i; ++l) s[i * n + l] = 0.5 * (a[i * n + l] + a[l * n + i]);
      {
        double mx = 0.0;
        for (i = 0; i < n; ++i)
          for (l = 0; l <= i; ++l) {
            const double x = fabs(s[i * n + l]);
            if (x > mx || x != x) mx = x;  /* a NaN sticks */
          }
        st = scale_exponent(mx, &ex);
      }
      if (st <= 0) { out[b * np + q] = 0.0; failed += st < 0; continue; }
      scale = ldexp(1.0, -ex);
      for (i = 0; i < n; ++i)
        for (l = 0; l <= i; ++l) s[i * n + l] *= scale;
      if (extremes(s, n, 3, &lo, &hi)) { failed += 1; continue; }
      out[b * np + q] = ldexp(fabs(lo) > fabs(hi) ? fabs(lo) : fabs(hi), ex);
    }
  }
  return failed;
}

/* Largest squared norm over the sign patterns of an affine vector family.

   For each entry b: out[b] = max over s in {+1,-1}^k of || x + sum_j s_j t_j ||^2 with
   t_j = r_j * d[b, j] (one rounding, as numpy's patterns @ dirs forms it), and arg[b] the
   index of the first maximising pattern in the order of rctcert.bounds.vertices
   .sign_patterns (bit k-1-j of the index set when s_j = -1).

   Each vertex's "direct" value is fl(sum_i v_i^2) with v_i = x_i + s_0 t_0i + s_1 t_1i + ...
   summed in that order, then the squares in order of i. out[b] is exactly the largest
   direct value (arg: the first pattern reaching it), whatever the walk below does, so it
   depends on nothing but the entry.

   The walk: the patterns in Gray-code order, one axpy (v += +-2 t_j, 2 t_j exact) per
   step, its squared norm (in any order) into work[]; then every pattern whose walked value
   lies within `margin` of the walked maximum is evaluated directly. With
   V_i = |x_i| + sum_j |t_ji|, W = sum_i V_i^2 and u = DBL_EPSILON / 2: after m steps
   |walked v_i - exact v_i| <= (k + m) u V_i (1 + o(1)), a direct v_i is within k u V_i,
   and a sum of n' squares (n' = n, or WALK_REG when the walk pads with zeros) adds
   n' u of W, so walked and direct values are within e_w = (2(k + m) + n') u W and
   e_d = (2k + n) u W (1 + o(1)) of the exact squared norm. The true maximiser of the
   direct values therefore trails the walked maximum by at most 2 (e_w + e_d) <=
   (8k + 4m + 4n') u W; margin = 8 (2k + m + n' + 1) u W is twice that (plus 16 n' times
   the smallest subnormal, for squares that underflow: additions of subnormals are
   exact, each product is off by at most half of it), so it is always re-evaluated.
   Directions with t_j = 0 are dropped first (they only duplicate vertices, and a
   duplicated maximum would be re-evaluated 2^(zeros) times).
   Returns the number of entries with non-finite data or W (their out and arg are unset;
   the Python side then computes the whole call in numpy). */
#define KMAX 30
#define WALK_REG 8   /* n <= WALK_REG: the walked vector lives in registers, zero-padded */

/* RCT_PORTABLE (tests only) builds the plain C of the #else branches below. */
#if (defined(__GNUC__) || defined(__clang__)) && !defined(RCT_PORTABLE)
#define CTZ(s) __builtin_ctzl((unsigned long)(s))
#else
static int CTZ(long s) { int b = 0; while (!((s >> b) & 1)) ++b; return b; }
#endif

/* Step s (>= 1) of the Gray walk: sets *g to the pattern it reaches, g(s) = s ^ (s >> 1),
   and returns the row of the step table to add (+2 t_j or -2 t_j for the direction j whose
   bit flipped; rows of `width` doubles, row 2j: +2 t_j, row 2j+1: -2 t_j). */
static const double *gray_step(long s, int kk, const double *tt, int width, long *g) {
  const int bit = CTZ(s);                                 /* the flipped Gray bit */
  *g = s ^ (s >> 1);
  return tt + (2 * (kk - 1 - bit) + (int)((*g >> bit) & 1)) * width;
}

static double direct_sq(const double *x, const double *t, const int *act, int kk,
                        long gray, int n) {
  double acc = 0.0;
  int i, j;
  for (i = 0; i < n; ++i) {
    double v = x[i];
    for (j = 0; j < kk; ++j) {          /* ascending original direction */
      const double tj = t[act[j] * n + i];
      v += (gray >> (kk - 1 - j)) & 1 ? -tj : tj;
    }
    acc += v * v;
  }
  return acc;
}

/* The Gray walk for n <= WALK_REG: v in registers (four pairs of doubles where the
   compiler has vector types, which are elementwise IEEE operations like the scalar ones),
   the step's +-2 t_j from the table tt (row 2j: +2 t_j, row 2j+1: -2 t_j, each padded to
   WALK_REG with zeros; adding a padded zero, and its square, is exact). Fills
   work[gray] and returns the maximum. */
#if (defined(__GNUC__) || defined(__clang__)) && !defined(RCT_PORTABLE)
typedef double pair __attribute__((vector_size(16)));
static pair load_pair(const double *p) { pair q; memcpy(&q, p, sizeof q); return q; }
static double walk_registers(const double *v, const double *tt, int kk, long count,
                             double *work) {
  pair p0 = load_pair(v), p1 = load_pair(v + 2), p2 = load_pair(v + 4),
       p3 = load_pair(v + 6), sq;
  double top;
  long s;
  sq = (p0 * p0 + p1 * p1) + (p2 * p2 + p3 * p3);
  top = sq[0] + sq[1];
  work[0] = top;
  for (s = 1; s < count; ++s) {
    long g;
    const double *tj = gray_step(s, kk, tt, WALK_REG, &g);
    double acc;
    p0 += load_pair(tj); p1 += load_pair(tj + 2); p2 += load_pair(tj + 4);
    p3 += load_pair(tj + 6);
    sq = (p0 * p0 + p1 * p1) + (p2 * p2 + p3 * p3);
    acc = sq[0] + sq[1];
    work[g] = acc;
    if (acc > top) top = acc;
  }
  return top;
}
#else
static double walk_registers(const double *v, const double *tt, int kk, long count,
                             double *work) {
  double v0 = v[0], v1 = v[1], v2 = v[2], v3 = v[3], v4 = v[4], v5 = v[5], v6 = v[6],
         v7 = v[7];
  double top = ((v0 * v0 + v1 * v1) + (v2 * v2 + v3 * v3))
             + ((v4 * v4 + v5 * v5) + (v6 * v6 + v7 * v7));
  long s;
  work[0] = top;
  for (s = 1; s < count; ++s) {
    long g;
    const double *tj = gray_step(s, kk, tt, WALK_REG, &g);
    double acc;
    v0 += tj[0]; v1 += tj[1]; v2 += tj[2]; v3 += tj[3];
    v4 += tj[4]; v5 += tj[5]; v6 += tj[6]; v7 += tj[7];
    acc = ((v0 * v0 + v1 * v1) + (v2 * v2 + v3 * v3))
        + ((v4 * v4 + v5 * v5) + (v6 * v6 + v7 * v7));
    work[g] = acc;
    if (acc > top) top = acc;
  }
  return top;
}
#endif

/* The Gray walk for any n <= NMAX (v in memory, two partial sums). Same contract. */
static double walk_memory(double *v, const double *tt, int kk, long count, int n,
                          double *work) {
  double top = 0.0;
  long s;
  int i;
  for (i = 0; i < n; ++i) top += v[i] * v[i];
  work[0] = top;
  for (s = 1; s < count; ++s) {
    long g;
    const double *tj = gray_step(s, kk, tt, n, &g);
    double a0 = 0.0, a1 = 0.0;
    for (i = 0; i + 1 < n; i += 2) {
      v[i] += tj[i];
      v[i + 1] += tj[i + 1];
      a0 += v[i] * v[i];
      a1 += v[i + 1] * v[i + 1];
    }
    if (i < n) { v[i] += tj[i]; a0 += v[i] * v[i]; }
    a0 += a1;
    work[g] = a0;
    if (a0 > top) top = a0;
  }
  return top;
}

long rct_vertex_sq_norm_max(const double *base, const double *dirs, const double *r,
                            double *out, long long *arg, double *work, long nb, long k_,
                            long n_) {
  const int n = (int)n_, k = (int)k_;
  const int width = n <= WALK_REG ? WALK_REG : n;   /* row length of the step table */
  double t[KMAX * NMAX], tt[2 * KMAX * NMAX], v[NMAX];
  int act[KMAX];
  long b, failed = 0;
  if (k > KMAX || n > NMAX) return nb;
  for (b = 0; b < nb; ++b) {
    const double *x = base + b * n, *d = dirs + b * k * n;
    double w = 0.0, top, margin, best;
    long count, gray;
    long long best_full = 0, full;
    int i, j, kk = 0, bad = 0;
    for (i = 0; i < n; ++i) if (!(fabs(x[i]) <= DBL_MAX)) bad = 1;
    for (j = 0; j < k; ++j) {
      int nonzero = 0;
      for (i = 0; i < n; ++i) {
        const double tji = r[j] * d[j * n + i];
        if (!(fabs(tji) <= DBL_MAX)) bad = 1;
        t[j * n + i] = tji;
        nonzero |= tji != 0.0;
      }
      if (nonzero) act[kk++] = j;
    }
    for (i = 0; i < n; ++i) {
      double vi = fabs(x[i]);
      for (j = 0; j < kk; ++j) vi += fabs(t[act[j] * n + i]);
      w += vi * vi;
    }
    if (bad || !(w <= DBL_MAX)) { failed += 1; continue; }
    /* The walk starts at pattern 0 (every sign +1), summed directly; Gray code
       g(s) = s ^ (s >> 1), bit kk-1-j of g set when direction j has sign -1. */
    for (j = 0; j < kk; ++j)
      for (i = 0; i < width; ++i) {
        const double tji = i < n ? 2.0 * t[act[j] * n + i] : 0.0;
        tt[2 * j * width + i] = tji;
        tt[(2 * j + 1) * width + i] = -tji;
      }
    for (i = 0; i < width; ++i) {
      double vi = i < n ? x[i] : 0.0;
      if (i < n) for (j = 0; j < kk; ++j) vi += t[act[j] * n + i];
      v[i] = vi;
    }
    count = 1L << kk;
    top = width == WALK_REG ? walk_registers(v, tt, kk, count, work)
                            : walk_memory(v, tt, kk, count, n, work);
    /* Re-evaluate, directly, every pattern the walk puts near the top. */
    margin = 8.0 * (2.0 * kk + (double)count + width + 1.0) * (0.5 * DBL_EPSILON) * w
           + 16.0 * width * (DBL_MIN * DBL_EPSILON);
    best = -1.0;
    for (gray = 0; gray < count; ++gray) {
      double val;
      if (work[gray] < top - margin) continue;
      val = direct_sq(x, t, act, kk, gray, n);
      full = 0;
      for (j = 0; j < kk; ++j)
        if ((gray >> (kk - 1 - j)) & 1) full |= 1LL << (k - 1 - act[j]);
      if (val > best || (val == best && full < best_full)) { best = val; best_full = full; }
    }
    out[b] = best;
    arg[b] = best_full;
  }
  return failed;
}

/* The combined norms of a seminorm sum at every sign pattern of s columns.

   For each entry b, x[b] holds L terms of m rows and s columns (row-major (L, m, s)), and
   for a sign pattern g of the columns (the first column's sign +1; bit s-2-c of g set when
   column c+1 has sign -1, the order of sign_patterns(s, symmetric=True))

       f(g) = reduce_l w_l ||y_l(g)||,   y_l(g) = sum_c sign_c(g) x[b, l, :, c],

   reduce a sum (reduce = 0) or a max (1). The 2^(s-1) patterns are walked in Gray-code
   order, one signed column (+-2 x[., ., c], exact) added to every y_l per pattern, each
   y_l's norm then taken: L m additions instead of the L m s of a direct evaluation.
   Walked values only select: every pattern whose walked value is within `margin` of the
   walked top is re-evaluated directly (columns summed in order c = 0, 1, ...; squares in
   row order; then the terms in order l = 0, 1, ...) and written to out[b, g]; every other
   pattern gets -inf. With V_li = sum_c |x_lic| and T = sum_l w_l ||V_l||, a walked y_li
   after t steps is within 1.01 (t + s) u V_li of the exact sum (u = 2^-53), a direct one
   within 1.01 s u V_li, and a norm and the combination add (m/2 + L + 3) u T, so walked and
   direct values differ by at most 1.03 (count + 2s + m + L + 4) u T. The margin is twice
   that, plus 4e-12 of the top (the ties window of rctcert.ties, so that every pattern that
   could tie with the maximum at DIGITS digits is direct too) and 1e-150 sum_l w_l against
   underflow. Each entry is first scaled by a power of two (exact) so that max |x| is in
   [1/2, 1); values are scaled back. work: 2 (s - 1) L m + L m doubles.
   Returns the number of entries with non-finite data (their row is unset). */
long rct_vertex_norm_combine(const double *x, const double *w, double *out, double *work,
                             long nb, long nl, long m_, long s_, long reduce) {
  const int m = (int)m_, s = (int)s_, kk = s - 1, lm = (int)(nl * m_);
  const long count = 1L << kk;
  double *y = work, *tt = work + lm;
  long b, failed = 0;
  int l, i, c;
  for (b = 0; b < nb; ++b) {
    const double *xb = x + b * lm * s;
    double *ob = out + b * count;
    double mx = 0.0, scale, big = 0.0, wsum = 0.0, top = -1.0, margin;
    long step, g;
    int ex, st, bad = 0;
    for (i = 0; i < lm * s; ++i) {
      const double a = fabs(xb[i]);
      if (!(a <= DBL_MAX)) bad = 1; else if (a > mx) mx = a;
    }
    st = scale_exponent(mx, &ex);
    if (bad || st < 0) { failed += 1; continue; }
    if (st == 0) { for (g = 0; g < count; ++g) ob[g] = 0.0; continue; }  /* all zero */
    scale = ldexp(1.0, -ex);
    for (l = 0; l < nl; ++l) {                 /* T, on the scaled data */
      double acc = 0.0;
      for (i = 0; i < m; ++i) {
        double v = 0.0;
        for (c = 0; c < s; ++c) v += fabs(xb[(l * m + i) * s + c] * scale);
        acc += v * v;
      }
      big += w[l] * sqrt(acc);
      wsum += w[l];
    }
    for (c = 0; c < kk; ++c)                   /* the step table: +-2 column c + 1 */
      for (i = 0; i < lm; ++i) {
        const double t = 2.0 * (xb[i * s + c + 1] * scale);
        tt[2 * c * lm + i] = t;
        tt[(2 * c + 1) * lm + i] = -t;
      }
    for (i = 0; i < lm; ++i) {                 /* pattern 0: every sign +1, direct */
      double v = 0.0;
      for (c = 0; c < s; ++c) v += xb[i * s + c] * scale;
      y[i] = v;
    }
    for (step = 0; step < count; ++step) {
      double f = 0.0;
      g = 0;
      if (step > 0) {
        const double *row = gray_step(step, kk, tt, lm, &g);
        for (i = 0; i < lm; ++i) y[i] += row[i];
      }
      for (l = 0; l < nl; ++l) {
        double acc = 0.0, t;
        for (i = 0; i < m; ++i) acc += y[l * m + i] * y[l * m + i];
        t = w[l] * sqrt(acc);
        if (reduce) { if (t > f) f = t; } else f += t;
      }
      ob[g] = f;
      if (f > top) top = f;
    }
    margin = 2.0 * 1.03 * ((double)count + 2.0 * s + m + nl + 4.0) * (0.5 * DBL_EPSILON) * big
           + 4e-12 * top + 1e-150 * wsum;
    for (g = 0; g < count; ++g) {
      double f = 0.0;
      if (ob[g] < top - margin) { ob[g] = -HUGE_VAL; continue; }
      for (l = 0; l < nl; ++l) {
        double acc = 0.0, t;
        for (i = 0; i < m; ++i) {
          const double *xi = xb + (l * m + i) * s;
          double v = xi[0] * scale;
          for (c = 1; c < s; ++c) {
            const double a = xi[c] * scale;
            v += (g >> (kk - c)) & 1 ? -a : a;
          }
          acc += v * v;
        }
        t = w[l] * sqrt(acc);
        if (reduce) { if (t > f) f = t; } else f += t;
      }
      ob[g] = ldexp(f, ex);
    }
  }
  return failed;
}
