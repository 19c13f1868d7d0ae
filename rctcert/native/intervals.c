/* The interval virtual machine: runs an IntervalFunction's compiled program (one
   instruction after another, each over N boxes) with the operations of
   rctcert/prove/intervals.py, bit for bit. See rctcert/prove/interpreter.py for the Python
   side and the instruction encoding. Compiled once per machine by rctcert.native.build
   (with -ffp-contract=off: no product is fused into a sum, as in numpy).

   Work rows: slot s of the lower (upper) ends is wlo[s * ld .. s * ld + n - 1] (whi), as
   the numpy path's (n_work, N) arrays but with rows of ld >= n doubles (the caller pads
   them: interval_vm.ROW_PAD). An instruction may write the slot it reads; every
   loop body reads its operands into locals before it writes. */
#include <math.h>
#include <float.h>

/* Instruction kinds: must equal the _VM_* codes of rctcert/prove/interpreter.py. */
enum {
  K_CONST = 0, K_INPUT = 1, K_OUTPUT = 2, K_COPY = 3, K_SCALE = 4, K_SHIFT = 5,
  K_NEG = 10, K_SQR = 11, K_TWICE = 12, K_SIN = 13, K_COS = 14, K_SQRT = 15, K_INV = 16,
  K_FABS = 17,
  K_ADD = 20, K_SUB = 21, K_MUL = 22, K_DIV = 23, K_FMIN = 24, K_FMAX = 25
};

#define PHI (0x1p-53 * (1.0 + 0x1p-52)) /* u(1 + 2u), as intervals._PHI */
#define ETA 0x1p-1074                   /* smallest subnormal */
#define BIG DBL_MAX

/* numpy's minimum/maximum: NaN in either operand propagates; on equality (0.0 vs -0.0)
   the second operand is returned, as numpy does. */
static inline double np_min(double a, double b) { return (isnan(a) || a < b) ? a : b; }
static inline double np_max(double a, double b) { return (isnan(a) || a > b) ? a : b; }

static inline double step(double x) { return np_min(fabs(x) * PHI + ETA, BIG); }
static inline double down(double x) { return x - step(x); }
static inline double up(double x) { return x + step(x); }

/* np.spacing of a non-negative x: the gap to the next float up (NaN at inf). */
static inline double spacing(double x) {
  return isinf(x) ? NAN : nextafter(x, INFINITY) - x;
}

/* Constants of intervals._trig, passed in at each call (they are module attributes). */
typedef struct {
  double ulps, max_abs, max_width, pi_lo, pi_hi;
} trig_consts;

/* intervals._trig over one row: sin (is_sin, offset 1/2) or cos (offset 0). */
static void trig_row(long n, const double *alo, const double *ahi, double *olo, double *ohi,
                     int is_sin, const trig_consts *tc) {
  const double offset = is_sin ? 0.5 : 0.0;
  long k;
  int j;
  for (k = 0; k < n; ++k) {
    const double al = alo[k], ah = ahi[k];
    const int full = !((fabs(al) <= tc->max_abs) & (fabs(ah) <= tc->max_abs)
                       & (ah - al < tc->max_width));
    double lo, hi, yl, yh, s, m0;
    if (full) { olo[k] = -1.0; ohi[k] = 1.0; continue; }
    yl = is_sin ? sin(al) : cos(al);
    yh = is_sin ? sin(ah) : cos(ah);
    s = tc->ulps * spacing(fabs(yl));
    {
      const double llo = down(yl - s), lhi = up(yl + s);
      s = tc->ulps * spacing(fabs(yh));
      lo = np_min(llo, down(yh - s));
      hi = np_max(lhi, up(yh + s));
    }
    m0 = floor(al / tc->pi_lo - offset) - 1.0;
    for (j = 0; j < 6; ++j) {
      const double mj = m0 + (double)j, t = mj + offset;
      const double c_lo = down(t >= 0 ? t * tc->pi_lo : t * tc->pi_hi);
      const double c_hi = up(t >= 0 ? t * tc->pi_hi : t * tc->pi_lo);
      if ((c_hi >= al) & (c_lo <= ah)) {
        if (fmod(mj, 2.0) == 0.0) hi = 1.0; else lo = -1.0;
      }
    }
    olo[k] = np_max(lo, -1.0);
    ohi[k] = np_min(hi, 1.0);
  }
}

