#include "commfield/sensing.hpp"

#include <sstream>
#include <stdexcept>

namespace commfield {

namespace {
void require_positive(const char* name, double v) {
  if (!(v > 0.0) || !std::isfinite(v)) {
    std::ostringstream m;
    m << name << " must be a finite positive number, got " << v;
    throw std::invalid_argument(m.str());
  }
}
}  // namespace

Sensing Sensing::quartic(double alpha, double dmax) {
  require_positive("psi_alpha", alpha);
  require_positive("psi_dmax", dmax);
  Sensing s;
  s.alpha_ = alpha;
  s.dmax_ = dmax;
  return s;
}

Sensing Sensing::table(double dmax, std::vector<double> psi, std::vector<double> dpsi) {
  require_positive("psi_dmax", dmax);
  if (psi.size() != dpsi.size() || psi.size() < 2) {
    std::ostringstream m;
    m << "psi_table and dpsi_table must have the same length >= 2, got " << psi.size()
      << " and " << dpsi.size();
    throw std::invalid_argument(m.str());
  }
  for (std::size_t k = 0; k < psi.size(); ++k) {
    if (!std::isfinite(psi[k]) || psi[k] < 0.0) {
      std::ostringstream m;
      m << "psi_table must hold finite values >= 0; entry " << k << " is " << psi[k];
      throw std::invalid_argument(m.str());
    }
    if (!std::isfinite(dpsi[k])) {
      std::ostringstream m;
      m << "dpsi_table must hold finite values; entry " << k << " is " << dpsi[k];
      throw std::invalid_argument(m.str());
    }
  }
  if (psi.back() != 0.0) {
    std::ostringstream m;
    m << "psi_table must end with Psi(dmax) = 0, got " << psi.back();
    throw std::invalid_argument(m.str());
  }
  Sensing s;
  s.alpha_ = 0.0;
  s.dmax_ = dmax;
  s.psi_ = std::move(psi);
  s.dpsi_ = std::move(dpsi);
  return s;
}

double Sensing::psi(double d) const {
  if (!(d < dmax_)) return 0.0;
  if (is_quartic()) {
    const double u = d * d - dmax_ * dmax_;
    return alpha_ * u * u;
  }
  return psi_kernel::Table{psi_.data(), dpsi_.data(), static_cast<int>(psi_.size()), dmax_}
      .interp(psi_.data(), std::max(d, 0.0));
}

double Sensing::dpsi(double d) const {
  if (!(d < dmax_)) return 0.0;
  if (is_quartic()) return 4.0 * alpha_ * d * (d * d - dmax_ * dmax_);
  return psi_kernel::Table{psi_.data(), dpsi_.data(), static_cast<int>(psi_.size()), dmax_}
      .interp(dpsi_.data(), std::max(d, 0.0));
}

Disk::Disk(const Grid& g, double radius) : r_(radius), r2_(radius * radius) {
  require_positive("disk radius", radius);
  rows_.reserve(static_cast<std::size_t>(2.0 * std::ceil(radius / g.cell()) + 3.0));
}

void Disk::place(const Grid& g, double x, double y) {
  x_ = x;
  y_ = y;
  placed_ = true;
  rows_.clear();
  n_cells_ = 0;
  const CellRange rg = g.disk_range(x, y, r_);
  for (int i = rg.i0; i < rg.i1; ++i) {
    const double dx = g.cx(i) - x;
    const double dx2 = dx * dx;
    if (!(dx2 < r2_)) continue;
    auto inside = [&](int j) {
      const double dy = g.cy(j) - y;
      return dx2 + dy * dy < r2_;
    };
    // A first guess of the row's interval from the circle, then exact by the cell test.
    const double half = std::sqrt(r2_ - dx2);
    const double a = std::ceil((y - half - g.y0()) / g.cell() - 0.5);
    const double b = std::floor((y + half - g.y0()) / g.cell() - 0.5) + 1.0;
    int j0 = static_cast<int>(std::clamp(a, static_cast<double>(rg.j0), static_cast<double>(rg.j1)));
    int j1 = static_cast<int>(std::clamp(b, static_cast<double>(j0), static_cast<double>(rg.j1)));
    while (j0 > rg.j0 && inside(j0 - 1)) --j0;
    while (j0 < j1 && !inside(j0)) ++j0;
    if (j1 < j0) j1 = j0;
    while (j1 < rg.j1 && inside(j1)) ++j1;
    while (j1 > j0 && !inside(j1 - 1)) --j1;
    if (j0 < j1) {
      rows_.push_back({i, j0, j1, dx});
      n_cells_ += j1 - j0;
    }
  }
}

}  // namespace commfield
