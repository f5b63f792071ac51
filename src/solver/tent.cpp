#include "solver/tent.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>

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

/// The transpose of a list of taps: per coarse sample, the fine samples it receives from and
/// their weights (CSR), in the order a pass over the fine samples spreads them (j0 then j1).
struct Gather {
  std::vector<uint32_t> first;
  std::vector<int> sample;
  std::vector<double> weight;
};

Gather gatherOf(const std::vector<Tap>& taps) {
  const int n = int(taps.size()), m = (n + 1) / 2;
  Gather g;
  g.first.assign(size_t(m) + 1, 0);
  for (const Tap& t : taps) {
    ++g.first[size_t(t.j0) + 1];
    ++g.first[size_t(t.j1) + 1];
  }
  for (size_t j = 1; j < g.first.size(); ++j) g.first[j] += g.first[j - 1];
  g.sample.resize(g.first.back());
  g.weight.resize(g.first.back());
  std::vector<uint32_t> at(g.first.begin(), g.first.end() - 1);
  for (int i = 0; i < n; ++i) {
    const Tap& t = taps[size_t(i)];
    g.sample[at[size_t(t.j0)]] = i;
    g.weight[at[size_t(t.j0)]++] = t.w0;
    g.sample[at[size_t(t.j1)]] = i;
    g.weight[at[size_t(t.j1)]++] = t.w1;
  }
  return g;
}

}  // namespace

PixelRect PixelRect::shrunk(int w, int h) const {
  if (empty()) return {};
  // Taps are monotone in the fine sample: the first sample's lower tap and the last one's
  // upper tap bound every tap between.
  auto range = [](int lo, int hi, int n, int& c0, int& c1) {
    const int m = (n + 1) / 2;
    auto tap = [m](int i, bool upper) {
      const int low = i % 2 == 0 ? i / 2 - 1 : i / 2;
      return std::clamp(upper ? low + 1 : low, 0, m - 1);
    };
    c0 = tap(lo, false);
    c1 = tap(hi - 1, true) + 1;
  };
  PixelRect r;
  range(x0, x1, w, r.x0, r.x1);
  range(y0, y1, h, r.y0, r.y1);
  return r;
}

void shrinkByTwo(const std::vector<double>& img, int w, int h, std::vector<double>& out,
                 std::vector<double>& rows) {
  shrinkByTwo(img, w, h, out, rows, PixelRect::whole(w, h));
}

void shrinkByTwo(const std::vector<double>& img, int w, int h, std::vector<double>& out,
                 std::vector<double>& rows, const PixelRect& in) {
  const int w2 = (w + 1) / 2, h2 = (h + 1) / 2;
  const Gather gx = gatherOf(linearTaps(w)), gy = gatherOf(linearTaps(h));
  rows.resize(size_t(w2) * h);
  out.resize(size_t(w2) * h2);
  if (in.empty()) return;
  const PixelRect o = in.shrunk(w, h);
  // Rows on their own tasks, then the output's rows on theirs, each output value summed from
  // zero over the samples its tent covers, in the order of those samples: the same sums on
  // any thread count, and the same bits as spreading every sample onto its two taps in turn.
  // Samples outside `in` are zero and left out (adding a zero changes no sum).
  tbb::parallel_for(tbb::blocked_range<int>(in.y0, in.y1, 16), [&](const auto& ys) {
    for (int y = ys.begin(); y < ys.end(); ++y) {
      const double* src = &img[size_t(y) * w];
      double* row = &rows[size_t(y) * w2];
      for (int j = o.x0; j < o.x1; ++j) {
        double v = 0.0;
        for (uint32_t k = gx.first[size_t(j)]; k < gx.first[size_t(j) + 1]; ++k)
          if (const int i = gx.sample[k]; i >= in.x0 && i < in.x1) v += gx.weight[k] * src[i];
        row[j] = v;
      }
    }
  });
  tbb::parallel_for(tbb::blocked_range<int>(o.y0, o.y1, 8), [&](const auto& js) {
    for (int j = js.begin(); j < js.end(); ++j) {
      double* dst = &out[size_t(j) * w2];
      std::fill(dst + o.x0, dst + o.x1, 0.0);
      for (uint32_t k = gy.first[size_t(j)]; k < gy.first[size_t(j) + 1]; ++k) {
        const int y = gy.sample[k];
        if (y < in.y0 || y >= in.y1) continue;
        const double wk = gy.weight[k];
        const double* row = &rows[size_t(y) * w2];
        for (int x = o.x0; x < o.x1; ++x) dst[x] += wk * row[x];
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
  addGrownByTwo(coarse, w, h, fine, rows, PixelRect::whole(w, h));
}

void addGrownByTwo(const std::vector<double>& coarse, int w, int h, std::vector<double>& fine,
                   std::vector<double>& rows, const PixelRect& out) {
  const int w2 = (w + 1) / 2;
  const std::vector<Tap> tx = linearTaps(w), ty = linearTaps(h);
  rows.resize(size_t(w2) * h);
  if (out.empty()) return;
  const PixelRect c = out.shrunk(w, h);
  tbb::parallel_for(tbb::blocked_range<int>(out.y0, out.y1, 16), [&](const auto& ys) {
    for (int y = ys.begin(); y < ys.end(); ++y) {
      const Tap& t = ty[size_t(y)];
      const double* c0 = &coarse[size_t(t.j0) * w2];
      const double* c1 = &coarse[size_t(t.j1) * w2];
      double* row = &rows[size_t(y) * w2];
      for (int x = c.x0; x < c.x1; ++x) row[x] = t.w0 * c0[x] + t.w1 * c1[x];
      double* dst = &fine[size_t(y) * w];
      for (int x = out.x0; x < out.x1; ++x) {
        const Tap& u = tx[size_t(x)];
        dst[x] += u.w0 * row[u.j0] + u.w1 * row[u.j1];
      }
    }
  });
}

}  // namespace caustica