/* Run n_instr instructions over n boxes, work rows ld doubles apart. Instruction i is
   (kind[i], out[i], a[i], b[i], cst[i]):
     CONST  out <- [cst, cst]
     INPUT  out <- input a, nonzero b    (in_lo[a][k * in_nnz[a] + b])
     OUTPUT output out, column a <- slot b   (out_lo[out][k * out_cols[out] + a])
     COPY   out <- a
     SCALE  out <- cst * a,  SHIFT out <- cst + a
     unary  out <- f(a),     binary out <- a (op) b
   trig: TRIG_ULPS, TRIG_MAX_ABS, TRIG_MAX_WIDTH, PI_LO, PI_HI.
   Returns 0, or -1 - i for an unknown kind at instruction i (nothing after it is run). */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(RCT_PORTABLE)
/* A 4-wide AVX2 copy beside the baseline SSE2 one, picked at load time by the CPU (GNU
   ifunc). The same IEEE operations either way (no FMA: -ffp-contract=off). */
__attribute__((target_clones("avx2", "default")))
#endif
long rct_ivm_run(long n_instr, const int *kind, const int *out, const int *a, const int *b,
                 const double *cst, long n, long ld, double *wlo, double *whi,
                 double *const *in_lo, double *const *in_hi, const long *in_nnz,
                 double *const *out_lo, double *const *out_hi, const long *out_cols,
                 const double *trig) {
  trig_consts tc;
  long i, k;
  tc.ulps = trig[0]; tc.max_abs = trig[1]; tc.max_width = trig[2];
  tc.pi_lo = trig[3]; tc.pi_hi = trig[4];
  for (i = 0; i < n_instr; ++i) {
    const int kd = kind[i];
    double *olo = wlo + (long)out[i] * ld, *ohi = whi + (long)out[i] * ld;
    const double *alo = wlo + (long)a[i] * ld, *ahi = whi + (long)a[i] * ld;
    const double *blo = wlo + (long)b[i] * ld, *bhi = whi + (long)b[i] * ld;
    const double c = cst[i];
    switch (kd) {
    case K_CONST:
      for (k = 0; k < n; ++k) { olo[k] = c; ohi[k] = c; }
      break;
    case K_INPUT: {
      const long stride = in_nnz[a[i]];
      const double *sl = in_lo[a[i]] + b[i], *sh = in_hi[a[i]] + b[i];
      for (k = 0; k < n; ++k) { olo[k] = sl[k * stride]; ohi[k] = sh[k * stride]; }
      break;
    }
    case K_OUTPUT: {
      const long stride = out_cols[out[i]];
      double *dl = out_lo[out[i]] + a[i], *dh = out_hi[out[i]] + a[i];
      for (k = 0; k < n; ++k) { dl[k * stride] = blo[k]; dh[k * stride] = bhi[k]; }
      break;
    }
    case K_COPY:
      for (k = 0; k < n; ++k) { const double l = alo[k], h = ahi[k]; olo[k] = l; ohi[k] = h; }
      break;
    case K_SCALE:
      if (c >= 0.0) {
        for (k = 0; k < n; ++k) {
          const double l = c * alo[k], h = c * ahi[k];
          olo[k] = down(l); ohi[k] = up(h);
        }
      } else {
        for (k = 0; k < n; ++k) {
          const double l = c * ahi[k], h = c * alo[k];
          olo[k] = down(l); ohi[k] = up(h);
        }
      }
      break;
    case K_SHIFT:
      for (k = 0; k < n; ++k) {
        const double l = alo[k] + c, h = ahi[k] + c;
        olo[k] = down(l); ohi[k] = up(h);
      }
      break;
    case K_NEG:
      for (k = 0; k < n; ++k) { const double l = -ahi[k], h = -alo[k]; olo[k] = l; ohi[k] = h; }
      break;
    case K_TWICE:
      for (k = 0; k < n; ++k) {
        const double l = 2.0 * alo[k], h = 2.0 * ahi[k];
        olo[k] = l; ohi[k] = h;
      }
      break;
    case K_SQR:
      for (k = 0; k < n; ++k) {
        const double al = alo[k], ah = ahi[k], l2 = al * al, h2 = ah * ah;
        const double lo = ((al <= 0.0) & (ah >= 0.0)) ? 0.0 : down(np_min(l2, h2));
        olo[k] = np_max(lo, 0.0); ohi[k] = up(np_max(l2, h2));
      }
      break;
    case K_SIN:
    case K_COS:
      trig_row(n, alo, ahi, olo, ohi, kd == K_SIN, &tc);
      break;
    case K_SQRT:
      for (k = 0; k < n; ++k) {
        const double al = alo[k], ah = ahi[k];
        olo[k] = np_max(down(sqrt(np_max(al, 0.0))), 0.0); ohi[k] = up(sqrt(ah));
      }
      break;
    case K_INV:
      for (k = 0; k < n; ++k) {
        const double al = alo[k], ah = ahi[k];
        const int bad = (al <= 0.0) & (ah >= 0.0);
        const double lo = down(1.0 / ah), hi = up(1.0 / al);
        olo[k] = bad ? -INFINITY : lo; ohi[k] = bad ? INFINITY : hi;
      }
      break;
    case K_FABS:
      for (k = 0; k < n; ++k) {
        const double al = alo[k], ah = ahi[k];
        olo[k] = al >= 0.0 ? al : (ah <= 0.0 ? -ah : 0.0); ohi[k] = np_max(-al, ah);
      }
      break;
    case K_ADD:
      for (k = 0; k < n; ++k) {
        const double l = alo[k] + blo[k], h = ahi[k] + bhi[k];
        olo[k] = down(l); ohi[k] = up(h);
      }
      break;
    case K_SUB:
      for (k = 0; k < n; ++k) {
        const double l = alo[k] - bhi[k], h = ahi[k] - blo[k];
        olo[k] = down(l); ohi[k] = up(h);
      }
      break;
    case K_MUL:
      for (k = 0; k < n; ++k) {
        const double al = alo[k], ah = ahi[k], bl = blo[k], bh = bhi[k];
        const double p1 = al * bl, p2 = al * bh, p3 = ah * bl, p4 = ah * bh;
        const double lo = np_min(np_min(p1, p2), np_min(p3, p4));
        const double hi = np_max(np_max(p1, p2), np_max(p3, p4));
        olo[k] = down(lo); ohi[k] = up(hi);
      }
      break;
    case K_DIV:
      for (k = 0; k < n; ++k) {
        const double al = alo[k], ah = ahi[k], bl = blo[k], bh = bhi[k];
        const int bad = (bl <= 0.0) & (bh >= 0.0);
        const double q1 = al / bl, q2 = al / bh, q3 = ah / bl, q4 = ah / bh;
        const double lo = np_min(np_min(q1, q2), np_min(q3, q4));
        const double hi = np_max(np_max(q1, q2), np_max(q3, q4));
        olo[k] = bad ? -INFINITY : down(lo); ohi[k] = bad ? INFINITY : up(hi);
      }
      break;
    case K_FMIN:
      for (k = 0; k < n; ++k) {
        const double l = np_min(alo[k], blo[k]), h = np_min(ahi[k], bhi[k]);
        olo[k] = l; ohi[k] = h;
      }
      break;
    case K_FMAX:
      for (k = 0; k < n; ++k) {
        const double l = np_max(alo[k], blo[k]), h = np_max(ahi[k], bhi[k]);
        olo[k] = l; ohi[k] = h;
      }
      break;
    default:
      return -1 - i;
    }
  }
  return 0;
}

/* The libm's sin and cos of x[0 .. n-1] (the endpoint values the VM widens), for the
   accuracy test against arb. */
void rct_ivm_sincos(long n, const double *x, double *s, double *c) {
  long k;
  for (k = 0; k < n; ++k) { s[k] = sin(x[k]); c[k] = cos(x[k]); }
}
