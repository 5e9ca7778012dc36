

/* ---- cobot_design: the sampled-data loop around the generated step ------------- */
/* Runs n samples (global indices start .. start + n - 1) of
   loop_ab12(z, c, seq_k) -> (z_next, y_k), z carried in place; seq holds the rows of those
   n samples (row k for sample start + k). Stops at the first sample
   whose log is not finite or whose |dq| exceeds max_speed; returns the number of samples
   run before it (n if none) and records why in acc[ACC_BAD] (1 non-finite, 2 speed).
   Sample g is logged when g % every == 0, in row g / every of the row-major log: the
   ncol entries yk[cols[0]], ..., yk[cols[ncol - 1]] at y[(g / every) * ncol + j], one
   contiguous write stream (the caller picks the signals it keeps); with flags, byte
   g / every holds the two motor-limit flags (bit 0 speed, bit 1 acceleration).
   The figures of merit are accumulated in acc (layout: ACC_* below, kept by the
   caller between calls) over the samples up to and including the first one that
   completes the task (end effector within tol of the path's end, progress within
   tol_s of it: mp = {end_x, end_y, tol_m^2, s_end - tol_s}), as compute_metrics does
   from a full log. */
/* Subnormal numbers (below 2.2e-308) flushed to zero while the loop runs, the caller's
   floating-point control restored on return: a state decaying to rest (the motor speed,
   the reference rate after the end of an open path) passes through them, and on x86 each
   operation on one costs about a hundred cycles (an ellipse run to its end and beyond:
   455 against 245 ns a sample). x86: MXCSR's flush-to-zero and denormals-are-zero bits;
   AArch64: FPCR.FZ; elsewhere nothing. Only those traces of a decay change: in a 100 s
   run of the 20 s ellipse the motor speed, its command, the measured and reference
   joint rates by at most 2.2e-305, every other signal bit for bit. */
#if COBOT_FLUSH_SUBNORMALS && (defined(__x86_64__) || defined(_M_X64) || defined(__SSE2__))
#include <xmmintrin.h>
#define COBOT_FTZ_SAVE unsigned int cobot_csr = _mm_getcsr(); _mm_setcsr(cobot_csr | 0x8040u);
#define COBOT_FTZ_RESTORE _mm_setcsr(cobot_csr);
#elif COBOT_FLUSH_SUBNORMALS && defined(__aarch64__)
#define COBOT_FTZ_SAVE unsigned long cobot_fpcr; \
  __asm__ __volatile__("mrs %0, fpcr" : "=r"(cobot_fpcr)); \
  __asm__ __volatile__("msr fpcr, %0" : : "r"(cobot_fpcr | (1ul << 24)));
