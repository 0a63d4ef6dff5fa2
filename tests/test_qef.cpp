#include <gtest/gtest.h>

#include <random>

#include "octomesh/qef.h"

using octomesh::Box;
using octomesh::Qef;
using octomesh::QefOptions;
using octomesh::Vec3;

namespace {

Box unit_box(const Vec3& o = Vec3::Zero()) { return {o, o + Vec3(1, 1, 1)}; }

double brute_force_min(const Qef& q, const Box& b, Vec3& arg) {
  // Coarse grid search refined twice around the best sample.
  Vec3 lo = b.lo, hi = b.hi;
  double best = 1e300;
  for (int round = 0; round < 4; ++round) {
    const int n = 40;
    Vec3 best_x = lo;
    for (int i = 0; i <= n; ++i)
      for (int j = 0; j <= n; ++j)
        for (int k = 0; k <= n; ++k) {
          const Vec3 x = lo + (hi - lo).cwiseProduct(Vec3(i, j, k) / n);
          const double e = q.error(x);
          if (e < best) best = e, best_x = x;
        }
    arg = best_x;
    const Vec3 half = (hi - lo) / n * 2;
    lo = (best_x - half).cwiseMax(b.lo);
    hi = (best_x + half).cwiseMin(b.hi);
  }
  return best;
}

}  // namespace

TEST(Qef, RecoversACornerFromThreePlanes) {
  Qef q;
  const Vec3 corner(0.3, 0.6, 0.2);
  q.add(corner + Vec3(0, 0.2, 0.1), Vec3(1, 0, 0));
  q.add(corner + Vec3(0.1, 0, 0.3), Vec3(0, 1, 0));
  q.add(corner + Vec3(0.2, 0.1, 0), Vec3(0, 0, 1));
  const auto s = q.solve(unit_box());
  EXPECT_LT((s.point - corner).norm(), 1e-12);
  EXPECT_EQ(s.rank, 3);
  EXPECT_LT(s.error, 1e-15);
}

TEST(Qef, RecoversAnEdgeFromTwoPlanes) {
  // Two planes meeting at 90 degrees along the line x = 0.4, y = 0.7; the solution is the
  // point of that line nearest the mass point.
  Qef q;
  const Vec3 n1 = Vec3(1, 1, 0).normalized(), n2 = Vec3(1, -1, 0).normalized();
  const Vec3 on_edge(0.4, 0.7, 0);
  q.add(on_edge + Vec3(-0.1, 0.1, 0.2), n1);  // both points lie on their planes
  q.add(on_edge + Vec3(0.1, 0.1, 0.6), n2);
  const auto s = q.solve(unit_box());
  EXPECT_EQ(s.rank, 2);
  EXPECT_NEAR(s.point.x(), 0.4, 1e-12);
  EXPECT_NEAR(s.point.y(), 0.7, 1e-12);
  EXPECT_NEAR(s.point.z(), q.mass_point().z(), 1e-12);
}

TEST(Qef, ParallelPlanesGiveTheMassPointProjected) {
  Qef q;
  q.add(Vec3(0.2, 0.3, 0.5), Vec3(0, 0, 1));
  q.add(Vec3(0.6, 0.5, 0.5), Vec3(0, 0, 1));
  q.add(Vec3(0.4, 0.1, 0.5), Vec3(0, 0, 1));
  const auto s = q.solve(unit_box());
  EXPECT_EQ(s.rank, 1);
  EXPECT_LT((s.point - Vec3(0.4, 0.3, 0.5)).norm(), 1e-12);
}

TEST(Qef, NearlyParallelPlanesAreTruncated) {
  // Two planes 0.01 degrees apart: an untruncated solve would put the vertex far away.
  Qef q;
  const double a = 1e-4;
  q.add(Vec3(0.2, 0.5, 0.5), Vec3(0, std::sin(a), std::cos(a)));
  q.add(Vec3(0.8, 0.5, 0.5), Vec3(0, -std::sin(a), std::cos(a)));
  const auto s = q.solve_unconstrained();
  EXPECT_EQ(s.rank, 1);
  EXPECT_LT((s.point - Vec3(0.5, 0.5, 0.5)).norm(), 1e-9);
}

