#include "commfield/channel.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "commfield/validation.hpp"

namespace commfield {

void ChannelParams::validate() const {
  require_finite("K_PL", K_PL);
  require_finite("n_PL", n_PL);
  require_positive("zeta2", zeta2);
  require_positive("beta", beta);
  require_nonnegative("omega2", omega2);
  for (Eigen::Index k = 0; k < trend_extra.size(); ++k)
    if (!std::isfinite(trend_extra(k))) {
      std::ostringstream m;
      m << "trend coefficient " << k << " (of the extra covariates) must be finite, got "
        << trend_extra(k);
      throw std::invalid_argument(m.str());
    }
}

void Base::validate() const {
  require_point("base position", x, y);
  require_height("base_height", height);
}

void Base::check_points(const PointsRef& p, const char* name) const {
  for (Eigen::Index i = 0; i < p.rows(); ++i)
    if (!(dist2(p(i, 0), p(i, 1)) > 0.0)) {
      std::ostringstream m;
      m << name << " row " << i << " = (" << p(i, 0) << ", " << p(i, 1)
        << ") is at the base antenna (" << x << ", " << y << ") of height " << height
        << ": the path-loss trend -10 n_PL log10(distance) is undefined at distance 0; use a "
           "positive base_height or leave out that point";
      throw std::invalid_argument(m.str());
    }
}

double Base::gamma2(double px, double py) const {
  // -10 log10(d) = -5 log10(d^2)
  return -5.0 * std::log10(dist2(px, py));
}

}  // namespace commfield
