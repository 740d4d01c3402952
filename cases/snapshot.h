// Snapshots: the complete state of a running case in one file, to continue it later or to start
// many cases (a sweep's fault cases) from one settled state (cases/README.md "Snapshots").
//
// snapshot.bin, little-endian (core/state_io.h):
//   "MGSNAP\0\n"            8 bytes, the magic
//   version                 u64, kSnapshotVersion (any other is refused)
//   topology hash           u64, topologyHash(): what decides the state's layout
//   payload length          u64, bytes after the header
//   payload checksum        u64, FNV-1a of the payload
//   payload: the step n (i64) and t = n dt (f64), a hash of the case's events before n (u64,
//            each event's text in case order), then the solver's state (net::Solver::
//            saveState: the node voltages, topology changes, every element's state by name).
// The topology hash covers the time step (its bits), every network node's name, and each
// element's class, name and state length (so the kinds, names and counts of the items and
// inverters): a snapshot of another case is refused, while a case differing only in events,
// fault or load parameters, windows or t_end is accepted (a sweep branching from one state).
// The parameters of the continuing case are its own (restore copies state, never constants);
// events before the snapshot's time are not replayed (their effects are in the state), and must
// be those of the run that wrote it (the events hash), else the snapshot is refused.
#pragma once

#include <cstdint>
#include <string>

namespace mg::cases {

struct Model;  // cases/model.h

inline constexpr const char* kSnapshotFile = "snapshot.bin";
inline constexpr std::uint64_t kSnapshotVersion = 1;

std::uint64_t topologyHash(const Model& m);
// The model's state now (between steps) to `path`; OutputError if it cannot be written.
void writeSnapshot(const Model& m, const std::string& path);
// Restores the model (built, not yet stepped) from `path`. InputError naming the file for a file
// that cannot be read, is not a snapshot, is truncated or corrupt, of another version, or of
// another topology, or whose events before the snapshot's time differ. Returns the step
// restored.
std::int64_t restoreSnapshot(Model& m, const std::string& path);

}  // namespace mg::cases
