// The generator of `posewatch-body` (see builtin_model.h for what it makes and why).
//
// Pipeline: skeleton (24 SMPL joints + 5 end points, sole at y = 0) -> primitives (ellipsoids and tapered
// capsules, each owned by one joint) -> implicit field = smooth union -> surface nets -> projection onto the
// field's zero set and tangential relaxation -> triangles -> skinning weights (ownership, diffused along the
// surface, top 3) -> regressors (vertex rings around each target, non-negative, exact centroid) -> linear shape
// components (per-bone affine maps blended with the skinning weights) -> part labels -> shift into SMPL's frame.
#include "posewatch/body/builtin_model.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include "body/surface_nets.h"
#include "posewatch/body/joint_sets.h"
#include "posewatch/body/mesh_topology.h"

namespace posewatch::body {
namespace {

using Eigen::Vector3d;

// ---- Skeleton ------------------------------------------------------------------------------------------------
// Points 0..23 are the SMPL joints; then the end points of the leaf segments.
constexpr int kHeadTop = 24, kLeftFingertip = 25, kRightFingertip = 26, kLeftToe = 27, kRightToe = 28;
constexpr int kNumSkeletonPoints = 29;
// Vertical offset from the generator's frame (soles at y = 0) to SMPL's model frame.
constexpr double kFrameShiftY = -1.15;

// The body's left side is +x. Mirror() gives the right-side index of a left-side point.
int Mirror(int p) {
  switch (p) {
    case 1: return 2;   case 2: return 1;   case 4: return 5;   case 5: return 4;
    case 7: return 8;   case 8: return 7;   case 10: return 11; case 11: return 10;
    case 13: return 14; case 14: return 13; case 16: return 17; case 17: return 16;
    case 18: return 19; case 19: return 18; case 20: return 21; case 21: return 20;
    case 22: return 23; case 23: return 22; case kLeftFingertip: return kRightFingertip;
    case kRightFingertip: return kLeftFingertip; case kLeftToe: return kRightToe; case kRightToe: return kLeftToe;
    default: return p;
  }
}

Vector3d MirrorX(const Vector3d& p) { return Vector3d(-p.x(), p.y(), p.z()); }

// Neutral adult, 1.70 m, T-pose, metres, soles at y = 0. Left side given, right side mirrored.
std::vector<Vector3d> NeutralSkeleton() {
  std::vector<Vector3d> s(kNumSkeletonPoints, Vector3d::Zero());
  s[0] = {0.0, 0.950, 0.000};     // pelvis
  s[1] = {0.080, 0.880, 0.000};   // left hip
  s[3] = {0.0, 1.060, -0.015};    // spine1
  s[4] = {0.090, 0.490, 0.005};   // left knee
  s[6] = {0.0, 1.190, -0.010};    // spine2
  s[7] = {0.095, 0.085, -0.025};  // left ankle
  s[9] = {0.0, 1.250, -0.010};    // spine3
  s[10] = {0.100, 0.025, 0.110};  // left foot (ball)
  s[12] = {0.0, 1.455, -0.025};   // neck
  s[13] = {0.075, 1.375, -0.020}; // left collar
  s[15] = {0.0, 1.545, 0.000};    // head
  s[16] = {0.175, 1.405, -0.025}; // left shoulder
  s[18] = {0.440, 1.405, -0.030}; // left elbow
  s[20] = {0.685, 1.405, -0.025}; // left wrist
  s[22] = {0.770, 1.402, -0.025}; // left hand (knuckles)
  s[kHeadTop] = {0.0, 1.700, 0.010};
  s[kLeftFingertip] = {0.868, 1.398, -0.025};
  s[kLeftToe] = {0.105, 0.020, 0.190};
  for (int p : {1, 4, 7, 10, 13, 16, 18, 20, 22, kLeftFingertip, kLeftToe}) s[Mirror(p)] = MirrorX(s[p]);
  return s;
}

// The point each joint's segment points to (its "bone" end): a child joint or an end point.
constexpr std::array<int, 24> kBoneEnd = {3,  4,  5,  6,  7,  8,  9,  10, 11, 12, kLeftToe, kRightToe,
                                          15, 16, 17, kHeadTop, 18, 19, 20, 21, 22, 23, kLeftFingertip,
                                          kRightFingertip};

// ---- Primitives ----------------------------------------------------------------------------------------------
struct Primitive {
  enum Kind { kEllipsoid, kCone } kind;
  Vector3d a, b;     // ellipsoid: centre, radii; cone: end points
  double ra, rb;     // cone radii at a and b
  int owner;         // joint whose rotation moves this part
  // Bounding sphere and a factor such that Distance(x) >= (|x - centre| - radius) * factor outside it.
  Vector3d centre;
  double radius, factor;
};

Primitive Ellipsoid(const Vector3d& c, const Vector3d& r, int owner) {
  const double q = r.minCoeff() / r.maxCoeff();
  return {Primitive::kEllipsoid, c, r, 0, 0, owner, c, r.maxCoeff(), q * q};
}
Primitive Cone(const Vector3d& a, const Vector3d& b, double ra, double rb, int owner) {
  return {Primitive::kCone, a, b, ra, rb, owner, 0.5 * (a + b), 0.5 * (b - a).norm() + std::max(ra, rb), 1.0};
}

// A lower bound of Distance(p, x) (exact for the approximations used there).
double DistanceLowerBound(const Primitive& p, const Vector3d& x) {
  const double r = (x - p.centre).norm() - p.radius;
  return r > 0.0 ? r * p.factor : -1e9;
}

double Distance(const Primitive& p, const Vector3d& x) {
  if (p.kind == Primitive::kEllipsoid) {
    // Bound-preserving approximation of the ellipsoid's distance (exact sign, exact on the axes).
    const Vector3d q = (x - p.a).cwiseQuotient(p.b);
    const Vector3d q2 = (x - p.a).cwiseQuotient(p.b.cwiseProduct(p.b));
    const double k0 = q.norm(), k1 = q2.norm();
    if (k1 < 1e-12) return -p.b.minCoeff();
    return k0 * (k0 - 1.0) / k1;
  }
  const Vector3d ba = p.b - p.a;
  const double t = std::clamp((x - p.a).dot(ba) / ba.squaredNorm(), 0.0, 1.0);
  return (x - (p.a + t * ba)).norm() - (p.ra + t * (p.rb - p.ra));
}

// Polynomial smooth minimum with blend radius k (metres).
double SmoothMin(double a, double b, double k) {
  const double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - h * h * k * 0.25;
}

// Blend radii of the smooth union: the trunk's pieces merge widely (no creases between them), limbs and head
// more tightly (joints keep their shape).
constexpr double kTrunkBlendRadius = 0.07;
constexpr double kBlendRadius = 0.025;
// The first kNumTrunkPrimitives primitives form the trunk.
constexpr size_t kNumTrunkPrimitives = 4;

std::vector<Primitive> MakePrimitives(const std::vector<Vector3d>& s) {
  std::vector<Primitive> prims;
  // Torso (owned by the spine chain), front is +z.
  prims.push_back(Ellipsoid({0.0, 0.935, -0.010}, {0.160, 0.115, 0.105}, 0));  // pelvis
  prims.push_back(Ellipsoid({0.0, 1.065, 0.000}, {0.140, 0.110, 0.100}, 3));   // abdomen
  prims.push_back(Ellipsoid({0.0, 1.190, 0.000}, {0.150, 0.110, 0.105}, 6));   // lower chest
  prims.push_back(Ellipsoid({0.0, 1.300, -0.010}, {0.165, 0.130, 0.110}, 9));  // upper chest
  prims.push_back(Cone({0.0, 1.400, -0.030}, {0.0, 1.560, -0.010}, 0.058, 0.052, 12));  // neck
  prims.push_back(Ellipsoid({0.0, 1.595, 0.015}, {0.077, 0.105, 0.097}, 15));          // cranium
  prims.push_back(Ellipsoid({0.0, 1.535, 0.045}, {0.058, 0.050, 0.060}, 15));          // jaw
  prims.push_back(Ellipsoid({0.0, 1.585, 0.100}, {0.016, 0.026, 0.022}, 15));          // nose
  // Left limbs; the right ones are mirrored below.
  std::vector<Primitive> left;
  left.push_back(Ellipsoid({0.075, 0.860, -0.055}, {0.085, 0.100, 0.075}, 0));   // buttock
  left.push_back(Cone({0.020, 1.385, -0.030}, s[16], 0.060, 0.055, 13));        // shoulder girdle
  left.push_back(Ellipsoid({0.200, 1.415, -0.025}, {0.075, 0.060, 0.058}, 16)); // deltoid
  left.push_back(Cone(s[16], s[18], 0.052, 0.039, 16));                          // upper arm
  left.push_back(Cone(s[18], s[20], 0.038, 0.027, 18));                          // forearm
  left.push_back(Ellipsoid({0.510, 1.405, -0.030}, {0.080, 0.042, 0.045}, 18)); // forearm muscles
  left.push_back(Ellipsoid({0.735, 1.402, -0.025}, {0.058, 0.025, 0.046}, 20)); // palm
  left.push_back(Ellipsoid({0.815, 1.399, -0.025}, {0.058, 0.020, 0.043}, 22)); // fingers (mitten)
  left.push_back(Cone(s[1], s[4], 0.088, 0.053, 1));                            // thigh
  left.push_back(Ellipsoid({0.085, 0.700, 0.015}, {0.075, 0.160, 0.075}, 1));   // quadriceps
  left.push_back(Cone(s[4], s[7], 0.050, 0.034, 4));                            // shin
  left.push_back(Ellipsoid({0.090, 0.360, -0.025}, {0.050, 0.110, 0.050}, 4));  // calf
  left.push_back(Ellipsoid({0.097, 0.040, 0.040}, {0.045, 0.040, 0.105}, 7));   // foot
  left.push_back(Ellipsoid({0.100, 0.022, 0.150}, {0.043, 0.022, 0.040}, 10));  // toes
  for (const Primitive& p : left) {
    prims.push_back(p);
    prims.push_back(p.kind == Primitive::kCone ? Cone(MirrorX(p.a), MirrorX(p.b), p.ra, p.rb, Mirror(p.owner))
                                               : Ellipsoid(MirrorX(p.a), p.b, Mirror(p.owner)));
  }
  return prims;
}

// A primitive farther than f + k contributes nothing to SmoothMin (h = 0), so it is skipped exactly.
double Field(const std::vector<Primitive>& prims, const Vector3d& x) {
  double f = Distance(prims[0], x);
  for (size_t i = 1; i < prims.size(); ++i) {
    const double k = i < kNumTrunkPrimitives ? kTrunkBlendRadius : kBlendRadius;
    if (DistanceLowerBound(prims[i], x) >= f + k) continue;
    f = SmoothMin(f, Distance(prims[i], x), k);
  }
  return f;
}

Vector3d FieldGradient(const std::vector<Primitive>& prims, const Vector3d& x) {
  constexpr double e = 1e-5;
  Vector3d g;
  for (int c = 0; c < 3; ++c) {
    Vector3d d = Vector3d::Zero();
    d(c) = e;
    g(c) = (Field(prims, x + d) - Field(prims, x - d)) / (2.0 * e);
  }
  return g;
}

// Newton steps onto the zero set along the gradient, each step limited to `max_step`.
Vector3d Project(const std::vector<Primitive>& prims, Vector3d x, double max_step) {
  for (int it = 0; it < 6; ++it) {
    const double f = Field(prims, x);
    if (std::abs(f) < 1e-7) break;
    const Vector3d g = FieldGradient(prims, x);
    const double g2 = g.squaredNorm();
    if (g2 < 1e-12) break;
    Vector3d step = -f * g / g2;
    const double n = step.norm();
    if (n > max_step) step *= max_step / n;
    x += step;
  }
  return x;
}

// ---- Regressors ----------------------------------------------------------------------------------------------
// Non-negative weights w over vertices near `target`, summing to 1, with sum_i w_i v_i = target (when the target
// lies inside the hull of the ring), staying close to a Gaussian prior around the target.
std::vector<std::pair<int, double>> RingWeights(const std::vector<Vector3d>& verts, const Vector3d& target) {
  double d_min = 1e9;
  for (const Vector3d& v : verts) d_min = std::min(d_min, (v - target).norm());
  double radius = std::max(1.25 * d_min, 0.02);
  std::vector<std::pair<int, double>> best;
  double best_residual = 1e9;
  for (int attempt = 0; attempt < 25; ++attempt, radius *= 1.12) {
    std::vector<int> idx;
    for (size_t i = 0; i < verts.size(); ++i) {
      if ((verts[i] - target).norm() <= radius) idx.push_back(static_cast<int>(i));
    }
    if (idx.size() < 4) continue;
    const int n = static_cast<int>(idx.size());
    Eigen::VectorXd u(n);
    for (int i = 0; i < n; ++i) {
      const double r = (verts[static_cast<size_t>(idx[i])] - target).norm() / radius;
      u(i) = std::exp(-2.0 * r * r);
    }
    u /= u.sum();
    std::vector<char> active(static_cast<size_t>(n), 1);
    Eigen::VectorXd w = u;
    for (int iter = 0; iter < 50; ++iter) {
      // minimise sum (w-u)^2/u over active entries s.t. A w = b; closed form w = u + U A^T lambda.
      Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
      Eigen::Vector4d r = Eigen::Vector4d(target.x(), target.y(), target.z(), 1.0);
      for (int i = 0; i < n; ++i) {
        if (!active[static_cast<size_t>(i)]) continue;
        const Vector3d& v = verts[static_cast<size_t>(idx[i])];
        const Eigen::Vector4d a(v.x(), v.y(), v.z(), 1.0);
        M += u(i) * a * a.transpose();
        r -= u(i) * a;
      }
      const Eigen::Vector4d lambda = M.ldlt().solve(r);
      bool clipped = false;
      for (int i = 0; i < n; ++i) {
        if (!active[static_cast<size_t>(i)]) {
          w(i) = 0.0;
          continue;
        }
        const Vector3d& v = verts[static_cast<size_t>(idx[i])];
        w(i) = u(i) * (1.0 + Eigen::Vector4d(v.x(), v.y(), v.z(), 1.0).dot(lambda));
        if (w(i) < 0.0) {
          active[static_cast<size_t>(i)] = 0;
          clipped = true;
        }
      }
      if (!clipped) break;
    }
    for (int i = 0; i < n; ++i) w(i) = std::max(0.0, w(i));
    if (w.sum() <= 0.0) continue;
    w /= w.sum();
    Vector3d c = Vector3d::Zero();
    for (int i = 0; i < n; ++i) c += w(i) * verts[static_cast<size_t>(idx[i])];
    const double residual = (c - target).norm();
    if (residual < best_residual) {
      best_residual = residual;
      best.clear();
      for (int i = 0; i < n; ++i) {
        if (w(i) > 0.0) best.emplace_back(idx[i], w(i));
      }
    }
    if (residual < 1e-6) break;
  }
  return best;
}

// ---- Reference points ----------------------------------------------------------------------------------------
struct Targets {
  std::vector<Vector3d> h36m;   // 17
  std::vector<Vector3d> lsp14;  // 14
};

Targets MakeTargets(const std::vector<Vector3d>& s) {
  Targets t;
  const Vector3d l_hip(0.100, 0.885, 0.000), r_hip = MirrorX(l_hip);
  const Vector3d pelvis = 0.5 * (l_hip + r_hip);
  const Vector3d thorax(0.0, 1.410, -0.025);
  t.h36m = {pelvis, l_hip, s[4], s[7], r_hip, s[5], s[8],
            0.5 * (pelvis + thorax) + Vector3d(0.0, 0.0, -0.020), thorax,
            Vector3d(0.0, 1.570, 0.060),   // neck/nose
            Vector3d(0.0, 1.655, 0.020),   // head
            s[16], s[18], s[20], s[17], s[19], s[21]};
  const Vector3d neck_lsp(0.0, 1.470, -0.015);
  const Vector3d head_top(0.0, 1.690, 0.010);  // 1 cm below the crown, inside the surface
  t.lsp14 = {s[8], s[5], r_hip, l_hip, s[4], s[7], s[21], s[19], s[17], s[16], s[18], s[20], neck_lsp, head_top};
  return t;
}

// ---- Shape components ----------------------------------------------------------------------------------------
// Component k moves skeleton point p by dP[p] and scales the two radial axes of bone b by (1 + d1[b]), (1 + d2[b]),
// per unit beta; `belly` adds a forward bump of that many metres.
struct ShapeComponent {
  std::vector<Vector3d> dP = std::vector<Vector3d>(kNumSkeletonPoints, Vector3d::Zero());
  std::array<double, 24> d1{}, d2{};
  double belly_m = 0.0;
};

constexpr int kLeftArmChain[] = {16, 18, 20, 22, kLeftFingertip};
constexpr int kLeftLegBelowHip[] = {4, 7, 10, kLeftToe};

void SetSym(ShapeComponent& c, int left_point, const Vector3d& left_delta) {
  c.dP[static_cast<size_t>(left_point)] = left_delta;
  c.dP[static_cast<size_t>(Mirror(left_point))] = MirrorX(left_delta);
}
void SetRadialSym(ShapeComponent& c, int left_joint, double d1, double d2) {
  c.d1[static_cast<size_t>(left_joint)] = d1;
  c.d2[static_cast<size_t>(left_joint)] = d2;
  c.d1[static_cast<size_t>(Mirror(left_joint))] = d1;
  c.d2[static_cast<size_t>(Mirror(left_joint))] = d2;
}

std::vector<ShapeComponent> MakeShapeComponents(const std::vector<Vector3d>& s) {
  std::vector<ShapeComponent> comps(kBuiltinNumBetas);
  {  // 0 stature: uniform scale about the pelvis joint.
    ShapeComponent& c = comps[0];
    const double k = 0.044;
    for (int p = 0; p < kNumSkeletonPoints; ++p) c.dP[static_cast<size_t>(p)] = k * (s[static_cast<size_t>(p)] - s[0]);
    c.d1.fill(k);
    c.d2.fill(k);
  }
  {  // 1 girth.
    ShapeComponent& c = comps[1];
    for (int b : {0, 3, 6, 9}) c.d1[static_cast<size_t>(b)] = c.d2[static_cast<size_t>(b)] = 0.06;
    c.d1[12] = c.d2[12] = 0.04;
    for (int b : {1, 4, 13, 16, 18}) SetRadialSym(c, b, 0.06, 0.06);
    SetSym(c, 13, {0.005, 0.0, 0.0});
    for (int p : kLeftArmChain) SetSym(c, p, {0.010, 0.0, 0.0});
    SetSym(c, 1, {0.006, 0.0, 0.0});
    for (int p : kLeftLegBelowHip) SetSym(c, p, {0.006, 0.0, 0.0});
    c.belly_m = 0.008;
  }
  {  // 2 shoulder width.
    ShapeComponent& c = comps[2];
    SetSym(c, 13, {0.006, 0.0, 0.0});
    for (int p : kLeftArmChain) SetSym(c, p, {0.020, 0.0, 0.0});
    c.d1[9] = 0.06;
    c.d1[6] = 0.03;
  }
  {  // 3 hip width: pelvis 10% wider (1.6 cm per side at its widest), the hip joints with it (10% of their
     // 8 cm offset), knees and feet out a little less.
    ShapeComponent& c = comps[3];
    c.d1[0] = 0.10;
    c.d1[3] = 0.03;
    SetSym(c, 1, {0.10 * s[1].x(), 0.0, 0.0});
    SetSym(c, 4, {0.005, 0.0, 0.0});
    for (int p : {7, 10, kLeftToe}) SetSym(c, p, {0.003, 0.0, 0.0});
  }
  {  // 4 leg proportion: legs 2.5 cm longer, everything above the pelvis 2.5 cm lower at the crown.
    ShapeComponent& c = comps[4];
    SetSym(c, 4, {0.0, -0.012, 0.0});
    for (int p : {7, 10, kLeftToe}) SetSym(c, p, {0.0, -0.025, 0.0});
    c.dP[3] = {0.0, -0.004, 0.0};
    c.dP[6] = {0.0, -0.009, 0.0};
    c.dP[9] = {0.0, -0.012, 0.0};
    c.dP[12] = {0.0, -0.020, 0.0};
    c.dP[15] = {0.0, -0.023, 0.0};
    c.dP[kHeadTop] = {0.0, -0.025, 0.0};
    SetSym(c, 13, {0.0, -0.018, 0.0});
    for (int p : kLeftArmChain) SetSym(c, p, {0.0, -0.018, 0.0});
  }
  {  // 5 arm length.
    ShapeComponent& c = comps[5];
    SetSym(c, 18, {0.010, 0.0, 0.0});
    SetSym(c, 20, {0.021, 0.0, 0.0});
    SetSym(c, 22, {0.024, 0.0, 0.0});
    SetSym(c, kLeftFingertip, {0.025, 0.0, 0.0});
  }
  {  // 6 head size: scale the head about the head joint.
    ShapeComponent& c = comps[6];
    c.dP[kHeadTop] = 0.06 * (s[kHeadTop] - s[15]);
    c.d1[15] = c.d2[15] = 0.06;
  }
  {  // 7 chest depth (e2 of the spine bones is front-to-back).
    ShapeComponent& c = comps[7];
    c.d2[6] = 0.06;
    c.d2[9] = 0.08;
  }
  {  // 8 belly.
    comps[8].belly_m = 0.015;
  }
  {  // 9 muscularity.
    ShapeComponent& c = comps[9];
    for (int b : {1, 4, 16, 18}) SetRadialSym(c, b, 0.07, 0.07);
    SetRadialSym(c, 13, 0.05, 0.05);
    c.d1[9] = c.d2[9] = 0.03;
    c.d1[3] = -0.02;
  }
  return comps;
}

// Bone frame of joint b: origin J_b, axis towards its end point, radial axes e1 (width; x unless the bone runs
// along x, then y) and e2 = axis x e1.
struct BoneFrame {
  Vector3d origin, axis, e1, e2;
  double length;
};

std::vector<BoneFrame> BoneFrames(const std::vector<Vector3d>& s) {
  std::vector<BoneFrame> frames(24);
  for (int b = 0; b < 24; ++b) {
    BoneFrame& f = frames[static_cast<size_t>(b)];
    f.origin = s[static_cast<size_t>(b)];
    const Vector3d d = s[static_cast<size_t>(kBoneEnd[static_cast<size_t>(b)])] - f.origin;
    f.length = d.norm();
    f.axis = d / f.length;
    Vector3d ref = std::abs(f.axis.x()) > 0.7 ? Vector3d::UnitY() : Vector3d::UnitX();
    f.e1 = (ref - ref.dot(f.axis) * f.axis).normalized();
    f.e2 = f.axis.cross(f.e1);
  }
  return frames;
}

// Displacement of a point x under component c for a bone b (linear in c).
Vector3d BoneDisplacement(const ShapeComponent& c, const BoneFrame& f, int b, const Vector3d& x) {
  const Vector3d q = x - f.origin;
  const double alpha = q.dot(f.axis);
  const Vector3d d_origin = c.dP[static_cast<size_t>(b)];
  const Vector3d d_end = c.dP[static_cast<size_t>(kBoneEnd[static_cast<size_t>(b)])];
  // The axial coordinate follows the bone's end points (stretch and shear); radial coordinates scale.
  return d_origin + (alpha / f.length) * (d_end - d_origin) + c.d1[static_cast<size_t>(b)] * q.dot(f.e1) * f.e1 +
         c.d2[static_cast<size_t>(b)] * q.dot(f.e2) * f.e2;
}

// Forward bump on the abdomen: 1 at the navel's front, fading over ~10 cm vertically and towards the sides.
double BellyProfile(const Vector3d& x, double torso_weight) {
  const double y = (x.y() - 1.030) / 0.100;
  const double front = std::clamp((x.z() - 0.0) / 0.100, 0.0, 1.0);
  const double side = std::clamp(1.0 - std::abs(x.x()) / 0.150, 0.0, 1.0);
  return torso_weight * std::exp(-y * y) * front * front * side;
}

BodyPart PartOfJoint(int j) {
  switch (j) {
    case 12: case 15: return BodyPart::kHead;
    case 16: case 18: case 20: case 22: return BodyPart::kLeftArm;
    case 17: case 19: case 21: case 23: return BodyPart::kRightArm;
    case 1: case 4: case 7: case 10: return BodyPart::kLeftLeg;
    case 2: case 5: case 8: case 11: return BodyPart::kRightLeg;
    default: return BodyPart::kTorso;
  }
}

}  // namespace

base::Status BuiltinModelOptions::Validate() const {
  if (!(grid_spacing_m >= 0.01 && grid_spacing_m <= 0.05)) {
    return base::InvalidArgumentError("BuiltinModelOptions.grid_spacing_m: expected a value in [0.01, 0.05] m, found " +
                                      std::to_string(grid_spacing_m));
  }
  if (relax_iterations < 0 || relax_iterations > 100) {
    return base::InvalidArgumentError("BuiltinModelOptions.relax_iterations: expected a value in [0, 100], found " +
                                      std::to_string(relax_iterations));
  }
  if (weight_diffusion_iterations < 0 || weight_diffusion_iterations > 500) {
    return base::InvalidArgumentError(
        "BuiltinModelOptions.weight_diffusion_iterations: expected a value in [0, 500], found " +
        std::to_string(weight_diffusion_iterations));
  }
  return base::Status::Ok();
}

BuiltinReferencePoints BuiltinReference() {
  const std::vector<Vector3d> s = NeutralSkeleton();
  const Targets t = MakeTargets(s);
  const Vector3d shift(0.0, kFrameShiftY, 0.0);
  BuiltinReferencePoints r;
  r.smpl_joints.resize(24, 3);
  for (int j = 0; j < 24; ++j) r.smpl_joints.row(j) = (s[static_cast<size_t>(j)] + shift).cast<float>().transpose();
  r.h36m_joints.resize(17, 3);
  for (int j = 0; j < 17; ++j) r.h36m_joints.row(j) = (t.h36m[static_cast<size_t>(j)] + shift).cast<float>().transpose();
  r.lsp14_joints.resize(14, 3);
  for (int j = 0; j < 14; ++j) r.lsp14_joints.row(j) = (t.lsp14[static_cast<size_t>(j)] + shift).cast<float>().transpose();
  r.stature_m = static_cast<float>(s[kHeadTop].y());
  return r;
}

namespace {

// The steps of GenerateBuiltinModelData, in the order it runs them.

using Triangles = std::vector<std::array<int, 3>>;

// 1. Polygonise. Bounds from the skeleton with a margin of three cells.
internal::QuadMesh Polygonise(const std::vector<Primitive>& prims, double h) {
  internal::GridSpec grid;
  grid.h = h;
  const Vector3d lo(-0.95, -0.05, -0.20), hi(0.95, 1.75, 0.28);
  grid.origin = lo;
  grid.nx = static_cast<int>(std::ceil((hi.x() - lo.x()) / h)) + 1;
  grid.ny = static_cast<int>(std::ceil((hi.y() - lo.y()) / h)) + 1;
  grid.nz = static_cast<int>(std::ceil((hi.z() - lo.z()) / h)) + 1;
  // Centre the grid on x = 0 so that the mesh is mirror-symmetric up to the diagonal choice.
  grid.origin.x() = -0.5 * h * (grid.nx - 1);
  const auto field = [&](const Vector3d& x) { return Field(prims, x); };
  return internal::SurfaceNets(field, grid);
}

// 2. Onto the surface, then tangential relaxation with reprojection.
void ProjectAndRelax(const std::vector<Primitive>& prims, double h, int iterations, internal::QuadMesh* qm) {
  std::vector<Vector3d>& verts = qm->vertices;
  const int V = static_cast<int>(verts.size());
  for (Vector3d& v : verts) v = Project(prims, v, h);
  const std::vector<std::vector<int>> qnb = internal::NeighbourLists<4>(V, qm->quads);
  for (int it = 0; it < iterations; ++it) {
    std::vector<Vector3d> next = verts;
    for (int i = 0; i < V; ++i) {
      const auto& nb = qnb[static_cast<size_t>(i)];
      if (nb.empty()) continue;
      Vector3d c = Vector3d::Zero();
      for (int j : nb) c += verts[static_cast<size_t>(j)];
      c /= static_cast<double>(nb.size());
      const Vector3d n = FieldGradient(prims, verts[static_cast<size_t>(i)]).normalized();
      Vector3d d = c - verts[static_cast<size_t>(i)];
      d -= d.dot(n) * n;
      next[static_cast<size_t>(i)] = Project(prims, verts[static_cast<size_t>(i)] + 0.5 * d, h);
    }
    verts.swap(next);
  }
}

// 3. Triangles: split each quad along its shorter diagonal.
Triangles SplitQuads(const internal::QuadMesh& qm) {
  const std::vector<Vector3d>& verts = qm.vertices;
  Triangles tris;
  tris.reserve(qm.quads.size() * 2);
  for (const auto& q : qm.quads) {
    const double d02 = (verts[static_cast<size_t>(q[0])] - verts[static_cast<size_t>(q[2])]).squaredNorm();
    const double d13 = (verts[static_cast<size_t>(q[1])] - verts[static_cast<size_t>(q[3])]).squaredNorm();
    if (d02 <= d13) {
      tris.push_back({q[0], q[1], q[2]});
      tris.push_back({q[0], q[2], q[3]});
    } else {
      tris.push_back({q[0], q[1], q[3]});
      tris.push_back({q[1], q[2], q[3]});
    }
  }
  return tris;
}

// 4. Skinning weights: ownership by the nearest primitive, diffused along the surface, top 3 kept.
Eigen::MatrixXd DiffusedOwnership(const std::vector<Primitive>& prims, const std::vector<Vector3d>& verts,
                                  const Triangles& tris, int iterations) {
  const int V = static_cast<int>(verts.size());
  const std::vector<std::vector<int>> nb = internal::NeighbourLists<3>(V, tris);
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(V, 24);
  for (int i = 0; i < V; ++i) {
    double best = 1e9;
    int owner = 0;
    for (const Primitive& p : prims) {
      const double dist = Distance(p, verts[static_cast<size_t>(i)]);
      if (dist < best) {
        best = dist;
        owner = p.owner;
      }
    }
    w(i, owner) = 1.0;
  }
  for (int it = 0; it < iterations; ++it) {
    Eigen::MatrixXd next(V, 24);
    for (int i = 0; i < V; ++i) {
      Eigen::RowVectorXd mean = Eigen::RowVectorXd::Zero(24);
      for (int j : nb[static_cast<size_t>(i)]) mean += w.row(j);
      mean /= static_cast<double>(nb[static_cast<size_t>(i)].size());
      next.row(i) = 0.5 * w.row(i) + 0.5 * mean;
    }
    w.swap(next);
  }
  return w;
}

// Keep at most 3 influences per vertex without a seam: subtract the 4th-largest weight from the top 3 (so a
// joint's weight reaches 0 exactly where it would drop out of the top 3; weights stay continuous over the
// surface), then renormalise.
void KeepTopThreeInfluences(const Eigen::MatrixXd& w, BodyModelData* d) {
  const int V = static_cast<int>(w.rows());
  d->weights.setZero(V, 24);
  for (int i = 0; i < V; ++i) {
    std::array<int, 24> order;
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return w(i, a) > w(i, b); });
    const double floor = w(i, order[3]);
    double sum = 0.0;
    for (int r = 0; r < 3; ++r) sum += w(i, order[static_cast<size_t>(r)]) - floor;
    for (int r = 0; r < 3; ++r) {
      const int j = order[static_cast<size_t>(r)];
      d->weights(i, j) = static_cast<float>((w(i, j) - floor) / sum);
    }
  }
}

