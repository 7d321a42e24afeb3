// Atomic output: every file nrt writes is first written under a temporary name in the same
// directory and renamed over the final name only when complete, so an existing file is never
// left half-written and a failed run leaves nothing behind. A run stopped by a signal (Ctrl-C, a
// farm's SIGTERM) leaves nothing behind either, once RemoveTemporariesOnSignals is installed.
#pragma once

#include <string>

#include "core/status.h"

namespace nrt {

namespace internal {
struct SignalSlot;
}  // namespace internal

// Owns the temporary path of one output file. Write to temp_path() by any means (a library that
// takes a file name, say), then Commit(). Destroying an uncommitted PendingFile removes the
// temporary. The temporary keeps the final extension (".out.mp4.1234.tmp.mp4"), so libraries that
// pick a format from the name see the right one. Not thread-safe; move-only.
class PendingFile {
 public:
  explicit PendingFile(std::string final_path);
  ~PendingFile();
  PendingFile(PendingFile&& other) noexcept;
  PendingFile& operator=(PendingFile&& other) noexcept;
  PendingFile(const PendingFile&) = delete;
  PendingFile& operator=(const PendingFile&) = delete;

  const std::string& final_path() const { return final_path_; }
  const std::string& temp_path() const { return temp_path_; }

  // Renames the temporary over the final path. Fails if the temporary does not exist.
  Status Commit();
  // Removes the temporary now (also done by the destructor).
  void Discard();

 private:
  std::string final_path_;
  std::string temp_path_;
  bool committed_ = false;
  internal::SignalSlot* signal_slot_ = nullptr;  // Its entry in the list a signal handler removes.
};

// Installs handlers for SIGINT, SIGTERM and SIGHUP that remove the temporaries of every
// uncommitted PendingFile of the process, then let the signal end it as it would have (exit
// status 128 + signal). Call once, early.
void RemoveTemporariesOnSignals();

// Checks, before any work starts, that `path`'s directory exists and is writable, so a long job
// fails at once rather than at the end: "out/x.mp4: directory out does not exist".
Status CheckWritableOutput(const std::string& path);

// Writes `contents` to `path` atomically.
Status WriteFileAtomically(const std::string& path, const std::string& contents);

// Reads a whole file: NotFound if missing, IoError if unreadable.
StatusOr<std::string> ReadWholeFile(const std::string& path);

}  // namespace nrt
