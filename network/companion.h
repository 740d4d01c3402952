// The companion kernel: the trapezoidal and backward-Euler companion equations of the network's
// dynamic branches (Dommel), written once, here. The passive bank (passive_bank.h) steps its
// lines and loads through it; the inverter bank's filter lanes (inverters/inverter_bank.h) use the
// same equations (see "Who uses it" below). The element classes of element.h (RlBranch,
// Capacitor, ControlledSource) keep their own Eigen arithmetic on purpose: they are the
// builders' reference and the test oracle (tests/network/element_registry_test.cpp checks every
// stepped kind against them), and an oracle that called this kernel would test nothing.
//
// Where the equations come from. A branch from f to t with voltage u = v_f - v_t and current i
// (f to t). Integrating L di/dt = u - R i (plus a series emf E) and C du/dt = i over one interval
// [t0, t1] of length h with the trapezoidal rule, int_t0^t1 x dt ~ h (x0 + x1)/2, and with
// backward Euler, ~ h x1, gives (H. W. Dommel, "Digital computer solution of electromagnetic
// transients in single- and multiphase networks", IEEE Trans. PAS-88(4), 1969, eqs. 4-8; the
// same forms as element.h's header comment):
//     R-L   Y = (R + 2L/dt)^-1,  K_trap = Y (2L/dt - R),  K_be = Y 2L/dt
//           trapezoidal (h = dt):   i1 = Y u1 + J,  J = Y (u0 + E0 + E1) + K_trap i0
//           BE (h = dt/2):          i1 = Y u1 + J,  J = Y E1 + K_be i0
//           (BE at h = dt/2 has the trapezoidal rule's 2L/dt, so the critical damping adjustment
//           after a discontinuity never refactors the matrix)
//     R     L = 0: i1 = Y u1, no history (averaging it would leave an undamped (-1)^n mode)
//     C     Gc = 2C/dt
//           trapezoidal:  i1 = Gc u1 + J,  J = -Gc u0 - i0
//           BE (dt/2):    i1 = Gc u1 + J,  J = -Gc u0
//     R-C   (C with a series R, the capacitor voltage u_c as the state; the inverter's C_f with
//           its damping R_cf) a = dt/(2C), G = 1/(R + a):
//           trapezoidal:  i1 = G (u1 - q),  q = u_c0 + a i0,   u_c1 = u_c0 + a (i0 + i1)
//           BE (dt/2):    i1 = G (u1 - q),  q = u_c0,          u_c1 = u_c0 + a i1
// Coupled three-phase items are the same with 3x3 matrices (row-major double[9], the products
// written out left to right). In the update, Y u1 is computed once and serves both the current
// and the next interval's trapezoidal history, J' = Y u1 + K_trap i1: so after an update the
// history of a following trapezoidal interval is ready, and only a backward-Euler half step
// recomputes it from the state (the *BeHistory functions).
//
// The operation order of every function is the one the goldens pin (tests/goldens): do not
// reassociate, fuse or "simplify" (x + 0 is kept where it stood: it is not a no-op for -0). The
// two forms of C (branch voltage, as Capacitor, and capacitor voltage with a series R, as the
// inverter filter) are equal in exact arithmetic for R = 0 but round differently, as do the two
// ways the callers compute 2L/dt ((2/dt) L in the network, 2 L/dt in inv::filterCompanion):
// merging either would move the inverter goldens by an ulp, so both are kept, named, here.
//
// Who uses it: network/passive_bank.cpp (every item kind: scalar R, R-L, C, coupled 3x3 R-L and
// C), for the constants, the update and the backward-Euler history. The per-lane functions are
// templates on the value type T (double, or a vector type with element-wise + - *, such as GCC's
// vector extensions) so that the inverter bank's lane loops can call them unchanged.
#pragma once

#include <cstddef>

#include "network/sparse.h"

