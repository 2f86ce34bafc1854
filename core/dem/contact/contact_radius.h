// The effective radius R* a contact uses over its life.
//
// On an ellipsoid the curvature at the contact changes as the bodies turn,
// and a Hertz force 4/3 E* sqrt(R*) delta^(3/2) with a varying R* is not
// conservative: a tip-to-tip impact whose contact slides off the tip (R*
// growing) comes out with a few percent more energy than it went in with.
// So R* is taken at first touch and held for the life of the contact. The
// elastic normal force is then -dU/d(delta) of U = 8/15 E* sqrt(R*)
// delta^(5/2), and delta (the minimum translation distance) has gradient n
// with respect to a body's position and r_c x n with respect to its
// rotation (envelope theorem on f(n)), so force and torque derive from U:
// no contact gains energy. (Letting R* only decrease is passive too, but a
// resting pile then ratchets softer with every small rocking and sinks,
// tests/physics/rest_test.cc.) Spheres and clumps have constant R* anyway.
#pragma once

namespace ustir::core {

// R_used: the contact's kept R* (m), 0 before its first touch.
inline double contactRadius(double& R_used, double R_now) {
  if (!(R_used > 0.0)) R_used = R_now;
  return R_used;
}

}  // namespace ustir::core
