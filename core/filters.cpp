#include "core/filters.h"

#include <cmath>
#include <string>

#include "core/error.h"
#include "core/format.h"

namespace mg {
namespace {

constexpr double kPi = 3.141592653589793;

// Every violated condition is reported, so a caller fixes its parameters once.
void require(ProblemList& problems, bool ok, const char* field, double value, const char* valid) {
  if (!ok) {
    problems.add(std::string(field) + " = " + shortest(value) + " is invalid: must be " + valid);
  }
}

void requireSampleTime(ProblemList& problems, const char* what, double ts_s) {
  require(problems, std::isfinite(ts_s) && ts_s > 0.0,
          (std::string(what) + " sample time Ts [s]").c_str(), ts_s, "finite and > 0");
}

// K of the bilinear substitution p = K (1 - z^-1)/(1 + z^-1), pre-warped at wp if asked.
double tustinGain(double ts_s, bool prewarp, double wp_rad_s) {
  return prewarp ? wp_rad_s / std::tan(0.5 * wp_rad_s * ts_s) : 2.0 / ts_s;
}

}  // namespace

LowPass1Coeffs makeCoeffs(const LowPass1Params& p, double ts_s) {
  ProblemList problems;
  requireSampleTime(problems, "LowPass1", ts_s);
  require(problems, std::isfinite(p.tau_s) && p.tau_s > 0.0, "LowPass1Params.tau_s [s]", p.tau_s,
          "finite and > 0");
  if (problems.empty() && p.prewarp) {
    require(problems, 1.0 / p.tau_s * ts_s < kPi, "LowPass1Params.tau_s [s]", p.tau_s,
            ("> Ts/pi = " + shortest(ts_s / kPi) + " s for pre-warping (cutoff below Nyquist)")
                .c_str());
  }
  problems.throwIfAny();
  const double k_tau = tustinGain(ts_s, p.prewarp, 1.0 / p.tau_s) * p.tau_s;
  LowPass1Coeffs c;
  c.b0 = 1.0 / (1.0 + k_tau);
  c.a1 = (1.0 - k_tau) / (1.0 + k_tau);
  return c;
}

BiquadCoeffs makeCoeffs(const BandPass2Params& p, double ts_s) {
  ProblemList problems;
  requireSampleTime(problems, "BandPass2", ts_s);
  require(problems, std::isfinite(p.w0_rad_s) && p.w0_rad_s > 0.0, "BandPass2Params.w0_rad_s",
          p.w0_rad_s, "finite and > 0");
  require(problems, std::isfinite(p.zeta) && p.zeta > 0.0, "BandPass2Params.zeta", p.zeta,
          "finite and > 0");
  if (problems.empty()) {
    require(problems, p.w0_rad_s * ts_s < kPi, "BandPass2Params.w0_rad_s", p.w0_rad_s,
            ("below Nyquist pi/Ts = " + shortest(kPi / ts_s) + " rad/s").c_str());
  }
  problems.throwIfAny();
  const double w0 = p.w0_rad_s;
  const double k = tustinGain(ts_s, p.prewarp, w0);
  const double bw_k = 2.0 * p.zeta * w0 * k;
  const double d = k * k + bw_k + w0 * w0;
  BiquadCoeffs c;
  c.b0 = bw_k / d;
  c.b1 = 0.0;
  c.b2 = -c.b0;
  c.a1 = 2.0 * (w0 * w0 - k * k) / d;
  c.a2 = (k * k - bw_k + w0 * w0) / d;
  return c;
}

PiCoeffs makeCoeffs(const PiParams& p, double ts_s) {
  ProblemList problems;
  requireSampleTime(problems, "Pi", ts_s);
  require(problems, std::isfinite(p.kp), "PiParams.kp", p.kp, "finite");
  require(problems, std::isfinite(p.ki), "PiParams.ki", p.ki, "finite");
  require(problems, !std::isnan(p.u_min) && p.u_min <= p.u_max, "PiParams.u_min", p.u_min,
          ("<= PiParams.u_max = " + shortest(p.u_max)).c_str());
  require(problems, !std::isnan(p.u_max), "PiParams.u_max", p.u_max, "a number");
  problems.throwIfAny();
  PiCoeffs c;
  c.kp = p.kp;
  c.ki_ts = p.ki * ts_s;
  c.u_min = p.u_min;
  c.u_max = p.u_max;
  return c;
}

}  // namespace mg
