#include "commfield/validation.hpp"

#include <cmath>

namespace commfield {

namespace {
[[noreturn]] void fail(const std::ostringstream& m) { throw std::invalid_argument(m.str()); }
}  // namespace

void require_positive(const char* name, double v) {
  if (v > 0.0 && std::isfinite(v)) return;
  std::ostringstream m;
  m << name << " must be a finite positive number, got " << v;
  fail(m);
}

void require_nonnegative(const char* name, double v) {
  if (v >= 0.0 && std::isfinite(v)) return;
  std::ostringstream m;
  m << name << " must be a finite non-negative number, got " << v;
  fail(m);
}

void require_finite(const char* name, double v) {
  if (std::isfinite(v)) return;
  std::ostringstream m;
  m << name << " must be finite, got " << v;
  fail(m);
}

namespace {
// "" when (x, y) is a good point, else what is wrong with it.
const char* point_problem(double x, double y) {
  if (!std::isfinite(x) || !std::isfinite(y)) return "must be finite";
  if (std::abs(x) > kMaxCoordinate || std::abs(y) > kMaxCoordinate)
    return "must lie within +-1e+150 m of the origin";
  return "";
}
}  // namespace

void require_point(const char* name, double x, double y) {
  if (!*point_problem(x, y)) return;
  std::ostringstream m;
  m << name << (std::isfinite(x) && std::isfinite(y) ? " must be a point within +-1e+150 m of the origin"
                                                      : " must be a finite point")
    << ", got (" << x << ", " << y << ")";
  fail(m);
}

void require_points(const PointsRef& a, const std::string& name) {
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    const char* problem = point_problem(a(i, 0), a(i, 1));
    if (!*problem) continue;
    std::ostringstream m;
    m << name << " " << problem << "; row " << i << " is (" << a(i, 0) << ", " << a(i, 1) << ")";
    fail(m);
  }
}

void require_height(const char* name, double v) {
  if (v >= 0.0 && v <= kMaxHeight) return;
  std::ostringstream m;
  m << name << " must be a finite number in [0, 1e+150] m, got " << v;
  fail(m);
}

void require_finite(const Eigen::Ref<const Eigen::MatrixXd>& a, const std::string& what) {
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i)
      if (!std::isfinite(a(i, j))) {
        std::ostringstream m;
        m << what << " must be finite; entry (" << i << ", " << j << ") is " << a(i, j);
        fail(m);
      }
}

void require_finite(const PointsRef& a, const std::string& what) {
  for (Eigen::Index i = 0; i < a.rows(); ++i)
    for (int j = 0; j < 2; ++j)
      if (!std::isfinite(a(i, j))) {
        std::ostringstream m;
        m << what << " must be finite; row " << i << " is (" << a(i, 0) << ", " << a(i, 1) << ")";
        fail(m);
      }
}

void require_finite_map(const GridMapRef& a, const char* name) {
  for (Eigen::Index i = 0; i < a.rows(); ++i)
    for (Eigen::Index j = 0; j < a.cols(); ++j)
      if (!std::isfinite(a(i, j))) {
        std::ostringstream m;
        m << name << " must be finite; entry [" << i << ", " << j << "] is " << a(i, j);
        fail(m);
      }
}

void require_grid_shape(Eigen::Index rows, Eigen::Index cols, const Grid& g, const char* name) {
  if (rows == g.nx() && cols == g.ny()) return;
  std::ostringstream m;
  m << name << " must have the grid's shape (" << g.nx() << ", " << g.ny() << "), got (" << rows
    << ", " << cols << ")";
  fail(m);
}

void require_samples(const PointsRef& X, const VectorRef& y, Eigen::Index minimum,
                     const char* needs) {
  const Eigen::Index m = X.rows();
  if (y.size() != m) {
    std::ostringstream s;
    s << "X has " << m << " rows but y has " << y.size() << " values";
    fail(s);
  }
  if (m < minimum) {
    std::ostringstream s;
    s << needs << " needs at least " << minimum << (minimum == 1 ? " sample" : " samples")
      << ", got " << m;
    fail(s);
  }
  require_points(X, "sample positions X");
  require_finite(Eigen::Ref<const Eigen::MatrixXd>(y), "samples y");
  for (Eigen::Index i = 0; i < y.size(); ++i)
    if (std::abs(y(i)) > kMaxSnrDb) {
      std::ostringstream s;
      s << "samples y must be SNR values within +-1e+150 dB; entry " << i << " is " << y(i);
      fail(s);
    }
}

}  // namespace commfield