#define COBOT_FTZ_RESTORE __asm__ __volatile__("msr fpcr, %0" : : "r"(cobot_fpcr));
#else
#define COBOT_FTZ_SAVE
#define COBOT_FTZ_RESTORE
#endif
#define ACC_N 0
#define ACC_DONE 1
#define ACC_K_DONE 2
#define ACC_SUM_E2 3
#define ACC_MAX_E 4
#define ACC_MAX_PROG 5
#define ACC_MAX_W 6
#define ACC_SUM_W2 7
#define ACC_MAX_WCMD 8
#define ACC_MAX_RES 9
#define ACC_MIN_DET 10
#define ACC_E 11
#define ACC_N_SAT_S 14
#define ACC_N_SAT_A 15
#define ACC_FIRST_SAT_S 16
#define ACC_FIRST_SAT_A 17
#define ACC_BAD 18
static casadi_real cobot_fabs(casadi_real x) { return x < 0 ? -x : x; }
CASADI_SYMBOL_EXPORT casadi_int loop_ab12_run(const casadi_real* z0, const casadi_real* c,
                                     const casadi_real* seq, casadi_real* y,
                                     casadi_real* z_out, casadi_int n,
                                     casadi_real max_speed, casadi_int start,
                                     casadi_int every, const casadi_real* mp,
                                     casadi_real* acc, const casadi_int* cols,
                                     casadi_int ncol, unsigned char* flags) {
  casadi_real w[11 + 1], za[17], zb[17], yk[23];
  casadi_real *z = za, *zn = zb, *zt; /* swapped after each sample, not copied */
  casadi_int iw[3 + 1];
  const casadi_real* arg[5 + 1];
  casadi_real* res[4 + 1];
  casadi_int k, i;
  casadi_real fin;
  /* the accumulator in a local copy during the run, written back on return: acc may
     alias the log as far as the compiler knows, so its entries were reloaded and
     stored at every sample; the same operations in the same order, so the same values */
  casadi_real a[ACC_BAD + 1];
  COBOT_FTZ_SAVE
  for (i = 0; i <= ACC_BAD; ++i) a[i] = acc[i];
  for (i = 0; i < 17; ++i) z[i] = z0[i];
  for (k = 0; k < n; ++k) {
    casadi_int g = start + k;
    int bad = 0;
    arg[0] = z; arg[1] = c; arg[2] = seq + k * 6;
    res[0] = zn; res[1] = yk;
    casadi_f0(arg, res, iw, w, 0); /* the step's body: a direct call, not through the PLT */
    /* non-finite log: the sum of the entries COBOT_FIN_SUM adds (the log without the
       entries that repeat another or are a comparison's 0 or 1) is finite only if every
       entry is: a NaN or an infinity makes it NaN or infinite. Only when it is not (or
       overflows) are the entries tested one by one, x - x being 0 for a finite x and NaN
       otherwise: four partial sums and one branch (a branch per entry cost more than a
       third of the step) */
    fin = COBOT_FIN_SUM;
    if (!(fin - fin == 0)) {
      casadi_real f0 = 0, f1 = 0, f2 = 0, f3 = 0;
      for (i = 0; i + 3 < 23; i += 4) {
        f0 += yk[i] - yk[i];
        f1 += yk[i + 1] - yk[i + 1];
        f2 += yk[i + 2] - yk[i + 2];
        f3 += yk[i + 3] - yk[i + 3];
      }
      for (; i < 23; ++i) f0 += yk[i] - yk[i];
      if (!(f0 + f1 + f2 + f3 == 0)) bad = 1;
    }
    if (!bad) for (i = 2; i < 4; ++i) if (yk[i] > max_speed || yk[i] < -max_speed) bad = 2;
    if (g % every == 0) {
      casadi_real* row = y + (g / every) * ncol;
      for (i = 0; i < ncol; ++i) row[i] = yk[cols[i]];
#if COBOT_METRICS
      if (flags) flags[g / every] = (unsigned char)((yk[Y_SATS] > 0.5) | ((yk[Y_SATA] > 0.5) << 1));
#endif
    }
    if (bad) {
      a[ACC_BAD] = bad;
      for (i = 0; i <= ACC_BAD; ++i) acc[i] = a[i];
      for (i = 0; i < 17; ++i) z_out[i] = z[i];
      COBOT_FTZ_RESTORE
      return k;
    }
#if COBOT_METRICS
    if (a[ACC_DONE] == 0) {
      casadi_real e = yk[Y_PE], dx = yk[Y_X] - mp[0], dy = yk[Y_X + 1] - mp[1], v;
      a[ACC_N] += 1;
      a[ACC_SUM_E2] += e * e;
      if (e > a[ACC_MAX_E]) a[ACC_MAX_E] = e;
      if (yk[Y_SH] > a[ACC_MAX_PROG]) a[ACC_MAX_PROG] = yk[Y_SH];
      for (i = Y_W0; i < Y_W1; ++i) {
        v = cobot_fabs(yk[i]);
        if (v > a[ACC_MAX_W]) a[ACC_MAX_W] = v;
        a[ACC_SUM_W2] += yk[i] * yk[i];
      }
      for (i = Y_WC0; i < Y_WC1; ++i) {
        v = cobot_fabs(yk[i]);
        if (v > a[ACC_MAX_WCMD]) a[ACC_MAX_WCMD] = v;
      }
      for (i = Y_R0; i < Y_R1; ++i) {
        v = cobot_fabs(yk[i]);
        if (v > a[ACC_MAX_RES]) a[ACC_MAX_RES] = v;
      }
      v = cobot_fabs(yk[Y_DET]);
      if (v < a[ACC_MIN_DET]) a[ACC_MIN_DET] = v;
      for (i = 0; i < 3; ++i) a[ACC_E + i] = yk[Y_E + i];
      if (yk[Y_SATS] > 0.5) {
        a[ACC_N_SAT_S] += 1;
        if (a[ACC_FIRST_SAT_S] < 0) a[ACC_FIRST_SAT_S] = g;
      }
      if (yk[Y_SATA] > 0.5) {
        a[ACC_N_SAT_A] += 1;
        if (a[ACC_FIRST_SAT_A] < 0) a[ACC_FIRST_SAT_A] = g;
      }
      if (dx * dx + dy * dy <= mp[2] && yk[Y_SH] >= mp[3]) {
        a[ACC_DONE] = 1;
        a[ACC_K_DONE] = g;
      }
    }
#endif
    zt = z; z = zn; zn = zt;
  }
  for (i = 0; i <= ACC_BAD; ++i) acc[i] = a[i];
  for (i = 0; i < 17; ++i) z_out[i] = z[i];
  COBOT_FTZ_RESTORE
  return n;
}