TEST(Qef, MergeEqualsAddingAllPlanes) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  Qef all, a, b;
  for (int i = 0; i < 20; ++i) {
    const Vec3 p(u(rng) + 100, u(rng), u(rng));
    const Vec3 n = Vec3(u(rng), u(rng), u(rng)).normalized();
    all.add(p, n);
    (i % 2 ? a : b).add(p, n);
  }
  a.merge(b);
  const Vec3 x(100.3, -0.2, 0.4);
  EXPECT_NEAR(a.error(x), all.error(x), 1e-9 * all.error(x));
  EXPECT_LT((a.mass_point() - all.mass_point()).norm(), 1e-12);
  EXPECT_EQ(a.count(), 20);
}

TEST(Qef, BoxConstrainedMinimiserMatchesBruteForce) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-1, 1);
  QefOptions exact;
  exact.eigen_threshold = 1e-12;
  for (int trial = 0; trial < 60; ++trial) {
    Qef q;
    const int n = 2 + trial % 5;
    for (int i = 0; i < n; ++i) {
      // Planes through points in the box whose intersection is mostly outside of it.
      const Vec3 p = Vec3(0.5, 0.5, 0.5) + 0.5 * Vec3(u(rng), u(rng), u(rng));
      q.add(p, Vec3(u(rng), u(rng), u(rng)).normalized());
    }
    const Box box = unit_box();
    const auto s = q.solve(box, exact);
    ASSERT_TRUE(box.contains(s.point, 1e-12)) << "trial " << trial;
    Vec3 arg;
    const double best = brute_force_min(q, box, arg);
    EXPECT_LE(s.error, best + 1e-9) << "trial " << trial << " solver " << s.point.transpose() << " brute "
                                    << arg.transpose();
  }
}

TEST(Qef, NeverClampsWhenTheMinimiserLeavesTheBox) {
  // Planes x = 2 and y = 0.5 - (x - 1): the unconstrained corner (2, -0.5) is outside;
  // clamping would give (1, 0) with error 1 + 0.125; the exact box minimum is on x = 1.
  Qef q;
  q.add(Vec3(2, 0.5, 0.5), Vec3(1, 0, 0));
  q.add(Vec3(1, 0.5, 0.5), Vec3(1, 1, 0).normalized());
  const auto s = q.solve(unit_box());
  EXPECT_TRUE(s.on_boundary);
  Vec3 arg;
  const double best = brute_force_min(q, unit_box(), arg);
  EXPECT_LE(s.error, best + 1e-12);
  const Vec3 clamped = q.solve_unconstrained().point.cwiseMax(Vec3::Zero()).cwiseMin(Vec3::Ones());
  EXPECT_LT(s.error, q.error(clamped) - 0.1);
}

TEST(Qef, StableFarFromTheOrigin) {
  // The same cube corner 1e7 away: still exact to the precision of the coordinates.
  const Vec3 far(1e7, -3e7, 2e7);
  Qef q;
  const Vec3 corner = far + Vec3(0.3, 0.6, 0.2);
  q.add(corner + Vec3(0, 0.2, 0.1), Vec3(1, 0, 0));
  q.add(corner + Vec3(0.1, 0, 0.3), Vec3(0, 1, 0));
  q.add(corner + Vec3(0.2, 0.1, 0), Vec3(0, 0, 1));
  q.add(corner + Vec3(0, 0.5, 0.5), Vec3(1, 0, 0));
  const auto s = q.solve(unit_box(far));
  EXPECT_LT((s.point - corner).norm(), 1e-8);
  EXPECT_LT(s.error, 1e-12);
  // And merged QEFs keep their error values exact there.
  Qef a = q, b;
  b.add(far + Vec3(0.5, 0.5, 0.9), Vec3(0, 0, 1));
  a.merge(b);
  EXPECT_NEAR(a.error(corner), 0.7 * 0.7, 1e-8);
}
