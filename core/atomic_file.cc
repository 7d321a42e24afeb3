#include "core/atomic_file.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace nrt {
namespace {

namespace fs = std::filesystem;

std::string MakeTempPath(const std::string& final_path) {
  static std::atomic<int> counter{0};
  const fs::path p(final_path);
  const std::string ext = p.extension().string();
  // Appended piece by piece: GCC 12 warns falsely (-Wrestrict) on "." + std::string&&.
  std::string name = ".";
  name += p.filename().string();
  name += '.';
  name += std::to_string(::getpid());
  name += '-';
  name += std::to_string(counter++);
  name += ".tmp";
  name += ext;
  return (p.parent_path() / name).string();
}

}  // namespace

// The temporaries a signal handler removes: slots of copied paths, claimed and released with
// atomics, so that the handler reads them without locks or allocation (both unsafe in a signal
// handler). Slots come in chunks appended to a list as needed and never freed (an EXR sequence
// keeps a temporary per frame until the shot is done).
namespace internal {
struct SignalSlot {
  // Free, being filled, or holding a path.
  static constexpr int kFree = 0, kFilling = 1, kReady = 2;
  std::atomic<int> state{kFree};
  char path[4096];
};
}  // namespace internal

namespace {

using internal::SignalSlot;

struct SlotChunk {
  SignalSlot slots[64];
  std::atomic<SlotChunk*> next{nullptr};
};
SlotChunk g_first_chunk;

SignalSlot* ClaimSignalSlot(const std::string& path) {
  if (path.size() >= sizeof(SignalSlot::path)) return nullptr;
  SlotChunk* chunk = &g_first_chunk;
  while (true) {
    for (SignalSlot& slot : chunk->slots) {
      int expected = SignalSlot::kFree;
      if (!slot.state.compare_exchange_strong(expected, SignalSlot::kFilling)) continue;
      std::memcpy(slot.path, path.c_str(), path.size() + 1);
      slot.state.store(SignalSlot::kReady);
      return &slot;
    }
    SlotChunk* next = chunk->next.load();
    if (next == nullptr) {
      auto* fresh = new SlotChunk();  // Never freed: the handler may be reading the list.
      if (chunk->next.compare_exchange_strong(next, fresh)) {
        next = fresh;
      } else {
        delete fresh;  // Another thread appended one first; `next` is it.
      }
    }
    chunk = next;
  }
}

void ReleaseSignalSlot(SignalSlot** slot) {
  if (*slot != nullptr) (*slot)->state.store(SignalSlot::kFree);
  *slot = nullptr;
}

// Async-signal-safe: atomic loads, unlink, signal and raise only.
extern "C" void RemoveTemporariesAndReraise(int sig) {
  for (SlotChunk* chunk = &g_first_chunk; chunk != nullptr; chunk = chunk->next.load()) {
    for (SignalSlot& slot : chunk->slots) {
      if (slot.state.load() == SignalSlot::kReady) ::unlink(slot.path);
    }
  }
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

}  // namespace

void RemoveTemporariesOnSignals() {
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction action {};
    action.sa_handler = RemoveTemporariesAndReraise;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESETHAND;
    ::sigaction(sig, &action, nullptr);
  }
}

PendingFile::PendingFile(std::string final_path)
    : final_path_(std::move(final_path)), temp_path_(MakeTempPath(final_path_)) {
  signal_slot_ = ClaimSignalSlot(temp_path_);
}

PendingFile::~PendingFile() { Discard(); }

PendingFile::PendingFile(PendingFile&& other) noexcept
    : final_path_(std::move(other.final_path_)),
      temp_path_(std::move(other.temp_path_)),
      committed_(other.committed_),
      signal_slot_(other.signal_slot_) {
  other.committed_ = true;  // The moved-from object owns nothing.
  other.signal_slot_ = nullptr;
}

PendingFile& PendingFile::operator=(PendingFile&& other) noexcept {
  if (this != &other) {
    Discard();
    final_path_ = std::move(other.final_path_);
    temp_path_ = std::move(other.temp_path_);
    committed_ = other.committed_;
    signal_slot_ = other.signal_slot_;
    other.committed_ = true;
    other.signal_slot_ = nullptr;
  }
  return *this;
}

Status PendingFile::Commit() {
  if (committed_) return Internal(final_path_ + ": output committed twice");
  if (std::rename(temp_path_.c_str(), final_path_.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    Discard();
    return IoError(final_path_ + ": cannot finish writing (" + why + ")");
  }
  committed_ = true;
  // After the rename: a signal in between finds no temporary to remove, never the final file.
  ReleaseSignalSlot(&signal_slot_);
  return Status::Ok();
}

void PendingFile::Discard() {
  if (!committed_ && !temp_path_.empty()) {
    std::error_code ec;
    fs::remove(temp_path_, ec);
  }
  ReleaseSignalSlot(&signal_slot_);
}

Status CheckWritableOutput(const std::string& path) {
  if (path.empty()) return InvalidArgument("output path is empty");
  fs::path dir = fs::path(path).parent_path();
  if (dir.empty()) dir = ".";
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    return NotFound(path + ": directory " + dir.string() + " does not exist");
  }
  if (fs::is_directory(path, ec)) return InvalidArgument(path + ": is a directory");
  if (::access(dir.c_str(), W_OK) != 0) {
    return IoError(path + ": directory " + dir.string() + " is not writable");
  }
  return Status::Ok();
}

Status WriteFileAtomically(const std::string& path, const std::string& contents) {
  NRT_RETURN_IF_ERROR(CheckWritableOutput(path));
  PendingFile pending(path);
  {
    std::ofstream out(pending.temp_path(), std::ios::binary | std::ios::trunc);
    if (!out) return IoError(path + ": cannot open for writing (" + std::strerror(errno) + ")");
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    if (!out) return IoError(path + ": write failed (" + std::strerror(errno) + ")");
  }
  return pending.Commit();
}

StatusOr<std::string> ReadWholeFile(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return NotFound(path + ": no such file");
  if (fs::is_directory(path, ec)) return InvalidArgument(path + ": is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) return IoError(path + ": cannot open (" + std::strerror(errno) + ")");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return IoError(path + ": read failed");
  return ss.str();
}

}  // namespace nrt
