#include "facetensor/core/rotation.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "facetensor/core/errors.h"

namespace facetensor {

Eigen::Matrix3d axis_angle_rotation(const Eigen::Vector3d& axis, double degrees) {
  const double len = axis.norm();
  if (!(len > 0) || !std::isfinite(len)) throw InputError("axis_angle_rotation: the axis must be non-zero and finite");
  if (!std::isfinite(degrees)) throw InputError("axis_angle_rotation: the angle must be finite");
  const Eigen::Vector3d a = axis / len;
  const double angle = degrees * M_PI / 180;
  Eigen::Matrix3d K;
  K << 0, -a(2), a(1), a(2), 0, -a(0), -a(1), a(0), 0;
  return Eigen::Matrix3d::Identity() + std::sin(angle) * K + (1 - std::cos(angle)) * (K * K);
}

Eigen::Matrix3d euler_rotation(const Eigen::Vector3d& degrees, const std::string& order) {
  std::string sorted = order;
  std::sort(sorted.begin(), sorted.end());
  if (order.size() != 3 || sorted != "xyz")
    throw InputError("euler_rotation: order must be a permutation of 'xyz', not '" + order + "'");
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  for (char c : order) {
    const int k = c - 'x';
    R = axis_angle_rotation(Eigen::Vector3d::Unit(k), degrees(k)) * R;
  }
  return R;
}

Eigen::Matrix3d quaternion_rotation(const Eigen::Vector4d& wxyz) {
  const double len = wxyz.norm();
  if (!(len > 0) || !std::isfinite(len)) throw InputError("quaternion_rotation: the quaternion must be non-zero and finite");
  const Eigen::Vector4d q = wxyz / len;
  const double w = q(0), x = q(1), y = q(2), z = q(3);
  Eigen::Matrix3d R;
  R << 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
      2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
      2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y);
  return R;
}

std::vector<Eigen::Matrix3d> axis_aligned_rotations() {
  static const int perms[6][3] = {{0, 1, 2}, {1, 2, 0}, {2, 0, 1}, {0, 2, 1}, {2, 1, 0}, {1, 0, 2}};
  std::vector<Eigen::Matrix3d> out;
  for (const auto& p : perms)
    for (int signs = 0; signs < 8; ++signs) {
      Eigen::Matrix3d R = Eigen::Matrix3d::Zero();
      for (int i = 0; i < 3; ++i) R(i, p[i]) = (signs >> (2 - i)) & 1 ? -1.0 : 1.0;
      if (R.determinant() > 0) out.push_back(R);
    }
  return out;
}

}  // namespace facetensor
