// --set PATH=VALUE: changes one scalar field of a case (or of any message) through Protobuf
// reflection, so a study needs no copy of the case file.
//
// PATH is a dot-separated list of field names from the top of the case; a repeated field takes
// a selector in brackets:
//   solver.dt_s=2e-6                      a singular field
//   loads[0].p_W=2000                     the element at index 0 (0-based)
//   loads[ld1].p_W=2000                   the element whose name is ld1
//   loads[name=ld1].p_W=2000              the same, explicitly; any string field may select
//   inverters[inv1].smc.lambda_per_s=5000 nested messages are created when absent
//   probes[1]=bus:b2:v                    an element of a repeated scalar field
//   probes[+]=bus:b2:v                    appended to a repeated scalar field
//   inverters[*].outer_loop.droop.p_droop_pct=3  every element of the list (applyOverrides)
// VALUE is read as the field's type: numbers as C numbers (2e-6, 400, -0.5), int fields only
// whole numbers in range, bools as true/false/1/0, enums by name (any case) or number, strings
// verbatim (one pair of surrounding double quotes is removed).
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>

namespace mg::cases {

// One step of a path to a field: the field and, for a repeated field, the element index
// (-1 for a singular field, or for the repeated field as a whole).
struct FieldRef {
  const google::protobuf::FieldDescriptor* field = nullptr;
  int index = -1;
  bool operator==(const FieldRef&) const = default;
};
using FieldPath = std::vector<FieldRef>;

// Applies "PATH=VALUE" to `message`. Returns the path of the field set. Throws InputError
// "--set 'PATH=VALUE': ..." saying what is wrong and, for an unknown field, the valid fields at
// that level; for an unknown element, the names there are.
FieldPath applyOverride(google::protobuf::Message& message, std::string_view assignment);

// As applyOverride, and a selector [*] stands for every element of its list: the assignment is
// applied once per element, [*] replaced by its index (several [*] multiply). Returns the paths
// set, in order. A [*] on an empty list is an error ("[*] matches nothing: inverters has no
// elements"), as is any element's own problem (named by its index).
std::vector<FieldPath> applyOverrides(google::protobuf::Message& message,
                                      std::string_view assignment);

// The path text of a FieldPath ("loads[2].p_W").
std::string pathText(const FieldPath& path);

}  // namespace mg::cases
