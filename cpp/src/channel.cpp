#include "commfield/channel.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace commfield {

namespace {
void positive(const char* name, double v, bool allow_zero) {
  const bool ok = std::isfinite(v) && (allow_zero ? v >= 0.0 : v > 0.0);
  if (!ok) {
    std::ostringstream m;
    m << name << " must be a finite " << (allow_zero ? "non-negative" : "positive")
      << " number, got " << v;
    throw std::invalid_argument(m.str());
  }
}
}  // namespace

void ChannelParams::validate() const {
  if (!std::isfinite(K_PL)) throw std::invalid_argument("K_PL must be finite, got " + std::to_string(K_PL));
  if (!std::isfinite(n_PL)) throw std::invalid_argument("n_PL must be finite, got " + std::to_string(n_PL));
  positive("zeta2", zeta2, false);
  positive("beta", beta, false);
  positive("omega2", omega2, true);
}

void Base::validate() const {
  if (!std::isfinite(x) || !std::isfinite(y))
    throw std::invalid_argument("base position must be finite");
  positive("base_height", height, true);
}

double Base::gamma2(double px, double py) const {
  // -10 log10(d) = -5 log10(d^2)
  return -5.0 * std::log10(dist2(px, py));
}

void require_finite(const Eigen::Ref<const Eigen::MatrixXd>& a, const std::string& what) {
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i)
      if (!std::isfinite(a(i, j))) {
        std::ostringstream m;
        m << what << " must be finite; entry (" << i << ", " << j << ") is " << a(i, j);
        throw std::invalid_argument(m.str());
      }
}

void require_finite(const PointsRef& a, const std::string& what) {
  for (Eigen::Index i = 0; i < a.rows(); ++i)
    for (int j = 0; j < 2; ++j)
      if (!std::isfinite(a(i, j))) {
        std::ostringstream m;
        m << what << " must be finite; row " << i << " is (" << a(i, 0) << ", " << a(i, 1) << ")";
        throw std::invalid_argument(m.str());
      }
}

void require_samples(const PointsRef& X, const VectorRef& y, Eigen::Index minimum,
                     const char* needs) {
  const Eigen::Index m = X.rows();
  if (y.size() != m) {
    std::ostringstream s;
    s << "X has " << m << " rows but y has " << y.size() << " values";
    throw std::invalid_argument(s.str());
  }
  if (m < minimum) {
    std::ostringstream s;
    s << needs << " needs at least " << minimum << (minimum == 1 ? " sample" : " samples")
      << ", got " << m;
    throw std::invalid_argument(s.str());
  }
  require_finite(X, "sample positions X");
  require_finite(Eigen::Ref<const Eigen::MatrixXd>(y), "samples y");
}

}  // namespace commfield
