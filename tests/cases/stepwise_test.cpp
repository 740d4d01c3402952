// The run in parts (Simulation::start, advance, apply, finish; cases/build.h): the same bits as
// one run, an event applied between steps as the case's own event at that step, and the errors.
#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "core/error.h"

namespace mg::cases {
namespace {

// The paper's scenario (cases/default.pbtxt) to 0.32 s: the reference steps at 0.2 s and 0.3 s.
LoadedCase paperCase(bool with_reference_events) {
  LoadedCase c = loadDefaultCase({"solver.t_end_s=0.32"});
  if (!with_reference_events) {
    auto* events = c.spec.mutable_events();
    for (int i = events->size() - 1; i >= 0; --i)
      if (events->Get(i).has_reference()) events->DeleteSubrange(i, 1);
  }
  return c;
}

RunOptions inMemory() {
  RunOptions o;
  o.quiet = true;
  o.keep_in_memory = true;
  return o;
}

// summary.json without its wall-time fields.
Json withoutWallTime(Json s) {
  s.erase("wall_s");
  s.erase("realtime_factor");
  return s;
}

void expectSameRecords(const Recorder& a, const Recorder& b) {
  ASSERT_EQ(a.names(), b.names());
  ASSERT_EQ(a.times().size(), b.times().size());
  ASSERT_GT(a.times().size(), 1000u);
  EXPECT_EQ(a.times(), b.times());
  for (std::size_t k = 0; k < a.channelCount(); ++k)
    EXPECT_EQ(a.samples(k), b.samples(k)) << a.names()[k];  // bit for bit
}

Event reference(double v_rms_V) {
  Event e;
  e.mutable_reference()->set_inverter("inv1");
  e.mutable_reference()->set_v_rms_v(v_rms_V);
  return e;
}

TEST(Stepwise, AdvancingInPiecesIsOneRunBitForBit) {
  const LoadedCase c = paperCase(true);
  Simulation whole(c);
  const RunResult a = whole.run(inMemory());
  Simulation parts(c);
  parts.start(inMemory());
  // Pieces that end on and off the recorder's and the windows' steps, and one past the end.
  for (std::int64_t to : {1, 7, 10, 1023, 99999, 100000, 200000, 200001, 250013, 400000})
    parts.advance(to);
  EXPECT_FALSE(parts.stepping());
  EXPECT_EQ(parts.step(), parts.lastStep());
  const RunResult b = parts.finish();
  EXPECT_EQ(b.exit_code, 0);
  EXPECT_EQ(withoutWallTime(a.summary), withoutWallTime(b.summary));
  expectSameRecords(*whole.recorder(), *parts.recorder());
}

TEST(Stepwise, ReferenceAppliedBetweenStepsIsTheCaseEvent) {
  Simulation events(paperCase(true));
  const RunResult a = events.run(inMemory());
  Simulation applied(paperCase(false));
  applied.start(inMemory());
  const std::int64_t at_02 = 200000, at_03 = 300000;  // 0.2 s and 0.3 s at dt 1 us
  EXPECT_TRUE(applied.advance(at_02));
  applied.apply(reference(55));
  EXPECT_TRUE(applied.advance(at_03));
  Event back = reference(110);
  back.set_t_s(0.3);  // its own time is allowed
  applied.apply(back);
  EXPECT_FALSE(applied.advance(applied.lastStep()));
  const RunResult b = applied.finish();
  ASSERT_EQ(b.exit_code, 0) << b.error;
  expectSameRecords(*events.recorder(), *applied.recorder());
  // The metrics are the same; the summary lists the applied events.
  Json sb = withoutWallTime(b.summary);
  ASSERT_TRUE(sb.contains("applied_events"));
  ASSERT_EQ(sb["applied_events"].size(), 2u);
  EXPECT_EQ(sb["applied_events"][0]["t_s"].get<double>(), 0.2);
  EXPECT_EQ(sb["applied_events"][1]["t_s"].get<double>(), 0.3);
  EXPECT_EQ(sb["applied_events"][0]["event"], "reference { inverter: \"inv1\" v_rms_V: 55 }");
  sb.erase("applied_events");
  EXPECT_EQ(withoutWallTime(a.summary), sb);
}

TEST(Stepwise, AnInvalidEventIsRefusedAndNothingActs) {
  Simulation sim(paperCase(false));
  sim.start(inMemory());
  sim.advance(1000);
  Event nobody = reference(55);
  nobody.mutable_reference()->set_inverter("inv9");
  try {
    sim.apply(nobody);
    FAIL() << "no error";
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 1u);
    EXPECT_EQ(e.problems()[0],
              "apply: event: reference: field inverter: no inverter 'inv9' (inverters: inv1)");
  }
  Event late = reference(55);
  late.set_t_s(0.25);
  EXPECT_THROW(sim.apply(late), InputError);
  EXPECT_THROW(sim.apply(Event()), InputError);  // no action
  Event load;
  load.set_load_off("load1");  // a load without a switch in this model
  EXPECT_THROW(sim.apply(load), InputError);
  // Nothing acted: the run goes on as the case without the events.
  sim.advance(sim.lastStep());
  const RunResult r = sim.finish();
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_FALSE(r.summary.contains("applied_events"));
  Simulation plain(paperCase(false));
  const RunResult p = plain.run(inMemory());
  EXPECT_EQ(withoutWallTime(p.summary), withoutWallTime(r.summary));
}

TEST(Stepwise, FinishedEarlyIsInterruptedAndKeepsItsWindows) {
  Simulation sim(paperCase(true));
  sim.start(inMemory());
  sim.advance(250000);  // 0.25 s: full_400V and step_down are complete
  EXPECT_TRUE(sim.stepping());
  const RunResult r = sim.finish();
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.summary["status"], "interrupted");
  EXPECT_EQ(r.error, "finished at t = 0.25 s, before solver.t_end_s = 0.32 s");
  EXPECT_EQ(sim.recorder()->times().size(), 25001u);   // every 10 steps, t = 0 included
  EXPECT_THROW(sim.apply(reference(55)), InputError);  // ended
}

TEST(Stepwise, ChannelsResolveProbesAndNameBadOnes) {
  Simulation sim(paperCase(true));
  const auto uo = sim.channels("inv:inv1:uo");
  ASSERT_EQ(uo.size(), 3u);
  EXPECT_EQ(uo[0].first, "inv1_uo_a_V");
  EXPECT_NE(uo[0].second, nullptr);
  EXPECT_EQ(sim.channels("bus:bus1:v:b").size(), 1u);
  EXPECT_THROW(sim.channels("bus:nosuch:v"), InputError);
}

}  // namespace
}  // namespace mg::cases
