#pragma once
// Private: a 2-D k-d tree over sample positions (nanoflann), for the k nearest samples of
// a query (local kriging) and the sample pairs within a range (the tapered covariance).
#include <nanoflann.hpp>

#include <cstddef>
#include <memory>
#include <utility>
#include <vector>

#include "commfield/types.hpp"

namespace commfield::detail {

class KdTree {
 public:
  /// Copies the positions; queries are thread-safe (const).
  explicit KdTree(PointsRef X) : cloud_(std::make_unique<Cloud>()) {
    cloud_->pts = X;
    index_ = std::make_unique<Index>(2, *cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  }

  Eigen::Index size() const { return cloud_->pts.rows(); }

  /// The k nearest samples of (x, y), nearest first; returns how many were found
  /// (min(k, size())). `idx` and `d2` need room for k entries.
  std::size_t knn(double x, double y, std::size_t k, std::size_t* idx, double* d2) const {
    const double q[2] = {x, y};
    return index_->knnSearch(q, k, idx, d2);
  }

  /// All samples strictly closer than r to (x, y), in no particular order.
  void within(double x, double y, double r, std::vector<std::pair<std::size_t, double>>& out) const {
    const double q[2] = {x, y};
    nanoflann::SearchParams sp;
    sp.sorted = false;
    out.clear();
    index_->radiusSearch(q, r * r, out, sp);  // L2_Simple works with squared distances
  }

 private:
  struct Cloud {
    Points pts;
    std::size_t kdtree_get_point_count() const { return static_cast<std::size_t>(pts.rows()); }
    double kdtree_get_pt(std::size_t i, std::size_t d) const {
      return pts(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(d));
    }
    template <class Box>
    bool kdtree_get_bbox(Box&) const {
      return false;
    }
  };
  using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Cloud>,
                                                    Cloud, 2, std::size_t>;
  std::unique_ptr<Cloud> cloud_;  // the index keeps a reference: the address must not move
  std::unique_ptr<Index> index_;
};

}  // namespace commfield::detail
