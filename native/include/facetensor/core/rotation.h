#pragma once
// Rotation matrices from the usual parametrisations, angles in degrees.
#include <string>
#include <vector>

#include <Eigen/Core>

namespace facetensor {

// About a (non-zero, not necessarily unit) axis by an angle (right-handed): Rodrigues' formula.
Eigen::Matrix3d axis_angle_rotation(const Eigen::Vector3d& axis, double degrees);

// Rotations about the fixed x, y and z axes by angles[0], angles[1], angles[2], applied in the
// order the letters of `order` give (a permutation of "xyz"): "xyz" is Rz Ry Rx.
Eigen::Matrix3d euler_rotation(const Eigen::Vector3d& degrees, const std::string& order = "xyz");

// From a quaternion (w, x, y, z), normalised first.
Eigen::Matrix3d quaternion_rotation(const Eigen::Vector4d& wxyz);

// The 24 rotations that map the coordinate axes onto themselves (signed permutation matrices with
// det +1), the identity first.
std::vector<Eigen::Matrix3d> axis_aligned_rotations();

}  // namespace facetensor
