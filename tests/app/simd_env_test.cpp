// MICROGRID_SIMD (inverters/inverter_bank.h, LaneIsa) through the binary: a bad value is exit 2
// naming the variable; SSE2 and AVX2 lane kernels write the same waveforms, byte for byte.
#include <cstdlib>
#include <string>

#include <gtest/gtest.h>

#include "tests/app/cli.h"

namespace mg::app::testing {
namespace {

const std::string kCase = std::string(MG_SOURCE_DIR) + "/cases/paper/case3_load_step.pbtxt";

// `microgrid args` with MICROGRID_SIMD=value (unset again after).
Result withSimd(const char* value, const std::vector<std::string>& args, const std::string& cwd) {
  setenv("MICROGRID_SIMD", value, 1);
  Result r = microgrid(args, cwd);
  unsetenv("MICROGRID_SIMD");
  return r;
}

TEST(SimdEnv, BadValueExitsTwoNamingIt) {
  TempDir dir;
  const Result r = withSimd("avx3", {"run", kCase, "--out", "o", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("MICROGRID_SIMD='avx3': expected sse2, avx2 or auto"), std::string::npos)
      << r.err;
}

// A generated feeder of 30 inverters, 10 a bus (runs long enough for the vector lane loops).
TEST(SimdEnv, Sse2AndAvx2WriteTheSameWaveformsAndSummary) {
  if (!__builtin_cpu_supports("avx2")) GTEST_SKIP() << "this CPU has no AVX2";
  TempDir dir;
  const Result g = microgrid({"generate", "radial", "--inverters", "30", "--seed", "5", "--per-bus",
                              "10", "--t-end", "0.02"},
                             dir.path());
  ASSERT_EQ(g.code, 0) << g.err;
  spit(dir.path() + "/r30.pbtxt", g.out);
  const Result sse2 =
      withSimd("sse2", {"run", "r30.pbtxt", "--out", "sse2", "--quiet"}, dir.path());
  ASSERT_EQ(sse2.code, 0) << sse2.err;
  const Result avx2 =
      withSimd("avx2", {"run", "r30.pbtxt", "--out", "avx2", "--quiet"}, dir.path());
  ASSERT_EQ(avx2.code, 0) << avx2.err;
  const std::string a = slurp(dir.file("sse2/waveforms.csv"));
  EXPECT_GT(a.size(), 10000u);
  EXPECT_EQ(a, slurp(dir.file("avx2/waveforms.csv")));
  auto summary = [&](const char* out) {
    nlohmann::json s = nlohmann::json::parse(slurp(dir.file(std::string(out) + "/summary.json")));
    for (const char* key : {"wall_s", "realtime_factor"}) s.erase(key);
    return s;
  };
  EXPECT_EQ(summary("sse2"), summary("avx2"));
}

}  // namespace
}  // namespace mg::app::testing