// 5. A regressor (in the generator frame; translation-invariant since rows sum to 1).
geometry::MatrixXfR MakeRegressor(const std::vector<Vector3d>& verts, const std::vector<Vector3d>& targets) {
  const int V = static_cast<int>(verts.size());
  geometry::MatrixXfR r = geometry::MatrixXfR::Zero(static_cast<int64_t>(targets.size()), V);
  for (size_t j = 0; j < targets.size(); ++j) {
    const auto ring = RingWeights(verts, targets[j]);
    double sum = 0.0;
    for (const auto& [i, wt] : ring) sum += wt;
    for (const auto& [i, wt] : ring) r(static_cast<int64_t>(j), i) = static_cast<float>(wt / sum);
  }
  return r;
}

// 6. Shape components: each vertex moves with the bones that skin it, plus the belly profile on the torso.
void AddShapeDirections(const std::vector<Vector3d>& skel, const std::vector<Vector3d>& verts, BodyModelData* d) {
  const int V = static_cast<int>(verts.size());
  const std::vector<ShapeComponent> comps = MakeShapeComponents(skel);
  const std::vector<BoneFrame> frames = BoneFrames(skel);
  d->shapedirs.setZero(3 * V, kBuiltinNumBetas);
  for (int i = 0; i < V; ++i) {
    const Vector3d& x = verts[static_cast<size_t>(i)];
    const double torso_weight = d->weights(i, 0) + d->weights(i, 3) + d->weights(i, 6);
    for (int k = 0; k < kBuiltinNumBetas; ++k) {
      Vector3d disp = Vector3d::Zero();
      for (int b = 0; b < 24; ++b) {
        const double wb = d->weights(i, b);
        if (wb == 0.f) continue;
        disp += wb * BoneDisplacement(comps[static_cast<size_t>(k)], frames[static_cast<size_t>(b)], b, x);
      }
      disp.z() += comps[static_cast<size_t>(k)].belly_m * BellyProfile(x, torso_weight);
      for (int c = 0; c < 3; ++c) d->shapedirs(3 * i + c, k) = static_cast<float>(disp(c));
    }
  }
  for (const ShapeComponentInfo& info : kBuiltinShapeComponents) d->shape_component_names.emplace_back(info.name);
}

