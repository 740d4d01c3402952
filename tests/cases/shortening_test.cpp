// Shortening (case_loader.h): which events and windows an override of solver.t_end_s drops or
// clips, decided on steps (t / dt rounded) as the run counts them.
#include <gtest/gtest.h>

#include "cases/case_loader.h"
#include "core/error.h"

namespace mg::cases {
namespace {

// 50 Hz, dt 1e-4 s (a cycle is 200 steps), t_end 0.5 s.
constexpr const char* kCase =
    R"pb(solver { dt_s: 1e-4 t_end_s: 0.5 }
         buses { name: "b1" v_ll_rms_V: 400 }
         sources { name: "g" bus: "b1" l_H: 1e-4 }
         loads { name: "ld" bus: "b1" p_W: 1000 }
         events { t_s: 0.1 load_off: "ld" label: "off" }
         events { t_s: 0.2 load_on: "ld" }
         events { t_s: 0.3 load_off: "ld" }
         windows { name: "a" t0_s: 0.05 t1_s: 0.1 }
         windows { name: "one_cycle" t0_s: 0.18 t1_s: 0.3 }
         windows { name: "short" t0_s: 0.181 t1_s: 0.3 }
         windows { name: "at_end" t0_s: 0.2 t1_s: 0.3 }
)pb";

std::vector<std::string> names(const std::vector<Shortening::Item>& items) {
  std::vector<std::string> out;
  for (const auto& i : items) out.push_back(i.window.empty() ? i.name : i.window);
  return out;
}

TEST(Shortening, DropsAtOrAfterTheEndAndClipsWhatStraddlesIt) {
  const LoadedCase c = loadCaseText(kCase, "case.pbtxt", {"solver.t_end_s=0.2"}, "case");
  const Shortening& s = c.shortening;
  EXPECT_EQ(s.t_end_s, 0.2);
  // The event at exactly t_end (step 2000 of 2000) acts on no step of the run: dropped.
  EXPECT_EQ(names(s.dropped_events),
            (std::vector<std::string>{"events[1] (load_on 'ld')", "events[2] (load_off 'ld')"}));
  // "one_cycle" keeps 200 steps, one whole cycle; "short" 190, less; "at_end" starts at the end.
  EXPECT_EQ(names(s.clipped_windows), (std::vector<std::string>{"one_cycle"}));
  EXPECT_EQ(names(s.dropped_windows), (std::vector<std::string>{"short", "at_end"}));
  EXPECT_EQ(s.dropped_windows[0].why, "clipped to 0.019 s, less than one nominal cycle (0.02 s)");
  ASSERT_EQ(c.spec.events_size(), 1);
  EXPECT_EQ(c.spec.events(0).label(), "off");
  ASSERT_EQ(c.spec.windows_size(), 2);
  EXPECT_EQ(c.spec.windows(0).name(), "a");
  EXPECT_EQ(c.spec.windows(0).t1_s(), 0.1);  // ends before t_end: untouched
  EXPECT_EQ(c.spec.windows(1).name(), "one_cycle");
  EXPECT_EQ(c.spec.windows(1).t1_s(), 0.2);
  EXPECT_EQ(s.clipped_windows[0].t1_s, 0.3);  // as the case wrote it
}

TEST(Shortening, NothingPastTheEndLeavesTheCaseAsItIs) {
  const LoadedCase c = loadCaseText(kCase, "case.pbtxt", {"solver.t_end_s=0.4"}, "case");
  EXPECT_TRUE(c.shortening.empty());
  EXPECT_EQ(c.shortening.note(), "");
  EXPECT_EQ(c.spec.events_size(), 3);
  EXPECT_EQ(c.spec.windows_size(), 4);
}

TEST(Shortening, OnlyAnOverrideShortens) {
  try {
    loadCaseText(kCase, "case.pbtxt", {"solver.dt_s=2e-4", "loads[ld].p_W=2000"}, "case");
  } catch (const InputError& e) {
    FAIL() << e.what();
  }
  // The case file's own end before its events and windows is refused, each named.
  std::string text = kCase;
  text.replace(text.find("t_end_s: 0.5"), 12, "t_end_s: 0.2");
  try {
    loadCaseText(text, "case.pbtxt", {}, "case");
    FAIL() << "accepted";
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 4u) << e.what();
    EXPECT_EQ(e.problems()[0],
              "case.pbtxt:7:19: events[2]: field t_s must be in [0, t_end_s = "
              "0.2] (got 0.3)");
  }
}

}  // namespace
}  // namespace mg::cases
