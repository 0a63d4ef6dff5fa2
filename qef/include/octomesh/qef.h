// Quadratic error functions of Hermite data: E(x) = sum_i (n_i . (x - p_i))^2.
//
// A Qef stores the normal equations (A^T A, A^T b, b^T b) and the mass point of its
// planes relative to its own origin (the first point added), so that error values keep
// their precision far from the coordinate origin. QEFs of neighbouring cells add.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace octomesh {

using Vec3 = Eigen::Vector3d;

struct Box {
  Vec3 lo;
  Vec3 hi;
  bool contains(const Vec3& x, double tol = 0) const {
    return (x.array() >= lo.array() - tol).all() && (x.array() <= hi.array() + tol).all();
  }
};

struct QefOptions {
  /// Eigenvalues of A^T A below this fraction of the largest are treated as zero, so
  /// flat and edge-like data solve as rank 1 or 2 around the mass point.
  double eigen_threshold = 1e-3;
};

struct QefSolution {
  Vec3 point = Vec3::Zero();
  double error = 0;          ///< E(point)
  int rank = 0;              ///< rank of the truncated A^T A
  bool on_boundary = false;  ///< the unconstrained minimiser left the box
};

class Qef {
 public:
  /// Adds the plane through p with unit normal n (weight 1).
  void add(const Vec3& p, const Vec3& n) { add(p, n, 1.0); }
  /// Adds the plane with weight w > 0 (the area of the surface it stands for): its
  /// squared distances count w times, and p counts w times in the mass point.
  void add(const Vec3& p, const Vec3& n, double w);
  /// Adds every plane of another QEF.
  void merge(const Qef& other);

  int count() const { return count_; }
  /// Sum of the planes' weights (count() when every plane has weight 1).
  double weight() const { return weight_; }
  bool empty() const { return count_ == 0; }
  Vec3 mass_point() const;
  /// E(x), the sum of squared distances of x to the planes.
  double error(const Vec3& x) const;

  /// The minimiser of E over the box (exactly: if the truncated unconstrained
  /// minimiser leaves the box, the faces, edges and corners are searched).
  QefSolution solve(const Box& box, const QefOptions& options = {}) const;
  /// The truncated unconstrained minimiser, for tests and diagnostics.
  QefSolution solve_unconstrained(const QefOptions& options = {}) const;

 private:
  void translate(const Vec3& new_origin);
  /// solve_unconstrained, also giving the largest eigenvalue of AᵀA.
  QefSolution solve_unconstrained(const QefOptions& options, double& lmax) const;

  Vec3 origin_ = Vec3::Zero();
  Eigen::Matrix3d ata_ = Eigen::Matrix3d::Zero();
  Vec3 atb_ = Vec3::Zero();
  double btb_ = 0;
  Vec3 mass_sum_ = Vec3::Zero();  // relative to origin_
  int count_ = 0;
  double weight_ = 0;
};

}  // namespace octomesh
