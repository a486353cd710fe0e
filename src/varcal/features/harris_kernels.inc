// The inner loops of the Harris response, included twice by harris_detector.cc: once compiled for
// the baseline instruction set and once for AVX2 (the loops are written so that the compiler
// vectorises them for whichever it targets). Deliberately without #pragma once; not a public
// header. Needs HalfKernel, <algorithm>, <cstdint> and <limits> from the including file.

// ---- 1-D correlations. The loops over x are the innermost and contiguous so that they vectorise;
// the fixed-radius versions keep the sum in registers. ----

// Along a row: dst[x] = t0 src[x] + sum_{j=1..R} t_j (src[x + j] + src[x - j]), for x in [0, n);
// src must be readable on [-R, n + R).
template <int R>
void CorrelateRowSymmetric(const float* __restrict src,
                           int n,
                           const float* taps,
                           float* __restrict dst) {
  float t[R + 1];
  for (int j = 0; j <= R; ++j) t[j] = taps[j];
  for (int x = 0; x < n; ++x) {
    float sum = t[0] * src[x];
    for (int j = 1; j <= R; ++j) sum += t[j] * (src[x + j] + src[x - j]);
    dst[x] = sum;
  }
}

// Along a row: dst[x] = sum_{j=1..R} t_j (src[x + j] - src[x - j]).
template <int R>
void CorrelateRowAntisymmetric(const float* __restrict src,
                               int n,
                               const float* taps,
                               float* __restrict dst) {
  float t[R + 1];
  for (int j = 0; j <= R; ++j) t[j] = taps[j];
  for (int x = 0; x < n; ++x) {
    float sum = 0.0f;
    for (int j = 1; j <= R; ++j) sum += t[j] * (src[x + j] - src[x - j]);
    dst[x] = sum;
  }
}

// Across rows: rows[R + j] is the row at offset j in [-R, R];
// dst[x] = t0 rows[R][x] + sum_j t_j (rows[R + j][x] + rows[R - j][x]).
template <int R>
void CorrelateColumnsSymmetric(const float* const* rows,
                               int n,
                               const float* taps,
                               float* __restrict dst) {
  float t[R + 1];
  const float* r[2 * R + 1];
  for (int j = 0; j <= R; ++j) t[j] = taps[j];
  for (int j = 0; j <= 2 * R; ++j) r[j] = rows[j];
  for (int x = 0; x < n; ++x) {
    float sum = t[0] * r[R][x];
    for (int j = 1; j <= R; ++j) sum += t[j] * (r[R + j][x] + r[R - j][x]);
    dst[x] = sum;
  }
}

// Across rows: dst[x] = sum_j t_j (rows[R + j][x] - rows[R - j][x]).
template <int R>
void CorrelateColumnsAntisymmetric(const float* const* rows,
                                   int n,
                                   const float* taps,
                                   float* __restrict dst) {
  float t[R + 1];
  const float* r[2 * R + 1];
  for (int j = 0; j <= R; ++j) t[j] = taps[j];
  for (int j = 0; j <= 2 * R; ++j) r[j] = rows[j];
  for (int x = 0; x < n; ++x) {
    float sum = 0.0f;
    for (int j = 1; j <= R; ++j) sum += t[j] * (r[R + j][x] - r[R - j][x]);
    dst[x] = sum;
  }
}

// Any radius: the same sums, accumulated tap by tap over the whole row.
void CorrelateRowGeneric(
    const float* src, int n, const HalfKernel& kernel, bool antisymmetric, float* dst) {
  const float sign = antisymmetric ? -1.0f : 1.0f;
  const float t0 = antisymmetric ? 0.0f : kernel.taps[0];
  for (int x = 0; x < n; ++x) dst[x] = t0 * src[x];
  for (int j = 1; j <= kernel.radius; ++j) {
    const float t = kernel.taps[j];
    for (int x = 0; x < n; ++x) dst[x] += t * (src[x + j] + sign * src[x - j]);
  }
}

void CorrelateColumnsGeneric(
    const float* const* rows, int n, const HalfKernel& kernel, bool antisymmetric, float* dst) {
  const int r = kernel.radius;
  const float sign = antisymmetric ? -1.0f : 1.0f;
  const float t0 = antisymmetric ? 0.0f : kernel.taps[0];
  for (int x = 0; x < n; ++x) dst[x] = t0 * rows[r][x];
  for (int j = 1; j <= r; ++j) {
    const float t = kernel.taps[j];
    const float* above = rows[r - j];
    const float* below = rows[r + j];
    for (int x = 0; x < n; ++x) dst[x] += t * (below[x] + sign * above[x]);
  }
}

#define VARCAL_HARRIS_RADIUS_CASES(CALL) \
  case 1:                                \
    CALL(1);                             \
    return;                              \
  case 2:                                \
    CALL(2);                             \
    return;                              \
  case 3:                                \
    CALL(3);                             \
    return;                              \
  case 4:                                \
    CALL(4);                             \
    return;                              \
  case 5:                                \
    CALL(5);                             \
    return;                              \
  case 6:                                \
    CALL(6);                             \
    return;                              \
  case 7:                                \
    CALL(7);                             \
    return;                              \
  case 8:                                \
    CALL(8);                             \
    return;

