// Every element of every shipped case is of a class the element registry covers
// (tests/network/element_registry.h), so a new kind that the builder (cases/build.cpp, the kinds
// in cases/kinds/) adds to the solver without a registry entry fails here; and the one class
// without a companion, the outer loops, really stamps nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <set>
#include <typeinfo>

#include "cases/case_loader.h"
#include "cases/model.h"
#include "inverters/inverter_bank.h"
#include "network/network.h"
#include "network/passive_bank.h"
#include "network/zip_load.h"
#include "sync/outer_loops.h"
#include "tests/network/element_registry.h"

namespace mg::cases {
namespace {

namespace fs = std::filesystem;

std::string className(const net::Element& e) {
  if (typeid(e) == typeid(net::PassiveBank)) return "PassiveBank";
  if (typeid(e) == typeid(net::ThreePhaseSource)) return "ThreePhaseSource";
  if (typeid(e) == typeid(net::Switch)) return "Switch";
  if (typeid(e) == typeid(net::Transformer)) return "Transformer";
  if (typeid(e) == typeid(inv::InverterBank)) return "InverterBank";
  if (typeid(e) == typeid(sync::OuterLoops)) return "OuterLoops";
  if (typeid(e) == typeid(net::ZipLoad)) return "ZipLoad";
  return typeid(e).name();
}

std::vector<std::string> shippedCases() {
  std::vector<std::string> out;
  for (const char* dir : {"cases", "cases/microgrid", "cases/paper"}) {
    for (const auto& f : fs::directory_iterator(fs::path(MG_SOURCE_DIR) / dir)) {
      const std::string name = f.path().filename().string();
      if (f.path().extension() == ".pbtxt" && name.find("sweep") == std::string::npos)
        out.push_back(f.path().string());
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

TEST(ElementRegistryCoverage, EveryElementOfEveryShippedCaseIsRegistered) {
  const auto& registered = test::registeredClasses();
  const std::vector<std::string> cases = shippedCases();
  ASSERT_GE(cases.size(), 10u);
  std::set<std::string> seen;
  for (const std::string& path : cases) {
    SCOPED_TRACE(path);
    Model m;
    m.build(loadCaseFile(path, {}));
    for (const auto& e : m.net->elements()) {
      const std::string c = className(*e);
      seen.insert(c);
      const auto& none = test::noCompanionClasses();
      if (std::find(none.begin(), none.end(), c) != none.end()) {
        // No companion: no conductance and no history current.
        net::SparseMatrix g;
        e->stampMatrix(g.beginRecord());
        g.build(m.net->nodeCount());
        EXPECT_EQ(g.nonZeros(), 0) << e->name();
        continue;
      }
      EXPECT_NE(std::find(registered.begin(), registered.end(), c), registered.end())
          << "element '" << e->name() << "' of class " << c << " has no registry entry";
    }
  }
  // The shipped cases exercise every registered class (else the registry lists a dead one).
  for (const std::string& c : registered) {
    const auto& pending = test::notYetInCases();
    if (std::find(pending.begin(), pending.end(), c) != pending.end()) continue;
    EXPECT_TRUE(seen.count(c)) << c;
  }
}

}  // namespace
}  // namespace mg::cases
