#include "sim/physics.hpp"

#include <btBulletDynamicsCommon.h>
#include <LinearMath/btConvexHullComputer.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

namespace picker::sim {
namespace {
constexpr double kMmToM = 0.001;
constexpr btScalar kHullMarginM = 0.0005;  // parts' collision margin (boxes keep theirs inside)
constexpr double kStepS = 1.0 / 240.0;     // one physics step, settling or sweeping

btTransform toBt(const Pose& p) {
  const Eigen::Quaterniond q(p.linear());
  const Eigen::Vector3d t = p.translation() * kMmToM;
  return btTransform(btQuaternion(q.x(), q.y(), q.z(), q.w()), btVector3(t.x(), t.y(), t.z()));
}

Pose fromBt(const btTransform& t) {
  const btQuaternion q = t.getRotation();
  Pose p = Pose::Identity();
  p.linear() = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized().toRotationMatrix();
  const btVector3& o = t.getOrigin();
  p.translation() = Eigen::Vector3d(o.x(), o.y(), o.z()) / kMmToM;
  return p;
}
}  // namespace

struct Physics::Impl {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::vector<std::unique_ptr<btDefaultMotionState>> states;
  std::vector<std::unique_ptr<btRigidBody>> statics;
  std::map<int, std::unique_ptr<btRigidBody>> parts;
  std::map<int, Pose> com_T_part;  // per part: its mesh frame seen from its body (centre of mass) frame
  int next_id = 0;