// Dispatch to the fixed-radius loops for the radii of the usual sigmas (up to 8 = sigma 2.67).
void CorrelateRow(
    const float* src, int n, const HalfKernel& kernel, bool antisymmetric, float* dst) {
  const float* taps = kernel.taps.data();
#define VARCAL_ROW_CALL(R)                           \
  if (antisymmetric) {                               \
    CorrelateRowAntisymmetric<R>(src, n, taps, dst); \
  } else {                                           \
    CorrelateRowSymmetric<R>(src, n, taps, dst);     \
  }
  switch (kernel.radius) {
    VARCAL_HARRIS_RADIUS_CASES(VARCAL_ROW_CALL)
    default:
      CorrelateRowGeneric(src, n, kernel, antisymmetric, dst);
  }
#undef VARCAL_ROW_CALL
}

void CorrelateColumns(
    const float* const* rows, int n, const HalfKernel& kernel, bool antisymmetric, float* dst) {
  const float* taps = kernel.taps.data();
#define VARCAL_COLUMNS_CALL(R)                            \
  if (antisymmetric) {                                    \
    CorrelateColumnsAntisymmetric<R>(rows, n, taps, dst); \
  } else {                                                \
    CorrelateColumnsSymmetric<R>(rows, n, taps, dst);     \
  }
  switch (kernel.radius) {
    VARCAL_HARRIS_RADIUS_CASES(VARCAL_COLUMNS_CALL)
    default:
      CorrelateColumnsGeneric(rows, n, kernel, antisymmetric, dst);
  }
#undef VARCAL_COLUMNS_CALL
}

#undef VARCAL_HARRIS_RADIUS_CASES

// max(-inf, row[0], ..., row[n - 1]). A plain running maximum over floats is a serial chain that
// the compiler does not vectorise (it would reorder NaN comparisons); kLanes independent running
// maxima are element-wise and become packed max instructions.
float RowMaximum(const float* row, int n) {
  constexpr int kLanes = 16;
  float lane_max[kLanes];
  std::fill(lane_max, lane_max + kLanes, -std::numeric_limits<float>::infinity());
  int x = 0;
  for (; x + kLanes <= n; x += kLanes) {
    for (int lane = 0; lane < kLanes; ++lane) {
      lane_max[lane] = row[x + lane] > lane_max[lane] ? row[x + lane] : lane_max[lane];
    }
  }
  for (; x < n; ++x) lane_max[0] = row[x] > lane_max[0] ? row[x] : lane_max[0];
  return *std::max_element(lane_max, lane_max + kLanes);
}

// Structure tensor entries from the gradients of one row: Iu^2, Iu Iv, Iv^2.
void GradientProducts(const float* __restrict iu,
                      const float* __restrict iv,
                      int n,
                      float* __restrict uu,
                      float* __restrict uv,
                      float* __restrict vv) {
  for (int x = 0; x < n; ++x) {
    uu[x] = iu[x] * iu[x];
    uv[x] = iu[x] * iv[x];
    vv[x] = iv[x] * iv[x];
  }
}

// C = det(M) - k tr(M)^2 = A C' - B^2 - k (A + C')^2 for M = [A, B; B, C'], one row; returns the
// row's maximum.
float HarrisRow(const float* __restrict a,
                const float* __restrict b,
                const float* __restrict c,
                int n,
                float k,
                float* __restrict out) {
  for (int x = 0; x < n; ++x) {
    const float trace = a[x] + c[x];
    out[x] = a[x] * c[x] - b[x] * b[x] - k * trace * trace;
  }
  return RowMaximum(out, n);
}

// mask[x] = 1 where row[x] > threshold and row[x] is a maximum of its 3x3 neighbourhood with the
// tie rule of IsLocalMaximum (strictly larger than the neighbours before it in raster order, at
// least as large as those after it), else 0, for x in [0, n); the rows must be readable on
// [-1, n]. Without branches (& rather than &&) so that it vectorises: most pixels of a textured
// image pass the threshold, and a branch per comparison mispredicts. NaN is never marked.
void MarkLocalMaxima3x3(const float* __restrict above,
                        const float* __restrict row,
                        const float* __restrict below,
                        int n,
                        float threshold,
                        uint8_t* __restrict mask) {
  for (int x = 0; x < n; ++x) {
    const float value = row[x];
    const bool before =
        (value > above[x - 1]) & (value > above[x]) & (value > above[x + 1]) & (value > row[x - 1]);
    const bool after = (value >= row[x + 1]) & (value >= below[x - 1]) & (value >= below[x]) &
                       (value >= below[x + 1]);
    mask[x] = static_cast<uint8_t>((value > threshold) & before & after);
  }
}
