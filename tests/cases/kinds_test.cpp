// The registries of element, probe and event kinds (cases/kinds.h) cover the schema, and every
// probe kind resolves to channels in a built model.
#include "cases/kinds.h"

#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include "cases/build.h"
#include "core/error.h"

namespace mg::cases {
namespace {

namespace pb = google::protobuf;

// Every field of Event's `action` oneof has exactly one event kind, so validation and the
// schedule cannot miss an action added to case.proto.
TEST(Kinds, EventKindsCoverTheActionOneofOnce) {
  const pb::OneofDescriptor* action = Event::descriptor()->FindOneofByName("action");
  ASSERT_NE(action, nullptr);
  std::set<int> oneof, table;
  for (int i = 0; i < action->field_count(); ++i) oneof.insert(action->field(i)->number());
  for (const EventKind& k : eventKinds()) {
    EXPECT_TRUE(table.insert(k.action).second) << "action " << k.action << " twice";
    EXPECT_NE(k.validate, nullptr);
    EXPECT_NE(k.schedule, nullptr);
  }
  EXPECT_EQ(table, oneof);
}

// Every list of named elements in the case is an element kind, except the line types (data of
// the line kind) and the windows (cases/kinds/window.cpp): a list added to case.proto without a
// descriptor fails here.
TEST(Kinds, ElementKindsCoverTheCaseListsOfNamedElements) {
  std::set<std::string> named, kinds;
  const pb::Descriptor* c = Case::descriptor();
  for (int i = 0; i < c->field_count(); ++i) {
    const pb::FieldDescriptor* f = c->field(i);
    if (f->is_repeated() && f->message_type() && f->message_type()->FindFieldByName("name"))
      named.insert(f->name());
  }
  named.erase("line_types");
  named.erase("windows");
  for (const ElementKind* k : elementKinds()) {
    EXPECT_NE(k->noun, nullptr);
    if (k->list) kinds.insert(k->list);
  }
  EXPECT_EQ(kinds, named);
}

TEST(Kinds, ProbeKindsHaveUniqueNamesAndExistingLists) {
  std::set<std::string> names;
  for (const ProbeKind* k : probeKinds()) {
    EXPECT_TRUE(names.insert(k->name).second) << k->name;
    const pb::FieldDescriptor* f = Case::descriptor()->FindFieldByName(k->list);
    ASSERT_NE(f, nullptr) << k->list;
    EXPECT_TRUE(f->is_repeated());
  }
}

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A shipped case with every element kind but a fault and a transformer, plus a fault and a
// transformer to a bus of its own, probed by every kind.
LoadedCase everyKind(const std::vector<std::string>& probes) {
  std::string text =
      readFile(std::string(MG_SOURCE_DIR) + "/cases/microgrid/grid_presync_islanding.pbtxt");
  text += "faults { name: \"f1\" bus: \"b1\" kind: SLG phases: \"a\" r_fault_ohm: 1 }\n";
  text += "buses { name: \"lv\" v_ll_rms_V: 400 }\n";
  text +=
      "transformers { name: \"t1\" from: \"b1\" to: \"lv\" s_rated_VA: 1e4 uk_pct: 4 i0_pct: 1 }\n";
  for (const auto& p : probes) text += "probes: \"" + p + "\"\n";
  return loadCaseText(text, "every_kind.pbtxt", {}, "every_kind");  // built, never run
}

TEST(Kinds, EveryProbeKindResolvesToItsChannels) {
  // bus 3 phases, line 3, source 3, transformer 3, load 3, fault (SLG: one pole) 1, inv u_o
  // phase b 1, outer f 1; the breaker's 3 are already among the case's own probes (a column is
  // recorded once).
  const std::vector<std::string> probes = {"bus:b1:v",      "line:line1:i",  "source:utility:i",
                                           "breaker:pcc:i", "xfmr:t1:i1",    "load:load:i",
                                           "fault:f1:i",    "inv:inv1:uo:b", "outer:inv2:f"};
  ASSERT_EQ(probes.size(), probeKinds().size());
  for (std::size_t k = 0; k < probes.size(); ++k)
    EXPECT_EQ(probes[k].substr(0, probes[k].find(':')), probeKinds()[k]->name);
  Simulation base(everyKind({}));
  Simulation sim(everyKind(probes));
  EXPECT_EQ(sim.summary().channels - base.summary().channels, 3 + 3 + 3 + 3 + 3 + 1 + 1 + 1);
}

// Every probe kind refuses a quantity it does not have, on an element that exists: the message is
// the kind's own (not "no <element>"), so a new kind must bring its element into everyKind().
TEST(Kinds, EachProbeKindChecksItsQuantity) {
  const LoadedCase c = everyKind({});
  for (const ProbeKind* k : probeKinds()) {
    const std::vector<std::string> names = elementNames(c.spec, k->list);
    ASSERT_FALSE(names.empty()) << "everyKind() has no element in " << k->list;
    const std::string probe = std::string(k->name) + ":" + names.front() + ":nonsense";
    try {
      everyKind({probe});
      ADD_FAILURE() << probe << " was accepted";
    } catch (const InputError& e) {
      ASSERT_EQ(e.problems().size(), 1u) << probe;
      const std::string& m = e.problems()[0];
      const std::string head = "probes[5]: '" + probe + "': ";
      ASSERT_NE(m.find(head), std::string::npos) << m;
      const std::string why = m.substr(m.find(head) + head.size());
      EXPECT_EQ(why.rfind("no " + std::string(k->noun) + " '", 0), std::string::npos) << why;
      // "a bus has quantity 'v' only", "no inverter signal 'nonsense' (signals: ...)".
      EXPECT_TRUE(why.find("has quantity") != std::string::npos ||
                  why.find("signal 'nonsense'") != std::string::npos)
          << why;
    }
  }
}

TEST(Kinds, UnknownProbeKindListsEveryKind) {
  try {
    everyKind({"motor:m1:i"});
    FAIL();
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 1u);
    std::string kinds;
    for (const ProbeKind* k : probeKinds())
      kinds += (kinds.empty() ? "" : ", ") + std::string(k->name);
    EXPECT_EQ(e.problems()[0].substr(e.problems()[0].find("probes[")),
              "probes[5]: 'motor:m1:i': unknown kind 'motor' (kinds: " + kinds + ")");
  }
}

TEST(Kinds, FindElementNamesTheKindOfEveryElement) {
  const LoadedCase c = everyKind({});
  for (const auto& [name, noun] :
       std::vector<std::pair<std::string, std::string>>{{"b1", "bus"},
                                                        {"line1", "line"},
                                                        {"load", "load"},
                                                        {"utility", "source"},
                                                        {"pcc", "breaker"},
                                                        {"f1", "fault"},
                                                        {"t1", "transformer"},
                                                        {"inv2", "inverter"}}) {
    const auto [kind, index] = findElement(c.spec, name);
    ASSERT_NE(kind, nullptr) << name;
    EXPECT_EQ(kind->noun, noun);
    EXPECT_EQ(elementNames(c.spec, kind->list)[static_cast<std::size_t>(index)], name);
  }
  EXPECT_EQ(findElement(c.spec, "nothing").first, nullptr);
}

}  // namespace
}  // namespace mg::cases
