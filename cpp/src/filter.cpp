#include "commfield/filter.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "commfield/validation.hpp"

namespace commfield {

FusionFilter::FusionFilter(const Grid& g, double P0) : grid_(g) {
  require_positive("P0", P0);
  info_ = GridMap::Constant(g.nx(), g.ny(), 1.0 / P0);
  y_ = GridMap::Zero(g.nx(), g.ny());
  region_ = GridMap::Ones(g.nx(), g.ny());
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

LocalAssessments::LocalAssessments(const Grid& g, double P0, int n_maps, int n_robots, int batch)
    : grid_(g), n_robots_(n_robots), batch_(batch) {
  require_positive("P0", P0);
  require_at_least_one("n_maps", n_maps);
  require_at_least_one("n_robots", n_robots);
  require_at_least_one("batch", batch);
  info_.assign(static_cast<std::size_t>(n_maps), GridMap::Constant(g.nx(), g.ny(), 1.0 / P0));
  waiting_.resize(static_cast<std::size_t>(n_maps));
  if (n_maps > 1)
    ring_.resize(static_cast<std::size_t>(batch) * static_cast<std::size_t>(n_robots));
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

void LocalAssessments::observe(int m, const Disk& disk, double dt) {
  run_all(m);  // anything waiting comes first
  const auto rows = disk.rows();
  add_disk_information(info_[static_cast<std::size_t>(m)].data(), grid_.ny(), rows.begin(),
                       rows.size(), disk.psi(), dt);
}

void LocalAssessments::begin_step() {
  if (ring_.empty()) return;
  if (++step_in_batch_ == batch_) {
    for (int m = 0; m < size(); ++m) run_all(m);
    step_in_batch_ = 0;
  }
}

void LocalAssessments::post(int j, const Disk& disk) {
  if (ring_.empty()) throw std::logic_error("LocalAssessments::post: one map takes observe()");
  if (step_in_batch_ < 0) throw std::logic_error("LocalAssessments::post before begin_step");
  Stamp& s = ring_[static_cast<std::size_t>(step_in_batch_) * static_cast<std::size_t>(n_robots_) +
                   static_cast<std::size_t>(j)];
  const auto rows = disk.rows();
  s.rows.assign(rows.begin(), rows.end());
  s.psi.assign(disk.psi(), disk.psi() + disk.n_cells());
  s.box = box_of(disk);
}

void LocalAssessments::receive(int m, int j, double dt) {
  const std::size_t slot =
      static_cast<std::size_t>(step_in_batch_) * static_cast<std::size_t>(n_robots_) +
      static_cast<std::size_t>(j);
  if (ring_[slot].psi.empty()) return;  // an empty disk adds nothing
  waiting_[static_cast<std::size_t>(m)].push_back({slot, dt});
}

void LocalAssessments::apply(int m, const Item& item) const {
  const Stamp& s = ring_[item.slot];
  add_disk_information(info_[static_cast<std::size_t>(m)].data(), grid_.ny(), s.rows.data(),
                       s.rows.size(), s.psi.data(), item.dt);
}

void LocalAssessments::run_all(int m) const {
  auto& w = waiting_[static_cast<std::size_t>(m)];
  for (const Item& it : w) apply(m, it);
  w.clear();
}

void LocalAssessments::run_reaching(int m, const Box& region) const {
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
      apply(m, w[k]);
    else
      w[keep++] = w[k];
  }
  w.resize(keep);
}

const GridMap& LocalAssessments::information(int m) const {
  run_all(m);
  return info_[static_cast<std::size_t>(m)];
}

const GridMap& LocalAssessments::information(int m, const Disk& region) const {
  run_reaching(m, box_of(region));
  return info_[static_cast<std::size_t>(m)];
}

std::size_t LocalAssessments::n_waiting() const {
  std::size_t n = 0;
  for (const auto& w : waiting_) n += w.size();
  return n;
}

}  // namespace commfield
