#pragma once
// The camera the texture bake and the lighting fit take: one struct for both projections that
// reconstruct/camera.h fits (ScaledOrthographicCamera, PerspectiveCamera), as the bake reads it.
#include <Eigen/Core>

#include "facetensor/core/types.h"

namespace facetensor {

// Image x points right, y down; R maps model axes to camera axes and the camera looks along the
// camera's +z, so nearer points have smaller camera z.
//   scaled orthographic: p = scale * (R X)[0:2] + translation[0:2]
//   perspective:         Xc = R X + translation, p = focal * Xc[0:2] / Xc[2] + principal
struct Camera {
  bool perspective = false;
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double focal = 0.0;
  Eigen::Vector2d principal = Eigen::Vector2d::Zero();
};

// Throws InputError unless R is a rotation and the numbers are finite and positive where needed.
void check_camera(const Camera& camera);

// Pixel positions (n x 2) and camera depths (n) of model points (n x 3). A perspective camera
// needs every point in front of it (throws InputError otherwise).
void project(const Camera& camera, const Eigen::Ref<const RowMatrixXd>& points, RowMatrixXd& pixels,
             Eigen::VectorXd& depths);

// Unit directions from model points towards the camera, in camera coordinates (n x 3).
RowMatrixXd directions_to_camera(const Camera& camera, const Eigen::Ref<const RowMatrixXd>& points);

}  // namespace facetensor
