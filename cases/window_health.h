// The health metrics of a window (cases/health.h gives the verdict from them), as pure functions
// tested against signals with known answers.
//
// A window's slow signals are judged on their cycle means: the mean of each whole nominal line
// cycle from the window's start (a partial last cycle is left out). A cycle mean removes the
// switching ripple and the double-frequency ripple of an unbalanced load, and keeps every slow
// mode exactly: the mean over [k T, (k + 1) T] of exp(s t) is exp(s k T) (exp(s T) - 1) / (s T),
// the same mode with another complex amplitude.
//   settled: over the K cycle means y_k (K >= kMinCycles, else undefined), a straight line fitted
//     by least squares; the trend test fails when the line moves by more than the tolerance over
//     the window (|slope| (K - 1) T), the oscillation test when the residuals around it span more
//     than the tolerance (max - min).
//   dampedMode: the slow mode of the cycle means, from the linear prediction
//     y_k = a1 y_{k-1} + a2 y_{k-2} + c fitted by least squares (exact for one damped sinusoid
//     on a constant): the poles z of z^2 - a1 z - a2, s = ln(z) / T, f = Im(s) / 2 pi and the
//     damping ratio zeta = -Re(s) / |s|. No mode (found false) when the poles are real, or when
//     the K means span less than one period of it (K T f < 1): a ramp or a bend over a part of a
//     period fits a "mode" whose frequency and damping the window cannot tell apart from a
//     trend; and none from fewer than kMinModeCycles means: the fit's K - 2 equations then
//     number less than twice its 3 unknowns, and 5 means (a 0.1 s fault window) are fitted
//     exactly by some "mode" whatever they hold (a 20 Hz growing one from a bend in a fault's P).
#pragma once

#include <array>
#include <cstddef>
#include <span>
#include <vector>

#include "cases/metrics.h"

namespace mg::cases::metrics {

inline constexpr std::size_t kMinCycles = 5;
inline constexpr std::size_t kMinModeCycles = 8;  // dampedMode: K - 2 >= 2 x 3 unknowns

// Means of consecutive blocks of `block` samples (the last partial block left out).
std::vector<double> blockMeans(std::span<const double> x, std::size_t block);
// Cycle means of the magnitude |u| = sqrt(2/3 (u_a^2 + u_b^2 + u_c^2)) (the phase peak of a
// balanced set).
std::vector<double> magnitudeBlockMeans(const std::array<std::span<const double>, 3>& u,
                                        std::size_t block);

struct SettleTest {
  bool defined = false;       // K >= kMinCycles
  double change = kNaN;       // |slope| (K - 1) T, in the signal's unit
  double oscillation = kNaN;  // max - min of the residuals around the line
  bool trend_ok = true, oscillation_ok = true;
};
SettleTest settleTest(std::span<const double> cycle_means, double tolerance);

struct DampedMode {
  bool found = false;
  double f_Hz = kNaN, zeta = kNaN;
};
// `cycle_s`: the spacing T of the cycle means. Needs kMinModeCycles means.
DampedMode dampedMode(std::span<const double> cycle_means, double cycle_s);
// Phase [deg] of the component at f_Hz of the cycle means about their mean:
// arg sum_k (y_k - mean) exp(-j 2 pi f k T), so y_k = c + A cos(2 pi f k T + phi) gives phi
// exactly over a whole number of periods. Units of one window compared by it swing together
// (near 0) or against each other (near 180).
double modePhaseDeg(std::span<const double> cycle_means, double cycle_s, double f_Hz);

}  // namespace mg::cases::metrics
