// The records of a run beside summary.json (build.h): the COMTRADE record and the plots.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "cases/json.h"

namespace mg::cases {

struct Model;

// Writes the case's COMTRADE record (comtrade { ... }) into `dir` from the samples the run held
// in memory; returns the .cfg file's name, relative to `dir`. Throws on a write error.
std::string writeComtradeRecord(const Model& m, const std::filesystem::path& dir);

// Draws one PNG per probe group from `dir`/waveforms.csv (`rows` rows) into `dir`/plots; returns
// their paths relative to `dir`. Throws on a failure.
Json writePlots(const Model& m, const std::filesystem::path& dir, std::int64_t rows);

}  // namespace mg::cases
