#pragma once
// The output file, written by a separate writer process (docs/reliability.md, "Restart and
// crash safety").
//
// HDF5 1.10 without SWMR cannot keep a file consistent while it flushes: a process killed
// inside H5Fflush can leave a file that does not open (measured: 2 to 3 in 100 random
// SIGKILLs of `dem run` with a flush every few steps). So the simulation never writes the
// file itself. WriterProcess forks a child that owns a RunWriter and receives every call
// over a socket; the child ignores SIGINT, SIGTERM, SIGHUP and SIGQUIT. When the simulation
// process dies, however it dies (SIGKILL included), the child reads the end of the stream,
// writes every complete message it received, closes the file normally (complete = 0) and
// exits. Only the death of the writer itself (killed on purpose, power loss) can still
// leave a damaged file.
//
// The calls are asynchronous (the child writes while the simulation computes) except the
// constructors, sync(), finish() and close(), which wait for the child. A failure in the
// child (disk full, I/O error) comes back as WriterError from the next call.
#include <sys/types.h>

#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "dem/io/run_writer.hpp"

namespace dem {

class WriterError : public std::runtime_error {
 public:
  WriterError(const std::string& what, bool out_of_space) : std::runtime_error(what), out_of_space_(out_of_space) {}
  // The writer stopped before a write because the file system or RLIMIT_FSIZE had no room:
  // the file is as of its last flush, resumable.
  bool out_of_space() const { return out_of_space_; }

 private:
  bool out_of_space_;
};

class WriterProcess {
 public:
  // Starts the writer process (fork), with no file yet. Start it before allocating the
  // simulation: the child keeps the parent's pages of the moment alive (copy-on-write).
  // The options go to the writer's RunWriter.
  explicit WriterProcess(const WriterOptions& options = {});
  // Have the writer create the file (RunWriter's constructor), or reopen it for a resumed
  // run. Return once the file is open; throw WriterError with the writer's message if it
  // could not be opened.
  void create(const std::string& path, const RunMetadata& meta, const std::vector<SeriesColumn>& columns);
  void resume(const std::string& path, const std::vector<SeriesColumn>& columns, const ResumePoint& at);
  // close() if a file is open and not finished or closed; ends the writer; never throws.
  ~WriterProcess();
  WriterProcess(const WriterProcess&) = delete;
  WriterProcess& operator=(const WriterProcess&) = delete;

  // As RunWriter's, sent to the writer (append_sample flushes there). After a snapshot is
  // flushed the writer rewrites the XDMF sidecar RUN.xdmf (dem/io/xdmf.hpp); at create it
  // removes a stale one, at resume it rewrites it from the snapshots kept.
  void append_sample(std::span<const double> values);
  void append_events(std::span<const graph::BondEvent> events);
  void write_snapshot(double t_s, std::span<const Vec3> position_m, std::span<const Vec3> velocity_m_per_s,
                      std::span<const std::int32_t> type, const SnapshotExtras& extras);
  void set_attribute(const std::string& name, double value);
  void write_checkpoint(const Checkpoint& checkpoint);

  // Wait until everything sent is written and flushed.
  void sync();
  // complete = 1 and close; wait for the writer to exit.
  void finish();
  // Close without marking the file complete; wait for the writer to exit.
  void close();

  pid_t pid() const { return pid_; }
  const std::string& path() const { return path_; }

 private:
  void open(const std::vector<std::uint8_t>& open_message);
  void send(const std::vector<std::uint8_t>& message);
  void check_replies();                   // non-blocking: throws a reported error
  void wait_for_reply();                  // blocking: returns on "done", throws on an error
  void end(std::uint32_t how);            // finish or close, then reap the child
  void reap();                            // end the stream, wait for the child
  [[noreturn]] void writer_died(const std::string& while_doing);

  std::string path_;
  pid_t pid_ = -1;
  int socket_ = -1;
  bool ended_ = false;
  bool opened_ = false;
  std::string error_;       // the writer's first error, once reported
  bool out_of_space_ = false;
};

}  // namespace dem