// 7. Part labels: the part with the largest summed weight over the face's vertices.
void LabelFaceParts(const Triangles& tris, BodyModelData* d) {
  d->face_parts.resize(tris.size());
  for (size_t f = 0; f < tris.size(); ++f) {
    std::array<double, kNumBodyParts> score{};
    for (int c = 0; c < 3; ++c) {
      for (int j = 0; j < 24; ++j) score[static_cast<size_t>(PartOfJoint(j))] += d->weights(tris[f][static_cast<size_t>(c)], j);
    }
    d->face_parts[f] = static_cast<uint8_t>(std::max_element(score.begin(), score.end()) - score.begin());
  }
}

}  // namespace

base::StatusOr<BodyModelData> GenerateBuiltinModelData(const BuiltinModelOptions& options) {
  POSEWATCH_RETURN_IF_ERROR(options.Validate());
  const std::vector<Vector3d> skel = NeutralSkeleton();
  const std::vector<Primitive> prims = MakePrimitives(skel);
  const double h = options.grid_spacing_m;

  internal::QuadMesh qm = Polygonise(prims, h);
  const int V = static_cast<int>(qm.vertices.size());
  ProjectAndRelax(prims, h, options.relax_iterations, &qm);
  const std::vector<Vector3d>& verts = qm.vertices;
  const Triangles tris = SplitQuads(qm);

  BodyModelData d;
  d.name = kBuiltinModelName;
  d.faces.resize(static_cast<int64_t>(tris.size()), 3);
  for (size_t f = 0; f < tris.size(); ++f) {
    for (int c = 0; c < 3; ++c) d.faces(static_cast<int64_t>(f), c) = tris[f][static_cast<size_t>(c)];
  }
  const MeshTopology topo = AnalyzeTopology(d.faces, V);
  if (!topo.IsTopologicalSphere()) {
    return base::InternalError("posewatch-body generator (grid spacing " + std::to_string(h) +
                               " m): the surface is not a closed genus-0 manifold: " + topo.Summary());
  }

  KeepTopThreeInfluences(DiffusedOwnership(prims, verts, tris, options.weight_diffusion_iterations), &d);
  d.j_regressor = MakeRegressor(verts, std::vector<Vector3d>(skel.begin(), skel.begin() + 24));
  const Targets targets = MakeTargets(skel);
  d.regressors["h36m"] = MakeRegressor(verts, targets.h36m);
  d.regressors["lsp14"] = MakeRegressor(verts, targets.lsp14);
  AddShapeDirections(skel, verts, &d);
  LabelFaceParts(tris, &d);

  // 8. Into SMPL's frame; posedirs stay zero (0x0).
  d.v_template.resize(V, 3);
  for (int i = 0; i < V; ++i) {
    d.v_template.row(i) = (verts[static_cast<size_t>(i)] + Vector3d(0.0, kFrameShiftY, 0.0)).cast<float>().transpose();
  }
  d.parents = kSmplParents;
  return d;
}

}  // namespace posewatch::body
