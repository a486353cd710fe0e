#include "varcal/features/harris_detector.h"

#include "varcal/util/logging.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>
#include <thread>

namespace varcal {
namespace {

// Kernels are truncated at kKernelTruncation sigmas: radius = ceil(3 sigma).
constexpr double kKernelTruncation = 3.0;
// A thread's band of rows recomputes 2 (r_d + r_w) halo rows; bands shorter than this are not
// worth a thread.
constexpr int kMinRowsPerThread = 64;
// Starting (and on a busy machine, waiting for) a thread costs more than it saves below this many
// pixels a band: at 640x480 one thread was faster than two in every run of harris_benchmark.
constexpr int64_t kMinPixelsPerThread = 1 << 20;
// The ANMS grid has about this many corners per cell.
constexpr double kAnmsCornersPerCell = 4.0;
constexpr int kAnmsMaxCellsPerAxis = 1024;

// Half of a symmetric (or antisymmetric) 1-D kernel of radius r: taps[0..r], taps[j] the weight at
// offsets +j (and -j for symmetric, -taps[j] at -j for antisymmetric kernels; taps[0] = 0 there).
struct HalfKernel {
  int radius = 0;
  std::vector<float> taps;
};

int KernelRadius(double sigma) {
  return std::max(1, static_cast<int>(std::ceil(kKernelTruncation * sigma)));
}

// Sampled Gaussian, normalised to unit sum: g(j) = exp(-j^2 / (2 sigma^2)) / sum_i exp(...).
HalfKernel GaussianKernel(double sigma) {
  HalfKernel kernel;
  kernel.radius = KernelRadius(sigma);
  std::vector<double> weights(kernel.radius + 1);
  double sum = 0.0;
  for (int j = 0; j <= kernel.radius; ++j) {
    weights[j] = std::exp(-0.5 * j * j / (sigma * sigma));
    sum += (j == 0 ? 1.0 : 2.0) * weights[j];
  }
  kernel.taps.resize(kernel.radius + 1);
  for (int j = 0; j <= kernel.radius; ++j) kernel.taps[j] = static_cast<float>(weights[j] / sum);
  return kernel;
}

// Derivative of Gaussian, used in correlation: (I * d)(x) = sum_j d(j) I(x + j) with
// d(j) = j g(j) / sum_i i^2 g(i), antisymmetric. The normalisation gives exactly 1 on a ramp
// I(x) = x, so gradients are in grey levels per pixel.
HalfKernel GaussianDerivativeKernel(double sigma) {
  HalfKernel kernel;
  kernel.radius = KernelRadius(sigma);
  std::vector<double> weights(kernel.radius + 1);
  double second_moment = 0.0;
  for (int j = 0; j <= kernel.radius; ++j) {
    weights[j] = j * std::exp(-0.5 * j * j / (sigma * sigma));
    second_moment += 2.0 * j * weights[j];  // offsets +j and -j each add j * (j g(j))
  }
  kernel.taps.resize(kernel.radius + 1);
  for (int j = 0; j <= kernel.radius; ++j) {
    kernel.taps[j] = static_cast<float>(weights[j] / second_moment);
  }
  return kernel;
}

// Reflection without repeating the edge pixel (OpenCV's BORDER_REFLECT_101): -1 -> 1, n -> n - 2.
int Reflect101(int i, int n) {
  if (n == 1) return 0;
  while (i < 0 || i >= n) {
    if (i < 0) i = -i;
    if (i >= n) i = 2 * (n - 1) - i;
  }
  return i;
}

// Fills the pads of a row stored at row[pad .. pad + n) with its reflection, so that
// row[pad + x] holds the value at Reflect101(x, n) for x in [-pad, n + pad).
void PadRowByReflection(int n, int pad, float* row) {
  for (int x = -pad; x < 0; ++x) row[pad + x] = row[pad + Reflect101(x, n)];
  for (int x = n; x < n + pad; ++x) row[pad + x] = row[pad + Reflect101(x, n)];
}

// The row loops, compiled twice (see harris_kernels.inc), and the choice between the two copies.
namespace baseline {
#include "varcal/features/harris_kernels.inc"
}  // namespace baseline

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define VARCAL_HARRIS_HAS_AVX2 1
#pragma GCC push_options
#pragma GCC target("avx2,fma")
namespace avx2 {
#include "varcal/features/harris_kernels.inc"
}  // namespace avx2
#pragma GCC pop_options
#else
#define VARCAL_HARRIS_HAS_AVX2 0
#endif

struct RowKernels {
  void (*correlate_row)(const float*, int, const HalfKernel&, bool, float*);
  void (*correlate_columns)(const float* const*, int, const HalfKernel&, bool, float*);
  void (*gradient_products)(const float*, const float*, int, float*, float*, float*);
  float (*harris_row)(const float*, const float*, const float*, int, float, float*);
  void (*mark_local_maxima)(const float*, const float*, const float*, int, float, uint8_t*);
};

// The AVX2 copy where the processor has it (checked once), else the baseline (SSE2 on x86-64).
const RowKernels& SelectRowKernels() {
  static const RowKernels kernels = [] {
#if VARCAL_HARRIS_HAS_AVX2
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) {
      return RowKernels{avx2::CorrelateRow,
                        avx2::CorrelateColumns,
                        avx2::GradientProducts,
                        avx2::HarrisRow,
                        avx2::MarkLocalMaxima3x3};
    }
#endif
    return RowKernels{baseline::CorrelateRow,
                      baseline::CorrelateColumns,
                      baseline::GradientProducts,
                      baseline::HarrisRow,
                      baseline::MarkLocalMaxima3x3};
  }();
  return kernels;
}

// A ring of rows: virtual row t (any integer) lives in slot t mod size.
class RowRing {
 public:
  RowRing(int num_rows, int width)
      : num_rows_(num_rows), width_(width), data_(static_cast<size_t>(num_rows) * width) {}
  float* Row(int t) {
    const int slot = ((t % num_rows_) + num_rows_) % num_rows_;
    return data_.data() + static_cast<size_t>(slot) * width_;
  }
  // Pointers to the rows t - radius .. t + radius, in that order.
  void Window(int t, int radius, const float** rows) {
    for (int j = -radius; j <= radius; ++j) rows[j + radius] = Row(t + j);
  }

