// The one mapping between the case schema's Inverter message and inverters/inverter.h
// InverterParams (STYLE.md: "one function maps each from the Protobuf case"). Angles are degrees
// in the case and radians in the model; everything else maps field for field.
#pragma once

#include "cases/case.pb.h"
#include "inverters/inverter.h"

namespace mg::cases {

// Every optional field must be present (fillDefaults fills them).
inv::InverterParams toInverterParams(const Inverter& m);
// Every field set, from p (defaults are InverterParams{}).
Inverter fromInverterParams(const inv::InverterParams& p);

}  // namespace mg::cases
