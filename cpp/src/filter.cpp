#include "commfield/filter.hpp"

#include "commfield/bits.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>

#include "commfield/validation.hpp"

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace commfield {

namespace {

// A map of the grid's shape filled with v, its memory backed by huge pages where the
// system grants them (Linux: madvise before the first touch). With many robots the
// filters' maps are hundreds of MB updated a disk at a time, a row per 4 kB page: huge pages
// spare the address translations.
GridMap huge_map(const Grid& g, double v) {
  GridMap m(g.nx(), g.ny());
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr std::uintptr_t kHuge = std::uintptr_t{1} << 21;
  const auto begin = reinterpret_cast<std::uintptr_t>(m.data());
  const std::uintptr_t end = begin + static_cast<std::uintptr_t>(m.size()) * sizeof(double);
  const std::uintptr_t a = (begin + kHuge - 1) & ~(kHuge - 1), b = end & ~(kHuge - 1);
  if (b > a) (void)madvise(reinterpret_cast<void*>(a), b - a, MADV_HUGEPAGE);  // advice only
#endif
  m.setConstant(v);
  return m;
}

}  // namespace

FusionFilter::FusionFilter(const Grid& g, double P0) : grid_(g) {
  require_positive("P0", P0);
  info_ = huge_map(g, 1.0 / P0);
  y_ = huge_map(g, 0.0);
  region_ = huge_map(g, 1.0);
  region_size_ = g.size();
  // The sum of P0 over the grid, the same as the step-by-step sum of P from scratch.
  const double p = 1.0 / info_(0, 0);
  sum_P_ = 0.0;
  for (long k = 0; k < g.size(); ++k) sum_P_ += p;
  sum_P_region_ = sum_P_;
}

void FusionFilter::observe(const Disk& disk, double dt, const GridMap& s, Rng& rng) {
  const long n = disk.n_cells();
  if (n == 0) return;
  if (static_cast<long>(normals_.size()) < n) {
    normals_.resize(static_cast<std::size_t>(n));
    dP_.resize(static_cast<std::size_t>(n));
    dPr_.resize(static_cast<std::size_t>(n));
  }
  rng.fill_normal(normals_.data(), static_cast<std::size_t>(n));
  const double sqrt_dt = std::sqrt(dt);
  const long ny = grid_.ny();
  long off = 0;
  for (const DiskRow& r : disk.rows()) {
    const long base = r.i * ny;
    double* I = info_.data() + base;
    double* Y = y_.data() + base;
    const double* S = s.data() + base;
    const double* M = region_.data() + base;
    const long o = off - r.j0;
    const double* V = normals_.data() + o;
    const double* PS = disk.psi() + o;
    const double* SP = disk.sqrt_psi() + o;
    double* DP = dP_.data() + o;
    double* DPR = dPr_.data() + o;
    // Distinct arrays, no reduction in the row loop: it vectorises however short the row.
#pragma omp simd
    for (int j = r.j0; j < r.j1; ++j) {
      const double w = PS[j] * dt;
      // w z = w s + w v with v ~ N(0, 1/w): w v = sqrt(w) N(0, 1).
      const double sw = SP[j] * sqrt_dt;
      const double i_old = I[j];
      const double i_new = i_old + w;
      Y[j] += w * S[j] + sw * V[j];
      I[j] = i_new;
      const double dP = -w / (i_old * i_new);  // 1/i_new - 1/i_old, <= 0
      DP[j] = dP;
      DPR[j] = M[j] * dP;
    }
    off += r.j1 - r.j0;
  }
  // One reduction over the whole disk, in an order fixed at compile time (a build gives the
  // same sums run after run).
  double dsum = 0.0, dsum_region = 0.0;
  const double* DP = dP_.data();
  const double* DPR = dPr_.data();
#pragma omp simd reduction(+ : dsum, dsum_region)
  for (long t = 0; t < n; ++t) {
    dsum += DP[t];
    dsum_region += DPR[t];
  }
  sum_P_ += dsum;
  sum_P_region_ += dsum_region;
  if (has_free_) {
    // Its own pass over the disk's changes, so the sums above stay as they were without it.
    double dsum_free = 0.0;
    long t = 0;
    for (const DiskRow& r : disk.rows()) {
      const double* F = free_.data() + r.i * ny;
      for (int j = r.j0; j < r.j1; ++j, ++t) dsum_free += F[j] * DP[t];
    }
    sum_P_free_ += dsum_free;
  }
}

void prefetch_disk(const double* map, long ny, const Disk& disk) {
  for (const DiskRow& r : disk.rows()) {
    if (r.j1 <= r.j0) continue;
    const char* p = reinterpret_cast<const char*>(map + r.i * ny + r.j0);
    const char* e = reinterpret_cast<const char*>(map + r.i * ny + (r.j1 - 1));
    for (; p < e; p += 64) __builtin_prefetch(p, 1, 3);
    __builtin_prefetch(e, 1, 3);
  }
}

void FusionFilter::prefetch(const Disk& disk, const GridMap& s) const {
  const long ny = grid_.ny();
  prefetch_disk(info_.data(), ny, disk);
  prefetch_disk(y_.data(), ny, disk);
  prefetch_disk(s.data(), ny, disk);
  prefetch_disk(region_.data(), ny, disk);
}

void FusionFilter::set_region(const BoolMapRef& mask) {
  require_grid_shape(mask, grid_, "region mask");
  region_size_ = 0;
  sum_P_region_ = 0.0;
  double* R = region_.data();
  const double* I = info_.data();
  for (long q = 0; q < grid_.size(); ++q) {
    const bool in = mask.data()[q];
    R[q] = in ? 1.0 : 0.0;
    if (in) {
      ++region_size_;
      sum_P_region_ += 1.0 / I[q];
    }
  }
}

void FusionFilter::set_free(const BoolMapRef& mask) {
  require_grid_shape(mask, grid_, "free mask");
  free_ = GridMap::Zero(grid_.nx(), grid_.ny());
  free_size_ = 0;
  sum_P_free_ = 0.0;
  double* F = free_.data();
  const double* I = info_.data();
  for (long q = 0; q < grid_.size(); ++q) {
    if (mask.data()[q]) {
      F[q] = 1.0;
      ++free_size_;
      sum_P_free_ += 1.0 / I[q];
    }
  }
  has_free_ = true;
}

GridMap FusionFilter::P() const { return info_.cwiseInverse(); }

GridMap FusionFilter::s_hat() const { return y_.cwiseQuotient(info_); }

LocalAssessment::LocalAssessment(const Grid& g, double P0) : grid_(g) {
  require_positive("P0", P0);
  info_ = GridMap::Constant(g.nx(), g.ny(), 1.0 / P0);
}

void add_disk_information(double* info, long ny, const DiskRow* rows, std::size_t n_rows,
                          const double* psi, double dt) {
  long off = 0;
  for (std::size_t k = 0; k < n_rows; ++k) {
    const DiskRow& r = rows[k];
    double* I = info + r.i * ny;
    const double* PS = psi + off - r.j0;
#pragma omp simd
    for (int j = r.j0; j < r.j1; ++j) I[j] += PS[j] * dt;
    off += r.j1 - r.j0;
  }
}

void LocalAssessment::observe(const Disk& disk, double dt) {
  const auto rows = disk.rows();
  add_disk_information(info_.data(), grid_.ny(), rows.begin(), rows.size(), disk.psi(), dt);
}

GridMap LocalAssessment::P() const { return info_.cwiseInverse(); }

// ---------------------------------------------------------------------------------- team

LocalAssessments::LocalAssessments(const Grid& g, double P0, int n_maps, int n_robots, int batch,
                                   Order order)
    : grid_(g), n_robots_(n_robots), batch_(batch), order_(order) {
  require_positive("P0", P0);
  require_at_least_one("n_maps", n_maps);
  require_at_least_one("n_robots", n_robots);
  if (batch == 0) batch_ = batch = order == Order::Regrouped ? 64 : 16;
  require_at_least_one("batch", batch);
  info_.reserve(static_cast<std::size_t>(n_maps));
  for (int m = 0; m < n_maps; ++m) info_.push_back(huge_map(g, 1.0 / P0));
  waiting_.resize(static_cast<std::size_t>(n_maps));
  if (n_maps > 1)
    ring_.resize(static_cast<std::size_t>(batch) * static_cast<std::size_t>(n_robots));
  if (n_maps > 1 && order == Order::Regrouped) {
    words_ = (static_cast<std::size_t>(batch) + 63) / 64;
    masks_.assign(static_cast<std::size_t>(n_maps) * static_cast<std::size_t>(n_robots) * words_, 0);
    sender_box_.resize(static_cast<std::size_t>(n_robots));
  }
}

LocalAssessments::Box LocalAssessments::box_of(const Disk& disk) {
  Box b;
  bool first = true;
  for (const DiskRow& r : disk.rows()) {
    if (r.j1 <= r.j0) continue;
    if (first) {
      b = {r.i, r.i, r.j0, r.j1 - 1};
      first = false;
    } else {
      b.i0 = std::min(b.i0, r.i);
      b.i1 = std::max(b.i1, r.i);
      b.j0 = std::min(b.j0, r.j0);
      b.j1 = std::max(b.j1, r.j1 - 1);
    }
  }
  return b;
}

void LocalAssessments::widen(Box& b, const Box& o) {
  if (o.i1 < o.i0) return;
  if (b.i1 < b.i0) {
    b = o;
    return;
  }
  b.i0 = std::min(b.i0, o.i0);
  b.i1 = std::max(b.i1, o.i1);
  b.j0 = std::min(b.j0, o.j0);
  b.j1 = std::max(b.j1, o.j1);
}

void LocalAssessments::observe(int m, const Disk& disk, double dt) {
  run_all(m);  // anything waiting comes first
  const auto rows = disk.rows();
  add_disk_information(info_[static_cast<std::size_t>(m)].data(), grid_.ny(), rows.begin(),
                       rows.size(), disk.psi(), dt);
}

void LocalAssessments::begin_step() {
  if (ring_.empty()) return;
  ++step_;
  if (++step_in_batch_ == batch_) {
    if (order_ == Order::Regrouped) {
      fuse_all();
      std::fill(sender_box_.begin(), sender_box_.end(), Box{});
    } else {
      for (int m = 0; m < size(); ++m) run_all(m);
    }
    step_in_batch_ = 0;
  }
}

LocalAssessments::Stamp& LocalAssessments::stamp_of(int j) {
  return ring_[static_cast<std::size_t>(step_in_batch_) * static_cast<std::size_t>(n_robots_) +
               static_cast<std::size_t>(j)];
}

void LocalAssessments::post(int j, const Disk& disk) {
  if (ring_.empty()) throw std::logic_error("LocalAssessments::post: one map takes observe()");
  if (step_in_batch_ < 0) throw std::logic_error("LocalAssessments::post before begin_step");
  Stamp& s = stamp_of(j);
  const auto rows = disk.rows();
  s.rows.assign(rows.begin(), rows.end());
  s.n_cells = disk.n_cells();
  // Regrouped, the quartic without occlusion: Psi is recomputed from the rows when needed
  // (fewer bytes to keep than Psi itself: a large team's batch of disks stays in cache).
  s.recompute = order_ == Order::Regrouped && disk.sensing().is_quartic() && !disk.occludes();
  if (s.recompute) {
    s.x = disk.x();
    s.y = disk.y();
    s.alpha = disk.sensing().alpha();
    s.r2 = disk.sensing().dmax() * disk.sensing().dmax();
    s.psi.clear();
  } else {
    s.psi.assign(disk.psi(), disk.psi() + disk.n_cells());
  }
  s.box = box_of(disk);
  s.step = step_;
  s.dt = std::numeric_limits<double>::quiet_NaN();  // no receiver yet
  if (order_ == Order::Regrouped) widen(sender_box_[static_cast<std::size_t>(j)], s.box);
}

void LocalAssessments::receive(int m, int j, double dt) {
  Stamp& s = stamp_of(j);
  if (s.step != step_)
    throw std::logic_error("LocalAssessments::receive: robot " + str(j) +
                           " posted no disk this step");
  if (s.n_cells == 0) return;  // an empty disk adds nothing
  if (order_ == Order::Regrouped) {
    // One bit per step: a map takes a posted disk once, with the dt every map takes it with.
    if (std::isnan(s.dt)) {
      s.dt = dt;
    } else if (dt != s.dt) {
      throw std::logic_error("LocalAssessments::receive: robot " + str(j) +
                             "'s disk of this step was received with dt = " + str(s.dt) +
                             ", got dt = " + str(dt) + " for map " + str(m));
    }
    std::uint64_t& w = mask(m, j)[static_cast<std::size_t>(step_in_batch_) / 64];
    const std::uint64_t bit = std::uint64_t{1} << (step_in_batch_ % 64);
    if (w & bit)
      throw std::logic_error("LocalAssessments::receive: map " + str(m) + " took robot " +
                             str(j) + "'s disk of this step already");
    w |= bit;
    return;
  }
  const std::size_t slot =
      static_cast<std::size_t>(step_in_batch_) * static_cast<std::size_t>(n_robots_) +
      static_cast<std::size_t>(j);
  waiting_[static_cast<std::size_t>(m)].push_back({slot, dt});
}

template <class Out>
void LocalAssessments::psi_rows(const Stamp& s, Out out) const {
  // Disk::place's expressions for the quartic, cell by cell: the same Psi bit for bit.
  const psi_kernel::Quartic k{s.alpha, s.r2, 0.0};
  const double y0 = grid_.y0(), h = grid_.cell(), y = s.y;
  for (const DiskRow& r : s.rows) {
    if (r.j1 <= r.j0) continue;
    const double dx2 = r.dx * r.dx;
    double* PS = out(r) - r.j0;
    for (int j = r.j0; j < r.j1; ++j) {
      const double dy = (y0 + (j + 0.5) * h) - y;
      const double d2 = dx2 + dy * dy;
      PS[j] = k.psi(d2);
    }
  }
}

void LocalAssessments::psi_into(const Stamp& s, double* out) const {
  long off = 0;
  psi_rows(s, [&](const DiskRow& r) {
    double* at = out + off;
    off += r.j1 - r.j0;
    return at;
  });
}

const double* LocalAssessments::psi_of(const Stamp& s) const {
  if (!s.recompute) return s.psi.data();
  if (scratch_.size() < static_cast<std::size_t>(s.n_cells))
    scratch_.resize(static_cast<std::size_t>(s.n_cells));
  psi_into(s, scratch_.data());
  return scratch_.data();
}

void LocalAssessments::apply(int m, const Stamp& s, double dt, const double* psi) const {
  add_disk_information(info_[static_cast<std::size_t>(m)].data(), grid_.ny(), s.rows.data(),
                       s.rows.size(), psi ? psi : psi_of(s), dt);
}

void LocalAssessments::run_all(int m) const {
  if (order_ == Order::Regrouped) {
    fuse_map(m);
    return;
  }
  auto& w = waiting_[static_cast<std::size_t>(m)];
  for (const Item& it : w) apply(m, ring_[it.slot], it.dt, nullptr);
  w.clear();
}

void LocalAssessments::run_reaching(int m, const Box& region) const {
  if (order_ == Order::Regrouped) {  // any order: just the updates that reach the region
    // The senders whose disks of the batch come near the region (no branch per sender),
    // then their waiting disks that reach it.
    near_.resize(static_cast<std::size_t>(n_robots_));
    int* near = near_.data();
    const Box* boxes = sender_box_.data();
    const Box r = region;  // a copy: the stores to near_ cannot change it
    int n_near = 0;
    for (int j = 0; j < n_robots_; ++j) {
      near[n_near] = j;
      n_near += boxes[j].meets(r) ? 1 : 0;
    }
    for (int k = 0; k < n_near; ++k) {
      const int j = near[k];
      std::uint64_t* bits = mask(m, j);
      for_each_bit(bits, words_, [&](int t) {
        const Stamp& s = slot(t, j);
        if (!s.box.overlaps(region)) return;
        apply(m, s, s.dt, nullptr);
        bits[static_cast<std::size_t>(t) / 64] &= ~(std::uint64_t{1} << (t % 64));
      });
    }
    return;
  }
  auto& w = waiting_[static_cast<std::size_t>(m)];
  if (w.empty()) return;
  // Newest to oldest: an update runs if it reaches the region or an update marked after it
  // (so that every cell takes its additions in order); then the marked ones, oldest first.
  mark_.assign(w.size(), 0);
  need_.clear();
  need_.push_back(region);
  bool any = false;
  for (std::size_t k = w.size(); k-- > 0;) {
    const Box& b = ring_[w[k].slot].box;
    for (const Box& n : need_)
      if (b.overlaps(n)) {
        mark_[k] = 1;
        any = true;
        need_.push_back(b);
        break;
      }
  }
  if (!any) return;
  std::size_t keep = 0;
  for (std::size_t k = 0; k < w.size(); ++k) {
    if (mark_[k])
      apply(m, ring_[w[k].slot], w[k].dt, nullptr);
    else
      w[keep++] = w[k];
  }
  w.resize(keep);
}

LocalAssessments::Group LocalAssessments::group(int m, int j) const {
  Group g;
  g.m = m;
  g.j = j;
  for_each_bit(mask(m, j), words_, [&](int t) {
    const Stamp& s = slot(t, j);
    widen(g.box, s.box);
    g.cells += s.n_cells;
    ++g.n;
  });
  return g;
}

bool LocalAssessments::summed(const Group& grp) {
  const long area = static_cast<long>(grp.box.i1 - grp.box.i0 + 1) * (grp.box.j1 - grp.box.j0 + 1);
  // One disk, or disks far apart (a fast robot): the box would cost more than the disks.
  return grp.n > 1 && area <= 2 * grp.cells;
}

void LocalAssessments::prefetch(const Group& grp) const {
  // The map rows the group adds to, so that their memory arrives while the group before
  // is added (with many robots the maps are far larger than any cache): the box of a
  // summed group, else each disk's rows.
  const long ny = grid_.ny();
  const double* info = info_[static_cast<std::size_t>(grp.m)].data();
  auto rows = [&](int i0, int i1, int j0, int j1) {
    for (int i = i0; i <= i1; ++i) {
      const char* p = reinterpret_cast<const char*>(info + static_cast<long>(i) * ny + j0);
      const char* e = reinterpret_cast<const char*>(info + static_cast<long>(i) * ny + j1);
      for (; p < e; p += 64) __builtin_prefetch(p, 1, 3);
      __builtin_prefetch(e, 1, 3);
    }
  };
  if (summed(grp)) {
    rows(grp.box.i0, grp.box.i1, grp.box.j0, grp.box.j1);
    return;
  }
  for_each_bit(mask(grp.m, grp.j), words_, [&](int t) {
    const Box& b = slot(t, grp.j).box;
    rows(b.i0, b.i1, b.j0, b.j1);
  });
}

void LocalAssessments::fuse(const Group& grp) const {
  if (grp.n == 0) return;
  const int m = grp.m, j = grp.j;
  std::uint64_t* bits = mask(m, j);
  if (cached_j_ != j) cache_sender(j);
  const Box& b = cached_box_;
  const double* V = padded_data_;
  const long ny = grid_.ny();
  double* info = info_[static_cast<std::size_t>(m)].data();
  if (!summed(grp)) {
    // Disk by disk, as add_disk_information adds them, Psi from the sender's chunks.
    for_each_bit(bits, words_, [&](int t) {
      const Stamp& s = slot(t, j);
      const double dt = s.dt;
      const Run* run = runs_.data() + runs_of_[static_cast<std::size_t>(t)];
      for (const DiskRow& r : s.rows) {
        if (r.j1 <= r.j0) continue;
        double* I = info + r.i * ny;
        const double* PS = V + run->value + (r.j0 - b.j0) % kChunk - r.j0;
        ++run;
#pragma omp simd
        for (int jj = r.j0; jj < r.j1; ++jj) I[jj] += PS[jj] * dt;
      }
    });
  } else {
    // The group's disks summed on the sender's box (cache_sender's chunks: whole aligned
    // runs of 8 cells, 0 outside a disk, so x + 0 dt = x there), cell by cell in step order,
    // then added to the map over the group's box (x + 0 = x where no disk reached).
    const Box& u = grp.box;
    const long stride = cached_stride_;
    const std::size_t need =
        static_cast<std::size_t>(b.i1 - b.i0 + 1) * static_cast<std::size_t>(stride);
    double* S = aligned_chunks(sum_, need);
    const long q0 = (u.j0 - b.j0) / kChunk, q1 = (u.j1 - b.j0) / kChunk;
    for (int i = u.i0; i <= u.i1; ++i)
      std::fill_n(S + static_cast<long>(i - b.i0) * stride + q0 * kChunk, (q1 - q0 + 1) * kChunk,
                  0.0);
    for_each_bit(bits, words_, [&](int t) {
      const double dt = slot(t, j).dt;
      const std::size_t end = runs_of_[static_cast<std::size_t>(t) + 1];
      for (std::size_t k = runs_of_[static_cast<std::size_t>(t)]; k < end; ++k) {
        const Run& r = runs_[k];
        double* SS = S + r.at;
        const double* PS = V + r.value;
        for (long c = 0; c < r.n; ++c, SS += kChunk, PS += kChunk)
#pragma omp simd
          for (int e = 0; e < kChunk; ++e) SS[e] += PS[e] * dt;
      }
    });
    const long w = u.j1 - u.j0 + 1;
    for (int i = u.i0; i <= u.i1; ++i) {
      double* I = info + static_cast<long>(i) * ny + u.j0;
      const double* SS = S + static_cast<long>(i - b.i0) * stride + (u.j0 - b.j0);
#pragma omp simd
      for (long k = 0; k < w; ++k) I[k] += SS[k];
    }
  }
  std::fill(bits, bits + words_, std::uint64_t{0});
}

namespace {
bool any_bit(const std::uint64_t* words, std::size_t n) {
  for (std::size_t w = 0; w < n; ++w)
    if (words[w]) return true;
  return false;
}
}  // namespace

void LocalAssessments::fuse_map(int m) const {
  // Sender by sender, each sender's updates in step order; the next group's map rows asked
  // for while one is added.
  Group prev;
  for (int j = 0; j < n_robots_; ++j) {
    if (!any_bit(mask(m, j), words_)) continue;
    const Group g = group(m, j);
    prefetch(g);
    fuse(prev);
    prev = g;
  }
  fuse(prev);
  cached_j_ = -1;  // a later step posts more disks
}

void LocalAssessments::fuse_all() const {
  // Sender-major: a sender's disks stay in cache while every map that received them takes
  // their sum; maps in order. A sender's disks are laid out (cache_sender, recomputed Psi
  // among them) once for all its receivers.
  Group prev;
  for (int j = 0; j < n_robots_; ++j) {
    for (int m = 0; m < size(); ++m) {
      if (!any_bit(mask(m, j), words_)) continue;
      const Group g = group(m, j);
      prefetch(g);
      fuse(prev);
      prev = g;
    }
  }
  fuse(prev);
  cached_j_ = -1;
}

double* LocalAssessments::aligned_chunks(std::vector<double>& v, std::size_t n) {
  // Room for n values from a 64-byte boundary (a chunk of 8 doubles per cache line).
  constexpr std::size_t kLine = 64 / sizeof(double);  // at most kLine - 1 values skipped
  if (v.size() < n + kLine) v.resize(n + kLine);
  const auto a = reinterpret_cast<std::uintptr_t>(v.data());
  return v.data() + ((64 - a % 64) % 64) / sizeof(double);
}

void LocalAssessments::cache_sender(int j) const {
  // The sender's disks of this batch: the stamps posted since it began (older slots are
  // stale, and no bit names them).
  const long first = step_ - step_in_batch_;
  auto current = [&](const Stamp& s) { return s.step >= first && s.n_cells > 0; };
  // Each disk row as a run of whole chunks of kChunk cells on the sender's box (the union
  // of its disks of the batch, rows of cached_stride_ cells), Psi in the row's cells and 0
  // around them.
  const Box& b = sender_box_[static_cast<std::size_t>(j)];
  cached_box_ = b;
  cached_stride_ = (static_cast<long>(b.j1 - b.j0 + 1) + kChunk - 1) / kChunk * kChunk;
  runs_.clear();
  runs_of_.assign(static_cast<std::size_t>(batch_) + 1, 0);
  long values = 0;
  for (int t = 0; t < batch_; ++t) {
    runs_of_[static_cast<std::size_t>(t)] = runs_.size();
    const Stamp& s = slot(t, j);
    if (!current(s)) continue;
    for (const DiskRow& r : s.rows) {
      if (r.j1 <= r.j0) continue;
      const int qa = (r.j0 - b.j0) / kChunk, qb = (r.j1 - 1 - b.j0) / kChunk;
      runs_.push_back({static_cast<long>(r.i - b.i0) * cached_stride_ + qa * kChunk, values,
                       static_cast<long>(qb - qa + 1)});
      values += static_cast<long>(qb - qa + 1) * kChunk;
    }
  }
  runs_of_[static_cast<std::size_t>(batch_)] = runs_.size();
  padded_data_ = aligned_chunks(padded_, static_cast<std::size_t>(values));
  for (int t = 0; t < batch_; ++t) {
    const Stamp& s = slot(t, j);
    if (!current(s)) continue;
    // Row by row: 0 before and after the row's cells in its chunks, its Psi in between
    // (recomputed, or the stamp's).
    const Run* run = runs_.data() + runs_of_[static_cast<std::size_t>(t)];
    auto row = [&](const DiskRow& r) {
      // The chunks between the first and the last hold the row's cells only.
      double* V = padded_data_ + run->value;
      double* last = V + (run->n - 1) * kChunk;
      for (int e = 0; e < kChunk; ++e) V[e] = last[e] = 0.0;
      ++run;
      return V + (r.j0 - b.j0) % kChunk;
    };
    if (s.recompute) {
      psi_rows(s, row);
    } else {
      const double* P = s.psi.data();
      for (const DiskRow& r : s.rows) {
        if (r.j1 <= r.j0) continue;
        std::copy(P, P + (r.j1 - r.j0), row(r));
        P += r.j1 - r.j0;
      }
    }
  }
  cached_j_ = j;
}

const GridMap& LocalAssessments::information(int m) const {
  run_all(m);
  return info_[static_cast<std::size_t>(m)];
}

const GridMap& LocalAssessments::information(int m, const Disk& region) const {
  run_reaching(m, box_of(region));
  return info_[static_cast<std::size_t>(m)];
}

void LocalAssessments::prefetch(int m, const Disk& disk) const {
  prefetch_disk(info_[static_cast<std::size_t>(m)].data(), grid_.ny(), disk);
}

std::size_t LocalAssessments::n_waiting() const {
  std::size_t n = 0;
  for (const auto& w : waiting_) n += w.size();
  for (const std::uint64_t w : masks_) n += static_cast<std::size_t>(__builtin_popcountll(w));
  return n;
}

}  // namespace commfield