 private:
  int num_rows_;
  int width_;
  std::vector<float> data_;
};

struct HarrisKernels {
  HalfKernel gauss_d;  // smoothing across the derivative, scale sigma_d
  HalfKernel deriv_d;  // derivative of Gaussian, scale sigma_d
  HalfKernel gauss_w;  // integration window, scale sigma_w
};

// Computes the rows [y_begin, y_end) of C in one streaming pass that keeps only a few rows of each
// intermediate image (they stay in the cache):
//   stage A, per input row:  S = I * g_d (along x),  D = I * d_d (along x);
//   stage B, per row:        Iu = D * g_d (along y),  Iv = S * d_d (along y),
//                            products Iu^2, Iu Iv, Iv^2 smoothed along x by g_w;
//   stage C, per output row: A, B, C' = the products smoothed along y by g_w,
//                            C = A C' - B^2 - k (A + C')^2.
// Rows above and below the image are those of the image reflected about its first and last row
// (the whole chain then sees the vertically reflected image); along x, the input row and the
// product rows are reflected. The result therefore does not depend on the bands.
// Returns the largest C of the band.
float ComputeResponseBand(const GrayImage& image,
                          const HarrisKernels& kernels,
                          const RowKernels& loops,
                          float k,
                          int y_begin,
                          int y_end,
                          GrayImage* response) {
  const int width = image.width;
  const int height = image.height;
  const int rd = kernels.gauss_d.radius;
  const int rw = kernels.gauss_w.radius;

  std::vector<float> input_row(width + 2 * rd);
  RowRing smooth_x(2 * rd + 1, width);  // S
  RowRing deriv_x(2 * rd + 1, width);   // D
  std::vector<float> iu(width);
  std::vector<float> iv(width);
  std::vector<float> product_uu(width + 2 * rw);
  std::vector<float> product_uv(width + 2 * rw);
  std::vector<float> product_vv(width + 2 * rw);
  RowRing tensor_uu(2 * rw + 1, width);
  RowRing tensor_uv(2 * rw + 1, width);
  RowRing tensor_vv(2 * rw + 1, width);
  std::vector<float> a(width);
  std::vector<float> b(width);
  std::vector<float> c(width);
  std::vector<const float*> window(2 * std::max(rd, rw) + 1);

  float band_max = -std::numeric_limits<float>::infinity();
  for (int t = y_begin - rw - rd; t < y_end + rw + rd; ++t) {
    // Stage A for virtual row t.
    const float* src = image.Row(Reflect101(t, height));
    std::copy(src, src + width, input_row.begin() + rd);
    PadRowByReflection(width, rd, input_row.data());
    loops.correlate_row(input_row.data() + rd, width, kernels.gauss_d, false, smooth_x.Row(t));
    loops.correlate_row(input_row.data() + rd, width, kernels.deriv_d, true, deriv_x.Row(t));

    // Stage B for row s, whose window of stage-A rows ends at t.
    const int s = t - rd;
    if (s < y_begin - rw) continue;
    deriv_x.Window(s, rd, window.data());
    loops.correlate_columns(window.data(), width, kernels.gauss_d, false, iu.data());
    smooth_x.Window(s, rd, window.data());
    loops.correlate_columns(window.data(), width, kernels.deriv_d, true, iv.data());
    float* puu = product_uu.data() + rw;
    float* puv = product_uv.data() + rw;
    float* pvv = product_vv.data() + rw;
    loops.gradient_products(iu.data(), iv.data(), width, puu, puv, pvv);
    PadRowByReflection(width, rw, product_uu.data());
    PadRowByReflection(width, rw, product_uv.data());
    PadRowByReflection(width, rw, product_vv.data());
    loops.correlate_row(puu, width, kernels.gauss_w, false, tensor_uu.Row(s));
    loops.correlate_row(puv, width, kernels.gauss_w, false, tensor_uv.Row(s));
    loops.correlate_row(pvv, width, kernels.gauss_w, false, tensor_vv.Row(s));

    // Stage C for output row y, whose window of stage-B rows ends at s.
    const int y = s - rw;
    if (y < y_begin) continue;
    tensor_uu.Window(y, rw, window.data());
    loops.correlate_columns(window.data(), width, kernels.gauss_w, false, a.data());
    tensor_uv.Window(y, rw, window.data());
    loops.correlate_columns(window.data(), width, kernels.gauss_w, false, b.data());
    tensor_vv.Window(y, rw, window.data());
    loops.correlate_columns(window.data(), width, kernels.gauss_w, false, c.data());
    band_max = std::max(band_max,
                        loops.harris_row(a.data(), b.data(), c.data(), width, k, response->Row(y)));
  }
  return band_max;
}

int NumThreads(int num_threads) {
  if (num_threads > 0) return num_threads;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// Bands of rows (one thread each) for an image of width x height.
int NumBands(int num_threads, int width, int height) {
  const int64_t by_pixels = static_cast<int64_t>(width) * height / kMinPixelsPerThread;
  const int64_t by_rows = height / kMinRowsPerThread;
  return static_cast<int>(
      std::max<int64_t>(1, std::min<int64_t>({NumThreads(num_threads), by_rows, by_pixels})));
}

// Runs fn(band, y_begin, y_end) for the num_bands bands of the rows [0, height), band 0 on the
// calling thread and every other band on a thread of its own.
template <typename Fn>
void ForEachBand(int height, int num_bands, const Fn& fn) {
  auto run_band = [&](int band) {
    const int y_begin = static_cast<int>(static_cast<int64_t>(height) * band / num_bands);
    const int y_end = static_cast<int>(static_cast<int64_t>(height) * (band + 1) / num_bands);
    fn(band, y_begin, y_end);
  };
  std::vector<std::thread> threads;
  for (int band = 1; band < num_bands; ++band) threads.emplace_back(run_band, band);
  run_band(0);
  for (std::thread& thread : threads) thread.join();
}

// Whether C(x, y) is a maximum over the (2 r + 1)^2 window. Ties: the pixel must be strictly
// larger than the neighbours before it in raster order and at least as large as those after it,
// so that a plateau yields one maximum.
bool IsLocalMaximum(const GrayImage& response, int x, int y, int radius) {
  const float value = response.At(x, y);
  for (int dy = -radius; dy <= radius; ++dy) {
    const float* row = response.Row(y + dy);
    for (int dx = -radius; dx <= radius; ++dx) {
      const float neighbour = row[x + dx];
      const bool before = dy < 0 || (dy == 0 && dx < 0);
      if (before ? !(value > neighbour) : !(value >= neighbour)) return false;
    }
  }
  return true;
}

bool StrongerCorner(const Corner& c1, const Corner& c2) {
  if (c1.strength != c2.strength) return c1.strength > c2.strength;
  if (c1.xy_px.y() != c2.xy_px.y()) return c1.xy_px.y() < c2.xy_px.y();
  return c1.xy_px.x() < c2.xy_px.x();
}

}  // namespace

bool HarrisOptions::Check() const {
  CHECK_OPTION_GT(sigma_d, 0.0);
  CHECK_OPTION_GT(sigma_w, 0.0);
  CHECK_OPTION_GE(k, 0.0);
  CHECK_OPTION_LT(k, 0.25);
  CHECK_OPTION_GE(relative_threshold, 0.0);
  CHECK_OPTION_LE(relative_threshold, 1.0);
  CHECK_OPTION_GE(absolute_threshold, 0.0);
  CHECK_OPTION_GE(nms_radius, 1);
  CHECK_OPTION_GE(max_corners, 0);
  CHECK_OPTION_GT(anms_robustness, 0.0);
  CHECK_OPTION_LE(anms_robustness, 1.0);
  CHECK_OPTION_GE(max_image_size, 0);
  CHECK_OPTION_GE(border_margin_px, 0);
  CHECK_OPTION_GE(subpixel_radius, 1);
  CHECK_OPTION_GT(max_subpixel_offset_px, 0.0);
  return true;
}

namespace internal {

GrayImage ComputeHarrisResponse(const GrayImage& image,
                                const HarrisOptions& options,
                                float* max_response) {
  THROW_CHECK(options.Check());
  THROW_CHECK_GE(image.width, 0);
  THROW_CHECK_GE(image.height, 0);
  THROW_CHECK_EQ(image.data.size(), static_cast<size_t>(image.width) * image.height);
  GrayImage response(image.width, image.height);
  if (max_response != nullptr) *max_response = -std::numeric_limits<float>::infinity();
  if (image.IsEmpty()) return response;

  HarrisKernels kernels;
  kernels.gauss_d = GaussianKernel(options.sigma_d);
  kernels.deriv_d = GaussianDerivativeKernel(options.sigma_d);
  kernels.gauss_w = GaussianKernel(options.sigma_w);
  const float k = static_cast<float>(options.k);

  const int num_bands = NumBands(options.num_threads, image.width, image.height);
  std::vector<float> band_max(num_bands);
  ForEachBand(image.height, num_bands, [&](int band, int y_begin, int y_end) {
    band_max[band] =
        ComputeResponseBand(image, kernels, SelectRowKernels(), k, y_begin, y_end, &response);
  });

  if (max_response != nullptr) *max_response = *std::max_element(band_max.begin(), band_max.end());
  return response;
}

std::vector<Eigen::Vector2i> FindLocalMaxima(
    const GrayImage& response, float threshold, int radius, int margin, int num_threads) {
  THROW_CHECK_GE(radius, 1);
  THROW_CHECK_GE(margin, radius);
  THROW_CHECK_EQ(response.data.size(), static_cast<size_t>(response.width) * response.height);
  const int width = response.width;
  const int height = response.height;
  const int num_columns = width - 2 * margin;
  if (num_columns <= 0 || height <= 2 * margin) return {};

  const RowKernels& loops = SelectRowKernels();
  const int num_bands = NumBands(num_threads, width, height);
  std::vector<std::vector<Eigen::Vector2i>> band_maxima(num_bands);
  ForEachBand(height, num_bands, [&](int band, int y_begin, int y_end) {
    std::vector<uint8_t> mask(num_columns);
    std::vector<Eigen::Vector2i>& maxima = band_maxima[band];
    for (int y = std::max(y_begin, margin); y < std::min(y_end, height - margin); ++y) {
      const float* row = response.Row(y) + margin;
      loops.mark_local_maxima(row - width, row, row + width, num_columns, threshold, mask.data());
      // Maxima are rare (about 1 pixel in 100 to 1000): skip 8 unmarked pixels at a time.
      int i = 0;
      while (i < num_columns) {
        uint64_t eight = 1;
        if (i + 8 <= num_columns) std::memcpy(&eight, mask.data() + i, sizeof(eight));
        if (eight == 0) {
          i += 8;
          continue;
        }
        const int x = margin + i;
        if (mask[i] != 0 && (radius == 1 || IsLocalMaximum(response, x, y, radius))) {
          maxima.emplace_back(x, y);
        }
        ++i;
      }
    }
  });
  std::vector<Eigen::Vector2i> maxima = std::move(band_maxima[0]);
  for (int band = 1; band < num_bands; ++band) {
    maxima.insert(maxima.end(), band_maxima[band].begin(), band_maxima[band].end());
  }
  return maxima;
}

bool FitQuadraticMaximum(
    const GrayImage& response, int x, int y, int radius, Eigen::Vector2d* offset, double* value) {
  THROW_CHECK_GE(radius, 1);
  THROW_CHECK(x >= radius && y >= radius && x + radius < response.width &&
              y + radius < response.height);
  // Least-squares fit of q(u, v) = q0 + gu u + gv v + huu u^2 / 2 + huv u v + hvv v^2 / 2 to the
  // samples c(u, v) = C(x + u, y + v), u, v in [-r, r]. With m = mean(u^2) over [-r, r], the basis
  // {1, u, v, u^2 - m, u v, v^2 - m} is orthogonal on that grid, so each coefficient is a separate
  // projection:
  //   gu = sum(u c) / sum(u^2),  gv = sum(v c) / sum(v^2),  huv = sum(u v c) / sum(u^2 v^2),
  //   huu / 2 = sum((u^2 - m) c) / sum((u^2 - m)^2),  hvv likewise,
  //   q(u, v) = mean(c) + gu u + gv v + huu (u^2 - m) / 2 + huv u v + hvv (v^2 - m) / 2.
  // For r = 1 (3x3): gu = (right - left column sums) / 6, huu = (left + right - 2 middle) / 3,
  // huv = (c(1, 1) - c(-1, 1) - c(1, -1) + c(-1, -1)) / 4.
  // Stationary point: H o = -g with H = [huu, huv; huv, hvv]; a maximum iff H is negative definite.
  const int n = 2 * radius + 1;
  double m = 0.0;
  for (int u = -radius; u <= radius; ++u) m += u * u;
  m /= n;
  double sum = 0.0;
  double sum_u = 0.0;
  double sum_v = 0.0;
  double sum_uu = 0.0;
  double sum_vv = 0.0;
  double sum_uv = 0.0;
  double norm_u = 0.0;   // sum(u^2)
  double norm_uu = 0.0;  // sum((u^2 - m)^2)
  double norm_uv = 0.0;  // sum(u^2 v^2)
  for (int v = -radius; v <= radius; ++v) {
    const float* row = response.Row(y + v);
    for (int u = -radius; u <= radius; ++u) {
      const double c = row[x + u];
      sum += c;
      sum_u += u * c;
      sum_v += v * c;
      sum_uu += (u * u - m) * c;
      sum_vv += (v * v - m) * c;
      sum_uv += u * v * c;
      norm_u += u * u;
      norm_uu += (u * u - m) * (u * u - m);
      norm_uv += static_cast<double>(u * u) * (v * v);
    }
  }
  const double gu = sum_u / norm_u;
  const double gv = sum_v / norm_u;
  const double huu = 2.0 * sum_uu / norm_uu;
  const double hvv = 2.0 * sum_vv / norm_uu;
  const double huv = sum_uv / norm_uv;
  const double det = huu * hvv - huv * huv;
  if (!(huu < 0.0 && det > 0.0)) return false;
  const double ou = -(hvv * gu - huv * gv) / det;
  const double ov = -(huu * gv - huv * gu) / det;
  *offset = Eigen::Vector2d(ou, ov);
  *value = sum / (n * n) + gu * ou + gv * ov + 0.5 * huu * (ou * ou - m) + huv * ou * ov +
           0.5 * hvv * (ov * ov - m);
  return true;
}

std::vector<Corner> AdaptiveNonMaximalSuppression(const std::vector<Corner>& corners,
                                                  double robustness,
                                                  int num_to_keep) {
  THROW_CHECK_GT(robustness, 0.0);
  const int num_corners = static_cast<int>(corners.size());
  if (num_to_keep >= num_corners) return corners;
  if (num_to_keep <= 0) return {};
  for (int i = 1; i < num_corners; ++i) {
    THROW_CHECK_LE(corners[i].strength, corners[i - 1].strength);
  }

  // Uniform grid over the corners' bounding box.
  Eigen::Vector2d min_xy = corners[0].xy_px;
  Eigen::Vector2d max_xy = corners[0].xy_px;
  for (const Corner& corner : corners) {
    min_xy = min_xy.cwiseMin(corner.xy_px);
    max_xy = max_xy.cwiseMax(corner.xy_px);
  }
  const Eigen::Vector2d extent = (max_xy - min_xy).cwiseMax(1.0);
  double cell_size = std::sqrt(extent.x() * extent.y() * kAnmsCornersPerCell / num_corners);
  cell_size = std::max(
      {cell_size, extent.x() / kAnmsMaxCellsPerAxis, extent.y() / kAnmsMaxCellsPerAxis, 1e-6});
  const int grid_width = static_cast<int>(extent.x() / cell_size) + 1;
  const int grid_height = static_cast<int>(extent.y() / cell_size) + 1;
  std::vector<std::vector<int>> grid(static_cast<size_t>(grid_width) * grid_height);
  auto cell_of = [&](const Eigen::Vector2d& xy) {
    const int gx = std::min(grid_width - 1, static_cast<int>((xy.x() - min_xy.x()) / cell_size));
    const int gy = std::min(grid_height - 1, static_cast<int>((xy.y() - min_xy.y()) / cell_size));
    return Eigen::Vector2i(gx, gy);
  };

  // Corners are visited by decreasing strength; before corner i, all corners j with
  // C_i < robustness C_j are in the grid (they form a prefix of the list), then the nearest one is
  // found by searching rings of cells around i's cell until no closer corner can exist.
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  std::vector<double> squared_radius(num_corners, kInfinity);
  int num_inserted = 0;
  for (int i = 0; i < num_corners; ++i) {
    while (num_inserted < i && corners[i].strength < robustness * corners[num_inserted].strength) {
      const Eigen::Vector2i cell = cell_of(corners[num_inserted].xy_px);
      grid[static_cast<size_t>(cell.y()) * grid_width + cell.x()].push_back(num_inserted);
      ++num_inserted;
    }
    if (num_inserted == 0) continue;

    const Eigen::Vector2d& xy = corners[i].xy_px;
    const Eigen::Vector2i cell = cell_of(xy);
    double best = kInfinity;
    for (int ring = 0;; ++ring) {
      // Every corner outside the block of rings < ring is at least this far away.
      const double gap = std::min({xy.x() - (min_xy.x() + (cell.x() - ring + 1) * cell_size),
                                   min_xy.x() + (cell.x() + ring) * cell_size - xy.x(),
                                   xy.y() - (min_xy.y() + (cell.y() - ring + 1) * cell_size),
                                   min_xy.y() + (cell.y() + ring) * cell_size - xy.y()});
      if (ring > 0 && gap > 0.0 && gap * gap >= best) break;
      const int x0 = cell.x() - ring;
      const int x1 = cell.x() + ring;
      const int y0 = cell.y() - ring;
      const int y1 = cell.y() + ring;
      if (x0 < 0 && y0 < 0 && x1 >= grid_width && y1 >= grid_height) break;
      for (int gy = std::max(y0, 0); gy <= std::min(y1, grid_height - 1); ++gy) {
        const bool full_row = (gy == y0 || gy == y1);
        const int step = full_row ? 1 : std::max(1, x1 - x0);
        for (int gx = x0; gx <= x1; gx += step) {
          if (gx < 0 || gx >= grid_width) continue;
          for (const int j : grid[static_cast<size_t>(gy) * grid_width + gx]) {
            best = std::min(best, (corners[j].xy_px - xy).squaredNorm());
          }
        }
      }
    }
    squared_radius[i] = best;
  }

  std::vector<int> order(num_corners);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int i, int j) {
    return squared_radius[i] > squared_radius[j];
  });
  order.resize(num_to_keep);
  std::sort(order.begin(), order.end());
  std::vector<Corner> kept;
  kept.reserve(num_to_keep);
  for (const int i : order) kept.push_back(corners[i]);
  return kept;
}

}  // namespace internal

