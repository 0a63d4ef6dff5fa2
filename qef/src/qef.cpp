#include "octomesh/qef.h"

#include <Eigen/Eigenvalues>
#include <array>
#include <limits>

namespace octomesh {

void Qef::add(const Vec3& p, const Vec3& n, double w) {
  if (count_ == 0) origin_ = p;
  const Vec3 q = p - origin_;
  const double d = n.dot(q);
  if (w == 1.0) {  // the common case, and the same sums as before weights existed
    ata_.noalias() += n * n.transpose();
    atb_ += d * n;
    btb_ += d * d;
    mass_sum_ += q;
  } else {
    ata_.noalias() += w * (n * n.transpose());
    atb_ += (w * d) * n;
    btb_ += w * d * d;
    mass_sum_ += w * q;
  }
  ++count_;
  weight_ += w;
}

void Qef::translate(const Vec3& new_origin) {
  // Planes n.(x - q) with q relative to the old origin become n.(x' - (q + s)), s = old - new.
  const Vec3 s = origin_ - new_origin;
  const Vec3 as = ata_ * s;
  btb_ += 2 * atb_.dot(s) + s.dot(as);
  atb_ += as;
  mass_sum_ += weight_ * s;
  origin_ = new_origin;
}

void Qef::merge(const Qef& other) {
  if (other.count_ == 0) return;
  if (count_ == 0) {
    *this = other;
    return;
  }
  Qef o = other;
  o.translate(origin_);
  ata_ += o.ata_;
  atb_ += o.atb_;
  btb_ += o.btb_;
  mass_sum_ += o.mass_sum_;
  count_ += o.count_;
  weight_ += o.weight_;
}

Vec3 Qef::mass_point() const { return count_ ? Vec3(origin_ + mass_sum_ / weight_) : origin_; }

double Qef::error(const Vec3& x) const {
  const Vec3 y = x - origin_;
  return std::max(0.0, y.dot(ata_ * y) - 2 * atb_.dot(y) + btb_);
}

namespace {

/// Truncated pseudo-inverse solve of M y = r for a symmetric positive semi-definite M
/// of size 1..3; eigenvalues below `cut` are dropped. Returns the rank used.
template <int N>
int truncated_solve(const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>>& es,
                    const Eigen::Matrix<double, N, 1>& r, double cut, Eigen::Matrix<double, N, 1>& y) {
  y.setZero();
  int rank = 0;
  for (int i = 0; i < N; ++i) {
    const double l = es.eigenvalues()(i);
    if (l > cut && l > 0) {
      const auto v = es.eigenvectors().col(i);
      y += v * (v.dot(r) / l);
      ++rank;
    }
  }
  return rank;
}
template <int N>
int truncated_solve(const Eigen::Matrix<double, N, N>& m, const Eigen::Matrix<double, N, 1>& r, double cut,
                    Eigen::Matrix<double, N, 1>& y) {
  return truncated_solve<N>(Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>>(m), r, cut, y);
}

}  // namespace

QefSolution Qef::solve_unconstrained(const QefOptions& options) const {
  double lmax;
  return solve_unconstrained(options, lmax);
}

QefSolution Qef::solve_unconstrained(const QefOptions& options, double& lmax) const {
  QefSolution s;
  const Vec3 c = mass_sum_ / (count_ ? weight_ : 1.0);  // relative to origin_
  lmax = 0;
  if (count_ == 0) {
    s.point = origin_;
    return s;
  }
  // One eigendecomposition gives both the cut and the solve.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(ata_);
  lmax = es.eigenvalues().maxCoeff();
  Vec3 y;
  s.rank = truncated_solve<3>(es, Vec3(atb_ - ata_ * c), options.eigen_threshold * lmax, y);
  s.point = origin_ + c + y;
  s.error = error(s.point);
  return s;
}

QefSolution Qef::solve(const Box& box, const QefOptions& options) const {
  double lmax;
  QefSolution best = solve_unconstrained(options, lmax);
  if (count_ == 0) {
    best.point = 0.5 * (box.lo + box.hi);
    return best;
  }
  const double scale = (box.hi - box.lo).norm();
  const double tol = 1e-12 * std::max(scale, 1e-300);
  if (box.contains(best.point, tol)) {
    best.point = best.point.cwiseMax(box.lo).cwiseMin(box.hi);
    return best;
  }
  // E is convex: its minimum over the box lies in the relative interior of a face,
  // edge or corner, where it is the minimum of E restricted to that feature. Try all
  // 26 and keep the lowest feasible one (ties: nearest to the mass point).
  const double cut = options.eigen_threshold * lmax;
  const Vec3 lo = box.lo - origin_, hi = box.hi - origin_;
  const Vec3 c = (mass_sum_ / weight_).cwiseMax(lo).cwiseMin(hi);
  double best_err = std::numeric_limits<double>::infinity();
  double best_dist = std::numeric_limits<double>::infinity();
  Vec3 best_y = c;
  int best_rank = 0;
  for (int code = 0; code < 27; ++code) {
    std::array<int, 3> mode{code % 3, (code / 3) % 3, code / 9};  // 0 free, 1 at lo, 2 at hi
    std::array<int, 3> free_axes{};
    int nf = 0;
    Vec3 y = c;
    for (int a = 0; a < 3; ++a) {
      if (mode[a] == 0) free_axes[nf++] = a;
      if (mode[a] == 1) y[a] = lo[a];
      if (mode[a] == 2) y[a] = hi[a];
    }
    if (nf == 3) continue;
    int rank = 3 - nf;
    if (nf > 0) {
      // Minimise over the free coordinates: M z = r with M = A_ff, r = b_f - A_f* y (y holds c on free axes).
      const Vec3 g = atb_ - ata_ * y;
      Eigen::Matrix<double, 3, 3> m;
      Eigen::Matrix<double, 3, 1> r;
      for (int i = 0; i < nf; ++i) {
        r(i) = g[free_axes[i]];
        for (int j = 0; j < nf; ++j) m(i, j) = ata_(free_axes[i], free_axes[j]);
      }
      if (nf == 1) {
        Eigen::Matrix<double, 1, 1> z, mm{m(0, 0)}, rr{r(0)};
        rank += truncated_solve<1>(mm, rr, cut, z);
        y[free_axes[0]] += z(0);
      } else {
        Eigen::Matrix2d mm = m.topLeftCorner<2, 2>();
        Eigen::Vector2d rr = r.head<2>(), z;
        rank += truncated_solve<2>(mm, rr, cut, z);
        y[free_axes[0]] += z(0);
        y[free_axes[1]] += z(1);
      }
      bool feasible = true;
      for (int i = 0; i < nf; ++i) {
        const int a = free_axes[i];
        if (y[a] < lo[a] - tol || y[a] > hi[a] + tol) feasible = false;
      }
      if (!feasible) continue;
      y = y.cwiseMax(lo).cwiseMin(hi);
    }
    const double e = error(origin_ + y);
    const double dist = (y - c).squaredNorm();
    const double etol = 1e-12 * (btb_ + 1e-300) + 1e-300;
    if (e < best_err - etol || (e <= best_err + etol && dist < best_dist)) {
      best_err = std::min(e, best_err);
      best_dist = dist;
      best_y = y;
      best_rank = rank;
    }
  }
  best.point = origin_ + best_y;
  best.error = error(best.point);
  best.rank = std::min(best_rank, 3);
  best.on_boundary = true;
  return best;
}

}  // namespace octomesh
