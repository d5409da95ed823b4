#pragma once
/// @brief Scalar and storage types shared by the whole core, chosen so that NumPy arrays
/// pass through the bindings without hidden copies.
#include <Eigen/Core>

namespace commfield {

using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;  // column-major, for linear algebra
/// (n, 2) positions in metres, row-major like a C-ordered NumPy array.
using Points = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;
/// A map over the grid, indexed [i, j] with i along x; row-major like NumPy.
using GridMap = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using BoolArray = Eigen::Array<bool, Eigen::Dynamic, 1>;

using PointsRef = Eigen::Ref<const Points>;
using VectorRef = Eigen::Ref<const Vector>;
using GridMapRef = Eigen::Ref<const GridMap>;

}  // namespace commfield