namespace mg::net::companion {

// ---- constants at the step dt -----------------------------------------------------------------

struct RlConstants {
  double y = 0.0, k_trap = 0.0, k_be = 0.0;
};
// From R and the inductive companion resistance 2L/dt (computed by the caller: see above).
inline RlConstants rlConstants(double r_ohm, double two_l_over_dt_ohm) {
  const double y = 1.0 / (r_ohm + two_l_over_dt_ohm);
  return {y, y * (two_l_over_dt_ohm - r_ohm), y * two_l_over_dt_ohm};
}
// The network's 2L/dt, (2/dt) L (the arithmetic of RlBranch, whose matrices scale L by 2/dt).
inline double inductiveResistance(double l_H, double dt_s) { return (2.0 / dt_s) * l_H; }
inline RlConstants rlConstants(double r_ohm, double l_H, double dt_s) {
  return rlConstants(r_ohm, inductiveResistance(l_H, dt_s));
}
inline double capacitorConductance(double c_F, double dt_s) { return (2.0 / dt_s) * c_F; }
// R-C (capacitor-voltage form): a = dt/(2C), G = 1/(R + a).
struct RcConstants {
  double a = 0.0, g = 0.0;
};
inline RcConstants rcConstants(double r_ohm, double c_F, double dt_s) {
  const double a = dt_s / (2.0 * c_F);
  return {a, 1.0 / (r_ohm + a)};
}

// ---- per item (one lane, one phase) ------------------------------------------------------------

// The current at t1 from Y u1 (or Gc u1) and the interval's history J.
template <class T>
inline T current(T yu1, T j) {
  return yu1 + j;
}
// R-L: the trapezoidal history from the voltage term Y (u0 + E0 + E1) and the product K_trap i0
// (a scalar product, or a row of the 3x3 one).
template <class T>
inline T rlTrapHistory(T y_drive, T k_i0) {
  return y_drive + k_i0;
}
// R-L without emf: the backward-Euler history K_be i0.
template <class T>
inline T rlBeHistory(T k_be, T i0) {
  return k_be * i0;
}
// R-L with a series emf E1 at the interval's end: Y E1 + K_be i0.
template <class T>
inline T rlBeHistory(T y, T e1, T k_be, T i0) {
  return y * e1 + k_be * i0;
}
// C: the trapezoidal history from Gc u0 and i0, and the backward-Euler one.
template <class T>
inline T cTrapHistory(T gc_u0, T i0) {
  return -gc_u0 - i0;
}
template <class T>
inline T cBeHistory(T gc_u0) {
  return -gc_u0;
}
// R-C (capacitor-voltage form): q of the interval, the current, the capacitor voltage at t1.
// (BE: u_c0 + 0, the zero added as the inverter bank always has: it turns a -0 into +0.)
template <bool kTrap, class T>
inline T rcHistory(T u_c0, T a, T i0) {
  if constexpr (kTrap) {
    return u_c0 + a * i0;
  } else {
    return u_c0 + T{};
  }
}
template <class T>
inline T rcCurrent(T g, T u1, T q) {
  return g * (u1 - q);
}
template <bool kTrap, class T>
inline T rcVoltage(T u_c0, T a, T i0, T i1) {
  if constexpr (kTrap) {
    return u_c0 + a * (i0 + i1);
  } else {
    return u_c0 + a * i1;
  }
}

// Row r of a row-major 3x3 A times x, left to right.
inline double row3(const double* a, int r, double x0, double x1, double x2) {
  return a[3 * r] * x0 + a[3 * r + 1] * x1 + a[3 * r + 2] * x2;
}

// ---- structure of arrays over items ------------------------------------------------------------
// Each kind's arrays (one entry per item) as plain pointers; the owner keeps the storage. The
// loops run over items [b, e) (a thread's static slice), each item written only by its own index,
// so the result does not depend on the slicing.

inline double across(const double* v, NodeId f, NodeId t) {
  return (f < 0 ? 0.0 : v[f]) - (t < 0 ? 0.0 : v[t]);
}

struct ResistorItems {
  const NodeId *f, *t;
  const double* g;
  double *v, *i;
};
struct RlItems {
  const NodeId *f, *t;
  const double *y, *k_trap, *k_be;
  double *v, *i, *j;  // branch voltage, current at the last solve; history of the next interval
};
struct CItems {
  const NodeId *f, *t;
  const double* gc;
  double *v, *i, *j;
};

// Updates at t1 from the solution v: the branch voltage and current, and the history of a
// following trapezoidal interval.
inline void updateResistors(const ResistorItems& a, std::size_t b, std::size_t e, const double* v) {
  for (std::size_t n = b; n < e; ++n) {
    a.v[n] = across(v, a.f[n], a.t[n]);
    a.i[n] = a.g[n] * a.v[n];
  }
}
inline void updateRl(const RlItems& a, std::size_t b, std::size_t e, const double* v) {
  for (std::size_t n = b; n < e; ++n) {
    const double u = across(v, a.f[n], a.t[n]);
    const double yu = a.y[n] * u;
    const double i = current(yu, a.j[n]);
    a.v[n] = u;
    a.i[n] = i;
    a.j[n] = rlTrapHistory(yu, a.k_trap[n] * i);
  }
}
inline void updateC(const CItems& a, std::size_t b, std::size_t e, const double* v) {
  for (std::size_t n = b; n < e; ++n) {
    const double u = across(v, a.f[n], a.t[n]);
    const double gu = a.gc[n] * u;
    const double i = current(gu, a.j[n]);
    a.v[n] = u;
    a.i[n] = i;
    a.j[n] = cTrapHistory(gu, i);
  }
}

// One coupled three-phase item, its 3x3 matrices row-major double[9]: an R-L (Y, K_trap; no
// history when algebraic) or a capacitance (Gc; `shunt`: its t nodes are all ground, so u = v_f).
// u, i, j: its branch voltages, currents and history, double[3] each.
inline void updateRl3(const NodeId* f, const NodeId* t, const double* y, const double* k_trap,
                      bool algebraic, const double* v, double* u, double* i, double* j) {
  const double u0 = across(v, f[0], t[0]), u1 = across(v, f[1], t[1]), u2 = across(v, f[2], t[2]);
  const double yu0 = row3(y, 0, u0, u1, u2);
  const double yu1 = row3(y, 1, u0, u1, u2);
  const double yu2 = row3(y, 2, u0, u1, u2);
  const double i0 = current(yu0, j[0]), i1 = current(yu1, j[1]), i2 = current(yu2, j[2]);
  u[0] = u0;
  u[1] = u1;
  u[2] = u2;
  i[0] = i0;
  i[1] = i1;
  i[2] = i2;
  if (!algebraic) {
    j[0] = rlTrapHistory(yu0, row3(k_trap, 0, i0, i1, i2));
    j[1] = rlTrapHistory(yu1, row3(k_trap, 1, i0, i1, i2));
    j[2] = rlTrapHistory(yu2, row3(k_trap, 2, i0, i1, i2));
  }
}
inline void updateC3(const NodeId* f, const NodeId* t, bool shunt, const double* gc,
                     const double* v, double* u, double* i, double* j) {
  double u0, u1, u2;
  if (shunt) {
    u0 = f[0] < 0 ? 0.0 : v[f[0]];
    u1 = f[1] < 0 ? 0.0 : v[f[1]];
    u2 = f[2] < 0 ? 0.0 : v[f[2]];
  } else {
    u0 = across(v, f[0], t[0]);
    u1 = across(v, f[1], t[1]);
    u2 = across(v, f[2], t[2]);
  }
  const double gu0 = row3(gc, 0, u0, u1, u2);
  const double gu1 = row3(gc, 1, u0, u1, u2);
  const double gu2 = row3(gc, 2, u0, u1, u2);
  const double i0 = current(gu0, j[0]), i1 = current(gu1, j[1]), i2 = current(gu2, j[2]);
  u[0] = u0;
  u[1] = u1;
  u[2] = u2;
  i[0] = i0;
  i[1] = i1;
  i[2] = i2;
  j[0] = cTrapHistory(gu0, i0);
  j[1] = cTrapHistory(gu1, i1);
  j[2] = cTrapHistory(gu2, i2);
}

// The backward-Euler history of a damping half step, from the state alone.
inline void beHistoryRl(const RlItems& a, std::size_t b, std::size_t e) {
  for (std::size_t n = b; n < e; ++n) a.j[n] = rlBeHistory(a.k_be[n], a.i[n]);
}
inline void beHistoryC(const CItems& a, std::size_t b, std::size_t e) {
  for (std::size_t n = b; n < e; ++n) a.j[n] = cBeHistory(a.gc[n] * a.v[n]);
}
inline void beHistoryRl3(const double* k_be, bool algebraic, const double* i, double* j) {
  if (algebraic) return;
  for (int r = 0; r < 3; ++r) j[r] = row3(k_be, r, i[0], i[1], i[2]);
}
inline void beHistoryC3(const double* gc, const double* u, double* j) {
  for (int r = 0; r < 3; ++r) j[r] = cBeHistory(row3(gc, r, u[0], u[1], u[2]));
}

// The trapezoidal history from a state set apart from a step (steady-state initialisation,
// PassiveBank::setSteadyState): J = Y u + K_trap i (R-L), J = -Gc u - i (C).
inline double rlTrapHistoryOf(double y, double k_trap, double u, double i) {
  return rlTrapHistory(y * u, k_trap * i);
}
inline double cTrapHistoryOf(double gc, double u, double i) { return cTrapHistory(gc * u, i); }

}  // namespace mg::net::companion