  Impl() { world.setGravity(btVector3(0, 0, -9.81)); }
  ~Impl() {
    for (auto& [id, b] : parts) world.removeRigidBody(b.get());
    for (auto& b : statics) world.removeRigidBody(b.get());
  }
  int idOf(const btCollisionObject* o) const {
    for (const auto& [id, b] : parts)
      if (b.get() == o) return id;
    return -1;
  }
};

Physics::Physics() : impl_(std::make_unique<Impl>()) {}
Physics::~Physics() = default;

void Physics::addStaticBox(const BoxShape& box) {
  const Eigen::Vector3d h = box.half_extents_mm * kMmToM;
  auto shape = std::make_unique<btBoxShape>(btVector3(h.x(), h.y(), h.z()));
  shape->setMargin(kHullMarginM);
  auto state = std::make_unique<btDefaultMotionState>(toBt(box.base_T_box));
  btRigidBody::btRigidBodyConstructionInfo info(0.0, state.get(), shape.get());
  info.m_friction = 0.6;
  auto body = std::make_unique<btRigidBody>(info);
  impl_->world.addRigidBody(body.get());
  impl_->shapes.push_back(std::move(shape));
  impl_->states.push_back(std::move(state));
  impl_->statics.push_back(std::move(body));
}

int Physics::addPart(const TriangleMesh& mesh, const Pose& base_T_part, double mass_kg, const Eigen::Vector3d& centre_of_mass_mm) {
  // A Bullet body turns about its own origin: the hull is built about the centre of mass (a tower
  // bobbin's lies 15 mm from its mesh's origin, towards its wide end).
  const Pose com_T_part(Eigen::Translation3d(-centre_of_mass_mm));
  // Bullet collides a convex hull inflated by its margin: the hull is shrunk by that margin first
  // (each face moved in along its normal), so the part rests with its mesh touching what carries
  // it (an unshrunk hull left every part 0.49 mm above the floor, 0.98 above the part below).
  std::vector<double> coords;
  coords.reserve(mesh.vertices.size() * 3);
  for (const auto& v : mesh.vertices)
    for (int k = 0; k < 3; ++k) coords.push_back((v[k] - centre_of_mass_mm[k]) * kMmToM);
  btConvexHullComputer computer;
  const btScalar margin = computer.compute(coords.data(), 3 * sizeof(double), static_cast<int>(mesh.vertices.size()),
                                           kHullMarginM, 0.25);  // at most a quarter of the inner radius
  auto hull = std::make_unique<btConvexHullShape>();
  const bool shrunk = margin >= 0 && computer.vertices.size() >= 4;  // else (a flat mesh) as it is, inflated
  if (shrunk)
    for (int i = 0; i < computer.vertices.size(); ++i) hull->addPoint(computer.vertices[i], false);
  else
    for (size_t i = 0; i < mesh.vertices.size(); ++i)
      hull->addPoint(btVector3(coords[3 * i], coords[3 * i + 1], coords[3 * i + 2]), false);
  hull->recalcLocalAabb();
  hull->optimizeConvexHull();
  hull->setMargin(shrunk ? margin : kHullMarginM);
  btVector3 inertia(0, 0, 0);
  hull->calculateLocalInertia(mass_kg, inertia);
  auto state = std::make_unique<btDefaultMotionState>(toBt(base_T_part * com_T_part.inverse()));
  btRigidBody::btRigidBodyConstructionInfo info(mass_kg, state.get(), hull.get(), inertia);
  info.m_friction = 0.5;
  info.m_rollingFriction = 0.002;
  info.m_restitution = 0.05;
  info.m_linearDamping = 0.05;
  info.m_angularDamping = 0.1;
  auto body = std::make_unique<btRigidBody>(info);
  body->setCcdMotionThreshold(0.01);
  body->setCcdSweptSphereRadius(0.01);
  impl_->world.addRigidBody(body.get());
  impl_->shapes.push_back(std::move(hull));
  impl_->states.push_back(std::move(state));
  const int id = impl_->next_id++;
  impl_->parts[id] = std::move(body);
  impl_->com_T_part[id] = com_T_part;
  return id;
}

void Physics::removePart(int id) {
  auto it = impl_->parts.find(id);
  if (it == impl_->parts.end()) return;
  impl_->world.removeRigidBody(it->second.get());
  impl_->parts.erase(it);
  impl_->com_T_part.erase(id);
  for (auto& [other, b] : impl_->parts) b->activate(true);  // the rest may move now
}

bool Physics::exists(int id) const { return impl_->parts.count(id) > 0; }

Pose Physics::pose(int id) const {
  const auto& b = impl_->parts.at(id);
  btTransform t;
  b->getMotionState()->getWorldTransform(t);
  return fromBt(t) * impl_->com_T_part.at(id);
}

SettleReport Physics::settle(double max_s) {
  SettleReport r;
  int calm_steps = 0;
  for (double t = 0; t < max_s; t += kStepS) {
    impl_->world.stepSimulation(kStepS, 1, kStepS);
    r.simulated_s = t + kStepS;
    bool calm = true;
    for (const auto& [id, b] : impl_->parts) {
      if (b->getLinearVelocity().length() > 0.002 || b->getAngularVelocity().length() > 0.02) {
        calm = false;
        break;
      }
    }
    calm_steps = calm ? calm_steps + 1 : 0;
    if (calm_steps >= 24) {  // 0.1 s without motion
      r.at_rest = true;
      break;
    }
  }
  r.max_penetration_mm = maxPenetrationMm();
  return r;
}

void Physics::sweepTool(double radius_mm, double length_mm, const std::vector<Pose>& base_T_tcp, double speed_mm_s) {
  if (base_T_tcp.size() < 2 || speed_mm_s <= 0) return;
  const double r = radius_mm * kMmToM, half = length_mm / 2 * kMmToM;
  btCylinderShapeZ shape(btVector3(r, r, half));
  const Pose tcp_T_body(Eigen::Translation3d(0, 0, -length_mm / 2));
  btDefaultMotionState state(toBt(base_T_tcp.front() * tcp_T_body));
  btRigidBody::btRigidBodyConstructionInfo info(0.0, &state, &shape);
  info.m_friction = 0.5;
  btRigidBody body(info);
  body.setCollisionFlags(body.getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
  body.setActivationState(DISABLE_DEACTIVATION);
  impl_->world.addRigidBody(&body);
  for (auto& [id, b] : impl_->parts) b->activate(true);
  for (size_t i = 1; i < base_T_tcp.size(); ++i) {
    const Pose& a = base_T_tcp[i - 1];
    const Pose& b = base_T_tcp[i];
    const Eigen::Quaterniond qa(a.linear()), qb(b.linear());
    const double length = (b.translation() - a.translation()).norm();
    const int steps = std::max(1, static_cast<int>(std::ceil(length / (speed_mm_s * kStepS))));
    for (int k = 1; k <= steps; ++k) {
      const double t = static_cast<double>(k) / steps;
      Pose p = Pose::Identity();
      p.linear() = qa.slerp(t, qb).toRotationMatrix();
      p.translation() = a.translation() + t * (b.translation() - a.translation());
      state.setWorldTransform(toBt(p * tcp_T_body));  // a kinematic body: Bullet reads its motion state
      impl_->world.stepSimulation(kStepS, 1, kStepS);
    }
  }
  impl_->world.removeRigidBody(&body);
}

double Physics::maxPenetrationMm() const {
  double worst = 0;
  auto& d = impl_->dispatcher;
  for (int i = 0; i < d.getNumManifolds(); ++i) {
    const btPersistentManifold* m = d.getManifoldByIndexInternal(i);
    for (int k = 0; k < m->getNumContacts(); ++k)
      worst = std::max(worst, -m->getContactPoint(k).getDistance() / kMmToM);
  }
  return worst;
}

std::vector<int> Physics::touchingAbove(int id, bool resting_only) const {
  std::vector<int> out;
  const auto it = impl_->parts.find(id);
  if (it == impl_->parts.end()) return out;
  const btRigidBody* self = it->second.get();
  auto& d = impl_->dispatcher;
  // Resting on it: touching it, through a contact whose normal is within kRestDeg of vertical
  // with the other body on the upper side, and the other's centre higher. A neighbour touching
  // the flank (a normal near horizontal) pushes sideways and does not hold the part down. Nor does
  // one a fraction of a millimetre away, or one beside it with its top level with the part's:
  // where blocks' top edges come near or cross, the contact's normal may point up (in simulated
  // heaps of cubes, most of the pads that "pinned" parts were such neighbours).
  constexpr double kRestDeg = 45.0;
  constexpr double kTouchingM = 0.001;   // a neighbour this near touches: a layer of the heap
  constexpr double kRestingM = 0.00005;  // one resting on it (Bullet leaves it a little inside)
  constexpr double kHigherM = 0.005;     // a layer above, or a part on top: its centre this much higher
  const double min_up = std::cos(kRestDeg * M_PI / 180.0);
  for (int i = 0; i < d.getNumManifolds(); ++i) {
    const btPersistentManifold* m = d.getManifoldByIndexInternal(i);
    const btCollisionObject* a = m->getBody0();
    const btCollisionObject* b = m->getBody1();
    if (a != self && b != self) continue;
    const btCollisionObject* other = a == self ? b : a;
    const int other_id = impl_->idOf(other);
    if (other_id < 0) continue;
    bool touching = false, rests = false;
    for (int k = 0; k < m->getNumContacts(); ++k) {
      const btManifoldPoint& p = m->getContactPoint(k);
      if (p.getDistance() >= kTouchingM) continue;
      touching = true;
      // normalWorldOnB points from body 1 towards body 0: up towards the other when self is body 1.
      const double up = (b == self ? 1.0 : -1.0) * p.m_normalWorldOnB.z();
      rests |= up >= min_up && p.getDistance() <= kRestingM;
    }
    const bool higher = other->getWorldTransform().getOrigin().z() > self->getWorldTransform().getOrigin().z() + kHigherM;
    if (higher && (resting_only ? rests : touching)) out.push_back(other_id);
  }
  return out;
}

}  // namespace picker::sim
