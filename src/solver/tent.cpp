#include "solver/tent.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstddef>

namespace caustica {
namespace {

/// Fine sample i of n interpolates coarse samples j0 and j1 ((n + 1) / 2 of them).
struct Tap {
  int j0, j1;
  double w0, w1;
};

std::vector<Tap> linearTaps(int n) {
  const int m = (n + 1) / 2;
  std::vector<Tap> taps(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    // Centre (i + 1/2) / 2 - 1/2 = i / 2 - 1/4 coarse pixels: 1/4 and 3/4 of the way on.
    const bool even = i % 2 == 0;
    const int lo = even ? i / 2 - 1 : i / 2;
    const double w_hi = even ? 0.75 : 0.25;
    taps[size_t(i)] = {std::clamp(lo, 0, m - 1), std::clamp(lo + 1, 0, m - 1), 1 - w_hi, w_hi};
  }
  return taps;
}

}  // namespace

void shrinkByTwo(const std::vector<double>& img, int w, int h, std::vector<double>& out,
                 std::vector<double>& rows) {
  const int w2 = (w + 1) / 2, h2 = (h + 1) / 2;
  const std::vector<Tap> tx = linearTaps(w), ty = linearTaps(h);
  rows.assign(size_t(w2) * h, 0.0);
  out.assign(size_t(w2) * h2, 0.0);
  // Rows on their own tasks, then columns on theirs: every sum in the same order on any
  // thread count.
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& ys) {
    for (int y = ys.begin(); y < ys.end(); ++y) {
      const double* in = &img[size_t(y) * w];
      double* row = &rows[size_t(y) * w2];
      for (int x = 0; x < w; ++x) {
        const Tap& t = tx[size_t(x)];
        row[t.j0] += t.w0 * in[x];
        row[t.j1] += t.w1 * in[x];
      }
    }
  });
  tbb::parallel_for(tbb::blocked_range<int>(0, w2, 64), [&](const tbb::blocked_range<int>& xs) {
    for (int y = 0; y < h; ++y) {
      const Tap& t = ty[size_t(y)];
      const double* row = &rows[size_t(y) * w2];
      double* o0 = &out[size_t(t.j0) * w2];
      double* o1 = &out[size_t(t.j1) * w2];
      for (int x = xs.begin(); x < xs.end(); ++x) {
        o0[x] += t.w0 * row[x];
        o1[x] += t.w1 * row[x];
      }
    }
  });
}

std::vector<double> shrinkByTwo(const std::vector<double>& img, int w, int h) {
  std::vector<double> out, scratch;
  shrinkByTwo(img, w, h, out, scratch);
  return out;
}

void addGrownByTwo(const std::vector<double>& coarse, int w, int h, std::vector<double>& fine,
                   std::vector<double>& rows) {
  const int w2 = (w + 1) / 2;
  const std::vector<Tap> tx = linearTaps(w), ty = linearTaps(h);
  rows.resize(size_t(w2) * h);
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& ys) {
    for (int y = ys.begin(); y < ys.end(); ++y) {
      const Tap& t = ty[size_t(y)];
      const double* c0 = &coarse[size_t(t.j0) * w2];
      const double* c1 = &coarse[size_t(t.j1) * w2];
      double* row = &rows[size_t(y) * w2];
      for (int x = 0; x < w2; ++x) row[x] = t.w0 * c0[x] + t.w1 * c1[x];
      double* out = &fine[size_t(y) * w];
      for (int x = 0; x < w; ++x) {
        const Tap& u = tx[size_t(x)];
        out[x] += u.w0 * row[u.j0] + u.w1 * row[u.j1];
      }
    }
  });
}

}  // namespace caustica