std::vector<Corner> DetectHarrisCorners(const GrayImage& image, const HarrisOptions& options) {
  THROW_CHECK(options.Check());
  THROW_CHECK_GE(image.width, 0);
  THROW_CHECK_GE(image.height, 0);
  THROW_CHECK_EQ(image.data.size(), static_cast<size_t>(image.width) * image.height);

  if (options.max_image_size > 0 && std::max(image.width, image.height) > options.max_image_size) {
    Eigen::Vector2d scale;
    const GrayImage small = DownscaleGrayImage(image, options.max_image_size, &scale);
    HarrisOptions small_options = options;
    small_options.max_image_size = 0;
    std::vector<Corner> corners = DetectHarrisCorners(small, small_options);
    // Corner-origin convention: x_small = scale x_full exactly, so divide.
    for (Corner& corner : corners) corner.xy_px = corner.xy_px.cwiseQuotient(scale);
    return corners;
  }
  if (image.width < 3 || image.height < 3) return {};

  float max_response = 0.0f;
  const GrayImage response = internal::ComputeHarrisResponse(image, options, &max_response);
  if (!(max_response > 0.0f)) return {};
  const float threshold = static_cast<float>(
      std::max({options.absolute_threshold, options.relative_threshold * max_response, 0.0}));

  const int margin =
      std::max({options.border_margin_px, options.nms_radius, options.subpixel_radius, 1});
  const double max_offset_squared = options.max_subpixel_offset_px * options.max_subpixel_offset_px;
  const std::vector<Eigen::Vector2i> maxima = internal::FindLocalMaxima(
      response, threshold, options.nms_radius, margin, options.num_threads);
  std::vector<Corner> corners;
  corners.reserve(maxima.size());
  for (const Eigen::Vector2i& pixel : maxima) {
    Eigen::Vector2d offset;
    double peak_value = 0.0;
    if (!internal::FitQuadraticMaximum(
            response, pixel.x(), pixel.y(), options.subpixel_radius, &offset, &peak_value)) {
      continue;
    }
    if (offset.squaredNorm() > max_offset_squared) continue;
    Corner corner;
    // Pixel (x, y) has its centre at (x + 0.5, y + 0.5) in COLMAP's convention.
    corner.xy_px = Eigen::Vector2d(pixel.x() + 0.5, pixel.y() + 0.5) + offset;
    corner.strength = peak_value;
    corners.push_back(corner);
  }
  std::sort(corners.begin(), corners.end(), StrongerCorner);

  if (options.max_corners > 0 && static_cast<int>(corners.size()) > options.max_corners) {
    if (options.adaptive_nms) {
      corners = internal::AdaptiveNonMaximalSuppression(
          corners, options.anms_robustness, options.max_corners);
    } else {
      corners.resize(options.max_corners);
    }
  }
  return corners;
}

}  // namespace varcal
