// Output files that stay consistent when the process is killed on purpose: a second SIGINT,
// SIGTERM or SIGHUP exits at once (app/main.cpp), and every CSV open for appending is first cut
// back to its last complete row.
//
// A writer registers its file descriptor (open), brackets each write of whole rows with
// beginWrite / endWrite(complete length), and unregisters (close). truncateAndExit, called from
// the signal handler, marks the process as exiting, waits for writes in progress on other
// threads (a write that starts after the mark does not start: beginWrite blocks), cuts each file
// to its complete length and _exits. Everything it does is async-signal-safe (lock-free atomics,
// nanosleep, ftruncate, _exit).
#pragma once

#include <cstdint>

namespace mg::emergency {

// At most this many files are protected at once (a sweep writes one CSV per running case).
constexpr int kSlots = 256;

// Registers `fd` whose first `complete_bytes` are whole rows; returns its slot, or -1 when every
// slot is taken (the file is then written unprotected).
int open(int fd, std::int64_t complete_bytes);
// Before the caller closes the descriptor. Never returns if the process is exiting (the file then
// stays open for truncateAndExit).
void close(int slot);
// Before a write to the slot's file. Never returns if the process is exiting.
void beginWrite(int slot);
// After it: the file's first `complete_bytes` are whole rows.
void endWrite(int slot, std::int64_t complete_bytes);
// Cuts every registered file to its complete rows and exits with `code` (signal handlers only).
[[noreturn]] void truncateAndExit(int code);

}  // namespace mg::emergency
