#pragma once
// Cameras from 2D-3D point pairs (reconstruction stage, step 1: alignment).
//
// Image coordinates are pixels, u to the right, v down. Both projections use the computer-vision
// convention: R's rows are the camera's x (right), y (down) and z (forward, into the scene) axes in
// model coordinates, so a surface faces the camera where R.row(2) . normal < 0.
//
// scaled orthographic:  (u, v) = s R.topRows(2) X + t
// perspective (pinhole): (u, v) = f (R X + t)_xy / (R X + t)_z + c
#include "facetensor/core/types.h"

namespace facetensor {

// The one camera of the reconstruction stage: the fits return it; the shape fit, the depth render
// and the texture bake take it.
struct Camera {
  bool perspective = false;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  double s = 1;                                  // scaled orthographic: pixels per model unit
  Eigen::Vector3d t = Eigen::Vector3d::Zero();   // scaled orthographic: pixels (t.z() unused, 0);
                                                 // perspective: model units, t.z() > 0 puts the model in front
  double focal = 0;                              // perspective: pixels
  Eigen::Vector2d principal_point = Eigen::Vector2d::Zero();  // perspective: pixels
  Eigen::Vector2d project(const Eigen::Vector3d& X) const {
    if (!perspective) return s * (R.topRows<2>() * X) + t.head<2>();
    const Eigen::Vector3d c = R * X + t;
    return focal * c.head<2>() / c.z() + principal_point;
  }
};

// Projections of every row of X (n x 3): n x 2 pixels.
RowMatrixXd project(const Camera& camera, const Eigen::Ref<const RowMatrixXd>& X);

// Throws InputError unless R is a rotation and the numbers are finite, and s (scaled orthographic)
// or focal (perspective) > 0.
void check_camera(const Camera& camera);

// Pixel positions (n x 2) and camera depths (n: (R X + t).z under perspective, (R X).z otherwise;
// smaller is nearer) of model points (n x 3), for the texture bake. Checks the camera; a perspective
// camera needs every point in front of it (throws InputError otherwise).
void project(const Camera& camera, const Eigen::Ref<const RowMatrixXd>& points, RowMatrixXd& pixels,
             Eigen::VectorXd& depths);

// Unit directions from model points towards the camera, in camera coordinates (n x 3).
RowMatrixXd directions_to_camera(const Camera& camera, const Eigen::Ref<const RowMatrixXd>& points);

// The nearest rotation (Frobenius) whose first two rows span the rows of a 2 x 3 matrix A, and the
// scale: the SVD A = U S V^T gives the rows U V^T, s = the mean singular value, row 3 = row 1 x row 2.
// Throws InputError when A is (near) rank-deficient.
void nearest_scaled_rotation(const Eigen::Matrix<double, 2, 3>& A, Eigen::Matrix3d& R, double& s);

// The scaled-orthographic camera of L >= 4 pairs (points: L x 2 pixels; model: L x 3) by linear
// least squares on the 2 x 4 affine camera, its 2 x 3 part then projected to the nearest scaled
// rotation and the translation re-solved. Throws InputError when fewer than 4 pairs, non-finite
// values, or the model points are (near) collinear.
Camera fit_scaled_orthographic(const Eigen::Ref<const RowMatrixXd>& points, const Eigen::Ref<const RowMatrixXd>& model);

// A focal length, in pixels, for a photo whose lens is unknown: that of a 50 mm lens on a 36 mm
// wide (full-frame) sensor across the image's longer side, f = 50 / 36 x max(width, height): the
// usual "normal" lens, neither wide nor telephoto.
double default_focal_length(double width, double height);

// The pixel focal length from a 35 mm-equivalent focal length (EXIF FocalLengthIn35mmFilm): the
// 36 mm side of the film along the image's longer side.
double focal_length_from_35mm(double focal_35mm, double width, double height);

struct PerspectiveRefinementOptions {
  int iterations = 10;
  double tolerance = 1e-9;  // relative decrease of the squared error that stops it
};

// The perspective camera started from a scaled-orthographic one (the model at depth f / s), refined
// by Gauss-Newton on the rotation (an axis-angle update) and translation, focal length and principal
// point fixed. Returns the camera; rms (optional) receives the reprojection RMS in pixels at the end.
// Throws InputError when `initial` is a perspective camera.
Camera refine_perspective(const Eigen::Ref<const RowMatrixXd>& points, const Eigen::Ref<const RowMatrixXd>& model,
                          const Camera& initial, double focal, const Eigen::Vector2d& principal_point,
                          const PerspectiveRefinementOptions& options = PerspectiveRefinementOptions(),
                          double* rms = nullptr);

// Yaw, pitch and roll in degrees of a camera rotation: the head's turn about the image's vertical
// axis (yaw, positive: the face turns towards the image's right), nod (pitch) and in-plane tilt (roll),
// measured from a frontal view of a model whose +z faces the viewer and +y is up.
Eigen::Vector3d head_angles(const Eigen::Matrix3d& R);

}  // namespace facetensor
