/// vibro statistics shared by the engines: growable time series and steady-state averages with
/// statistical errors (transient detection + block averaging). Depends on the C library only.
#ifndef VIBRO_STATS_H
#define VIBRO_STATS_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/// A growable series of (t, y) samples.
typedef struct vb_series {
    double *t, *y;
    size_t n, cap;
} vb_series;

/// Append a sample; returns 0, or -1 on allocation failure.
int vb_series_push(vb_series *s, double t, double y);
void vb_series_free(vb_series *s);

/// Result of a steady-state analysis.
typedef struct vb_steady {
    double mean;       ///< steady-state mean
    double err;        ///< one-sigma statistical error of the mean (block averaging)
    double t_start;    ///< first time included (end of the transient)
    size_t n_used;     ///< samples used
    size_t block_len;  ///< block length (samples) of the error estimate
    int ok;            ///< 1 if at least 8 samples remained after the transient
} vb_steady;

/// Steady-state mean of uniformly sampled y(t).
/// t_transient >= 0: samples with t < t_transient are discarded.
/// t_transient < 0: automatic: the MSER-5 rule (White 1997) picks the truncation point that
///   minimises the standard error of the remaining batch means, restricted to the first half.
/// The error is the Flyvbjerg-Petersen block-averaging estimate: block lengths double until at
/// least 8 blocks remain; the largest error over block lengths with >= 16 blocks (the plateau
/// estimate, conservative for correlated data) is reported.
void vb_steady_state(const double *t, const double *y, size_t n, double t_transient, vb_steady *out);

#ifdef __cplusplus
}
#endif
#endif
