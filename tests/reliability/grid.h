// The small feeder the reliability tests run: a source, a line and a load, three probes (about
// 100 bytes a waveforms.csv row); kShort runs in milliseconds, kLong for about 25 s.
#pragma once

#include <string>

namespace mg::app::testing {

inline const std::string kGrid = R"(
buses { name: "b1" v_ll_rms_V: 400 }
buses { name: "b2" v_ll_rms_V: 400 }
sources { name: "g" bus: "b1" l_H: 1e-4 }
lines { name: "l1" from: "b1" to: "b2" length_km: 1 r1_ohm_per_km: 0.2 x1_ohm_per_km: 0.1 }
loads { name: "ld" bus: "b2" p_W: 1000 }
probes: "bus:b2:v"
probes: "bus:b1:v"
probes: "line:l1:i"
)";
inline const std::string kShort =
    R"(metadata { name: "short" } solver { dt_s: 1e-5 t_end_s: 0.01 })" + kGrid;
inline const std::string kLong =
    R"(metadata { name: "long" } solver { dt_s: 1e-5 t_end_s: 100 })" + kGrid;

}  // namespace mg::app::testing
