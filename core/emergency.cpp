#include "core/emergency.h"

#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <ctime>

namespace mg::emergency {
namespace {

struct Slot {
  std::atomic<int> fd{-1};  // -1: free, -2: being registered
  std::atomic<std::int64_t> complete{0};
  std::atomic<long> writer{0};  // thread id inside beginWrite..endWrite, 0 if none
};
static_assert(std::atomic<int>::is_always_lock_free && std::atomic<long>::is_always_lock_free &&
              std::atomic<std::int64_t>::is_always_lock_free);

Slot g_slots[kSlots];
std::atomic<int> g_exiting{0};

long threadId() { return static_cast<long>(::syscall(SYS_gettid)); }

}  // namespace

int open(int fd, std::int64_t complete_bytes) {
  for (int k = 0; k < kSlots; ++k) {
    int expected = -1;
    // -2 reserves the slot (truncateAndExit skips it) until its length is set.
    if (!g_slots[k].fd.compare_exchange_strong(expected, -2)) continue;
    g_slots[k].complete.store(complete_bytes);
    g_slots[k].writer.store(0);
    g_slots[k].fd.store(fd);
    return k;
  }
  return -1;
}

void close(int slot) {
  if (slot < 0) return;
  // As a write: once the process is exiting the file stays open (truncateAndExit cuts it), and
  // otherwise the slot is free before the caller closes the descriptor, which another open may
  // then reuse: truncateAndExit, which re-reads the slot after waiting for this thread, never
  // cuts that other file.
  beginWrite(slot);
  g_slots[slot].fd.store(-1);
  g_slots[slot].writer.store(0);
}

void beginWrite(int slot) {
  if (slot < 0) return;
  // Sequentially consistent store then load (and the reverse in truncateAndExit): either this
  // thread sees the exit mark and does not write, or the exiting thread sees this writer and
  // waits for it.
  g_slots[slot].writer.store(threadId());
  if (g_exiting.load() == 0) return;
  g_slots[slot].writer.store(0);
  for (;;) ::pause();  // the exiting thread ends the process
}

void endWrite(int slot, std::int64_t complete_bytes) {
  if (slot < 0) return;
  g_slots[slot].complete.store(complete_bytes);
  g_slots[slot].writer.store(0);
}

void truncateAndExit(int code) {
  g_exiting.store(1);
  const long self = threadId();
  for (Slot& s : g_slots) {
    if (s.fd.load() < 0) continue;
    // A write (or close) in progress on another thread finishes first (at most about 2 s, so a
    // stuck disk cannot hold the exit); one interrupted on this thread is not in progress.
    for (int k = 0; k < 2000; ++k) {
      const long w = s.writer.load();
      if (w == 0 || w == self) break;
      const timespec ms{0, 1000000};
      ::nanosleep(&ms, nullptr);
    }
    // Read again after the wait: a close that finished meanwhile freed the slot.
    const int fd = s.fd.load();
    if (fd < 0) continue;
    (void)!::ftruncate(fd, static_cast<off_t>(s.complete.load()));
  }
  ::_exit(code);
}

}  // namespace mg::emergency
