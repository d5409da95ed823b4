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
  if (!std::isfinite(x) || !std::isfinite(y))
    throw std::invalid_argument("base position must be finite");
  require_nonnegative("base_height", height);
}

double Base::gamma2(double px, double py) const {
  // -10 log10(d) = -5 log10(d^2)
  return -5.0 * std::log10(dist2(px, py));
}

}  // namespace commfield
