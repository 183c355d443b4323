// The writer process: a forked child that owns the RunWriter (writer_process.hpp).
//
// Protocol, over a Unix stream socket: each message is a 12-byte header (uint32 type,
// uint64 payload length, host byte order: both ends are the same program) and its payload.
// The simulation sends calls; the writer answers only the synchronous ones (open, sync,
// finish, close) with "done" or "error", and reports a failure of an asynchronous call
// with an "error" that the simulation picks up at its next call. A message cut short by
// the simulation's death is discarded whole.
#include "dem/io/writer_process.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>
#include <type_traits>
#include <utility>

#include "dem/io/xdmf.hpp"

namespace dem {

namespace {

// Message types: calls, then the writer's replies.
namespace msg {
constexpr std::uint32_t create = 1, resume = 2, sample = 3, events = 4, snapshot = 5, attribute = 6, checkpoint = 7,
                        sync = 8, finish = 9, close = 10;
constexpr std::uint32_t done = 100, error = 101;
constexpr bool synchronous(std::uint32_t type) {
  return type == create || type == resume || type == sync || type == finish || type == close;
}
}  // namespace msg

constexpr std::size_t kHeaderBytes = sizeof(std::uint32_t) + sizeof(std::uint64_t);

// Serialisation into a message buffer.
class Out {
 public:
  explicit Out(std::uint32_t type) : bytes_(kHeaderBytes, 0) { std::memcpy(bytes_.data(), &type, sizeof(type)); }
  template <class T>
  void put(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const std::uint8_t*>(&value);
    bytes_.insert(bytes_.end(), p, p + sizeof(T));
  }
  void put_string(const std::string& s) {
    put(std::uint64_t{s.size()});
    bytes_.insert(bytes_.end(), s.begin(), s.end());
  }
  template <class T>
  void put_array(std::span<const T> v) {
    static_assert(std::is_trivially_copyable_v<T>);
    put(std::uint64_t{v.size()});
    const auto* p = reinterpret_cast<const std::uint8_t*>(v.data());
    bytes_.insert(bytes_.end(), p, p + v.size() * sizeof(T));
  }
  // The finished message, length filled in.
  std::vector<std::uint8_t> take() {
    const std::uint64_t length = bytes_.size() - kHeaderBytes;
    std::memcpy(bytes_.data() + sizeof(std::uint32_t), &length, sizeof(length));
    return std::move(bytes_);
  }

 private:
  std::vector<std::uint8_t> bytes_;
};

class In {
 public:
  explicit In(const std::vector<std::uint8_t>& bytes) : bytes_(bytes) {}
  template <class T>
  T get() {
    T value;
    std::memcpy(&value, take(sizeof(T)), sizeof(T));
    return value;
  }
  std::string get_string() {
    const auto n = get<std::uint64_t>();
    const auto* p = take(n);
    return std::string(reinterpret_cast<const char*>(p), n);
  }
  template <class T>
  std::vector<T> get_array() {
    const auto n = get<std::uint64_t>();
    if (n > bytes_.size() / sizeof(T)) throw std::runtime_error("writer protocol: array too long");
    std::vector<T> v(n);
    if (n > 0) std::memcpy(v.data(), take(n * sizeof(T)), n * sizeof(T));
    return v;
  }

 private:
  const std::uint8_t* take(std::size_t n) {
    if (n > bytes_.size() - pos_) throw std::runtime_error("writer protocol: message too short");
    const std::uint8_t* p = bytes_.data() + pos_;
    pos_ += n;
    return p;
  }
  const std::vector<std::uint8_t>& bytes_;
  std::size_t pos_ = 0;
};

void put_columns(Out& out, const std::vector<SeriesColumn>& columns) {
  out.put(std::uint64_t{columns.size()});
  for (const SeriesColumn& c : columns) {
    out.put_string(c.name);
    out.put_string(c.units);
    out.put_string(c.description);
  }
}

std::vector<SeriesColumn> get_columns(In& in) {
  std::vector<SeriesColumn> columns(in.get<std::uint64_t>());
  for (SeriesColumn& c : columns) {
    c.name = in.get_string();
    c.units = in.get_string();
    c.description = in.get_string();
  }
  return columns;
}

void put_record(Out& out, const StateRecord& r) {
  out.put(std::uint64_t{r.entries().size()});
  for (const auto& [name, entry] : r.entries()) {
    out.put_string(name);
    out.put_string(entry.units);
    out.put_string(entry.description);
    out.put(static_cast<std::uint8_t>(entry.value.index()));
    std::visit(
        [&](const auto& v) {
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, std::string>)
            out.put_string(v);
          else if constexpr (std::is_arithmetic_v<T>)
            out.put(v);
          else
            out.put_array(std::span<const typename T::value_type>(v));
        },
        entry.value);
  }
}

// Reads alternative `index` of StateRecord::Value.
template <std::size_t I = 0>
StateRecord::Value get_value(In& in, std::size_t index) {
  if constexpr (I < std::variant_size_v<StateRecord::Value>) {
    if (index != I) return get_value<I + 1>(in, index);
    using T = std::variant_alternative_t<I, StateRecord::Value>;
    if constexpr (std::is_same_v<T, std::string>)
      return in.get_string();
    else if constexpr (std::is_arithmetic_v<T>)
      return in.get<T>();
    else
      return in.get_array<typename T::value_type>();
  } else {
    throw std::runtime_error("writer protocol: unknown value type");
  }
}

StateRecord get_record(In& in) {
  StateRecord r;
  const auto n = in.get<std::uint64_t>();
  for (std::uint64_t k = 0; k < n; ++k) {
    std::string name = in.get_string();
    std::string units = in.get_string();
    std::string description = in.get_string();
    const auto index = in.get<std::uint8_t>();
    r.set(name, get_value(in, index), std::move(units), std::move(description));
  }
  return r;
}

// Whole-buffer I/O on the socket. send_all returns false if the peer is gone.
bool send_all(int fd, const std::vector<std::uint8_t>& bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::send(fd, bytes.data() + done, bytes.size() - done, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

// False at the end of the stream (or an error) before `size` bytes arrived.
bool read_all(int fd, std::uint8_t* data, std::size_t size) {
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::recv(fd, data + done, size - done, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

// One whole message, or false at the end of the stream.
bool read_message(int fd, std::uint32_t& type, std::vector<std::uint8_t>& payload) {
  std::array<std::uint8_t, kHeaderBytes> header{};
  if (!read_all(fd, header.data(), header.size())) return false;
  std::uint64_t length = 0;
  std::memcpy(&type, header.data(), sizeof(type));
  std::memcpy(&length, header.data() + sizeof(type), sizeof(length));
  payload.resize(length);
  return read_all(fd, payload.data(), payload.size());
}

// ---------------------------------------------------------------------------------------
// The child.

[[noreturn]] void writer_main(int fd, const WriterOptions& options) {
  // The writer outlives the simulation's signals: it stops when the stream ends. SIGTTOU:
  // in its own process group it is a background job, and a last message on the terminal
  // must not stop it (`stty tostop`).
  for (const int sig : {SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGPIPE, SIGXFSZ, SIGTTOU}) std::signal(sig, SIG_IGN);
  std::unique_ptr<RunWriter> writer;
  std::optional<XdmfSidecar> sidecar;  // RUN.xdmf, rewritten after each snapshot
  std::string path;
  std::string error;  // set once a call failed: then the writer only answers
  bool out_of_space = false;

  auto send_done = [&] { send_all(fd, Out(msg::done).take()); };
  auto send_error = [&] {
    Out out(msg::error);
    out.put(static_cast<std::uint8_t>(out_of_space));
    out.put_string(error);
    if (!send_all(fd, out.take())) std::fprintf(stderr, "dem (writer): %s\n", error.c_str());
  };
  // A failed call: close the file. After a refused write (no space) it is as of its last
  // flush. After a write that HDF5 failed midway it may not be: then it is read back whole
  // (in a child: HDF5 can crash on a damaged file) and, if that fails, renamed, so that no
  // damaged file is left under the output name.
  auto failed = [&](const std::exception& e) {
    error = e.what();
    out_of_space = dynamic_cast<const OutOfSpaceError*>(&e) != nullptr;
    writer.reset();
    if (!out_of_space && !path.empty() && std::filesystem::exists(path)) {
      const std::optional<std::string> problem = read_problem_in_child(path, true);
      if (problem) {
        std::error_code ec;
        std::filesystem::rename(path, path + ".damaged", ec);
        error += "; the failed write left the file damaged (" + *problem + "): it was renamed to " + path + ".damaged";
      } else {
        error += "; the file was read back whole: it holds the run up to its last good flush";
      }
    }
    send_error();
  };

  std::uint32_t type = 0;
  std::vector<std::uint8_t> payload;
  int status = 0;
  while (read_message(fd, type, payload)) {
    if (!error.empty()) {  // after a failure: answer, write nothing
      if (msg::synchronous(type)) send_error();
      if (type == msg::finish || type == msg::close) break;
      continue;
    }
    try {
      In in(payload);
      if (!writer && type != msg::create && type != msg::resume)
        throw std::logic_error("writer: no file is open");
      switch (type) {
        case msg::create: {
          path = in.get_string();
          RunMetadata m;
          m.scene_toml = in.get_string();
          m.version = in.get_string();
          m.n_particles = in.get<std::uint64_t>();
          m.n0 = in.get<std::uint64_t>();
          m.d_m = in.get<double>();
          m.phi = in.get<double>();
          m.amplitude_m = in.get<double>();
          m.frequency_hz = in.get<double>();
          m.integrator = in.get_string();
          m.dt_s = in.get<double>();
          auto columns = get_columns(in);
          writer = std::make_unique<RunWriter>(path, m, std::move(columns), options);
          sidecar.emplace(path, m.n_particles);
          send_done();
          break;
        }
        case msg::resume: {
          path = in.get_string();
          auto columns = get_columns(in);
          ResumePoint at;
          at.samples = in.get<std::uint64_t>();
          at.events = in.get<std::uint64_t>();
          at.snapshots = in.get<std::uint64_t>();
          if (in.get<std::uint8_t>() != 0) at.scene_toml = in.get_string();
          // The snapshots the resumed run keeps, listed before the file is reopened for writing.
          const SnapshotIndex kept = SnapshotFile(path).index(at.snapshots);
          writer = std::make_unique<RunWriter>(path, std::move(columns), at, options);
          sidecar.emplace(path, kept);
          sidecar->write();
          send_done();
          break;
        }
        case msg::sample: {
          const auto values = in.get_array<double>();
          writer->append_sample(values);
          break;
        }
        case msg::events: {
          const auto n = in.get<std::uint64_t>();
          std::vector<graph::BondEvent> events(n);
          for (graph::BondEvent& e : events) {
            e.time_s = in.get<double>();
            e.i = in.get<std::uint32_t>();
            e.j = in.get<std::uint32_t>();
            e.kind = static_cast<graph::BondEventKind>(in.get<std::uint8_t>());
            e.overlap_m = in.get<double>();
            e.normal_velocity_m_per_s = in.get<double>();
          }
          writer->append_events(events);
          break;
        }
        case msg::snapshot: {
          const double t = in.get<double>();
          const auto x = in.get_array<Vec3>();
          const auto v = in.get_array<Vec3>();
          const auto material = in.get_array<std::int32_t>();
          const auto diameter = in.get_array<double>();
          const auto kinetic_energy = in.get_array<double>();
          const auto bond_count = in.get_array<std::int32_t>();
          const auto bonds = in.get_array<std::array<std::uint32_t, 2>>();
          const auto angular_velocity = in.get_array<Vec3>();  // empty unless the system rotates
          writer->write_snapshot(t, x, v, material, {diameter, kinetic_energy, bond_count, bonds, angular_velocity});
          char name[32];
          std::snprintf(name, sizeof name, "%06zu", sidecar->snapshot_count());  // RunWriter's naming
          sidecar->add({name, t, true, bonds.size(), !angular_velocity.empty()});
          break;
        }
        case msg::attribute: {
          const std::string name = in.get_string();
          writer->set_attribute(name, in.get<double>());
          break;
        }
        case msg::checkpoint: {
          Checkpoint c;
          c.run = get_record(in);
          c.system = get_record(in);
          c.integrator = get_record(in);
          writer->write_checkpoint(c);
          break;
        }
        case msg::sync:
          writer->flush();
          send_done();
          break;
        case msg::finish:
          writer->finish();
          writer.reset();
          send_done();
          break;
        case msg::close:
          writer->flush();
          writer.reset();
          send_done();
          break;
        default:
          throw std::runtime_error("writer protocol: unknown message " + std::to_string(type));
      }
    } catch (const std::exception& e) {
      failed(e);
      status = 1;
    }
    if (type == msg::finish || type == msg::close) break;
  }
  // The end of the stream without finish or close: the simulation is gone. The RunWriter's
  // destructor writes what it holds and closes the file (complete stays 0).
  writer.reset();
  ::close(fd);
  std::_Exit(status);  // no atexit handlers, no destructors of the parent's objects
}

}  // namespace

// ---------------------------------------------------------------------------------------
// The simulation's side.

// The writer is forked before the simulation allocates its state: the child shares the
// parent's pages copy-on-write, so whatever the parent owns at the fork stays alive in the
// child for the run (as the parent modifies it, the pages are duplicated).
WriterProcess::WriterProcess(const WriterOptions& options) {
  int sv[2];
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0)
    throw WriterError("cannot start the writer process: socketpair: " + std::string(std::strerror(errno)), false);
  std::fflush(nullptr);  // nothing buffered is written twice
  const pid_t pid = ::fork();
  if (pid < 0) {
    const int e = errno;
    ::close(sv[0]);
    ::close(sv[1]);
    throw WriterError("cannot start the writer process: fork: " + std::string(std::strerror(e)), false);
  }
  if (pid == 0) {
    ::close(sv[0]);
    // Its own process group: `kill -9 -PGID` of the job (a shell's kill of the job, a
    // terminal hang-up) reaches only the simulation; the writer then sees the stream end
    // and closes the file. A kill of every process in a cgroup still reaches it.
    ::setpgid(0, 0);
    writer_main(sv[1], options);
  }
  ::close(sv[1]);
  pid_ = pid;
  socket_ = sv[0];
}

void WriterProcess::create(const std::string& path, const RunMetadata& m, const std::vector<SeriesColumn>& columns) {
  path_ = path;
  Out out(msg::create);
  out.put_string(path);
  out.put_string(m.scene_toml);
  out.put_string(m.version);
  out.put(m.n_particles);
  out.put(m.n0);
  out.put(m.d_m);
  out.put(m.phi);
  out.put(m.amplitude_m);
  out.put(m.frequency_hz);
  out.put_string(m.integrator);
  out.put(m.dt_s);
  put_columns(out, columns);
  open(out.take());
}

void WriterProcess::resume(const std::string& path, const std::vector<SeriesColumn>& columns, const ResumePoint& at) {
  path_ = path;
  Out out(msg::resume);
  out.put_string(path);
  put_columns(out, columns);
  out.put(std::uint64_t{at.samples});
  out.put(std::uint64_t{at.events});
  out.put(std::uint64_t{at.snapshots});
  out.put(static_cast<std::uint8_t>(at.scene_toml.has_value()));
  if (at.scene_toml) out.put_string(*at.scene_toml);
  open(out.take());
}

void WriterProcess::open(const std::vector<std::uint8_t>& open_message) {
  if (opened_) throw std::logic_error("WriterProcess: the file is open already: " + path_);
  send(open_message);
  try {
    wait_for_reply();
  } catch (...) {
    reap();
    throw;
  }
  opened_ = true;
}

WriterProcess::~WriterProcess() {
  if (!ended_ && opened_) {
    try {
      close();
    } catch (...) {
    }
  }
  reap();
}

[[noreturn]] void WriterProcess::writer_died(const std::string& while_doing) {
  ended_ = true;
  if (socket_ >= 0) {
    ::close(socket_);
    socket_ = -1;
  }
  int status = 0;
  std::string how = "ended";
  const pid_t pid = pid_;
  pid_ = -1;
  if (::waitpid(pid, &status, 0) == pid) {
    if (WIFSIGNALED(status))
      how = "was killed by signal " + std::to_string(WTERMSIG(status));
    else if (WIFEXITED(status))
      how = "exited with status " + std::to_string(WEXITSTATUS(status));
  }
  throw WriterError("the writer process (pid " + std::to_string(pid) + ") " + how + " while " + while_doing + "; " +
                        path_ + " holds what it wrote before",
                    false);
}

void WriterProcess::send(const std::vector<std::uint8_t>& message) {
  if (!error_.empty()) throw WriterError(error_, out_of_space_);
  if (ended_) throw std::logic_error("WriterProcess: call after finish() or close() on " + path_);
  if (!send_all(socket_, message)) {
    check_replies();  // a reported error explains it
    writer_died("receiving data");
  }
  // After an asynchronous call, pick up an error the writer reported meanwhile. (After a
  // synchronous one the caller waits for the reply itself.)
  std::uint32_t type = 0;
  std::memcpy(&type, message.data(), sizeof(type));
  if (!msg::synchronous(type)) check_replies();
}

void WriterProcess::check_replies() {
  for (;;) {
    pollfd p{socket_, POLLIN, 0};
    if (::poll(&p, 1, 0) <= 0 || (p.revents & (POLLIN | POLLHUP)) == 0) return;
    std::uint32_t type = 0;
    std::vector<std::uint8_t> payload;
    if (!read_message(socket_, type, payload)) return;  // the caller finds out on its next send
    if (type == msg::error) {
      In in(payload);
      out_of_space_ = in.get<std::uint8_t>() != 0;
      error_ = in.get_string();
      throw WriterError(error_, out_of_space_);
    }
  }
}

void WriterProcess::wait_for_reply() {
  std::uint32_t type = 0;
  std::vector<std::uint8_t> payload;
  for (;;) {
    if (!read_message(socket_, type, payload)) writer_died("writing the file");
    if (type == msg::done) return;
    if (type == msg::error) {
      In in(payload);
      out_of_space_ = in.get<std::uint8_t>() != 0;
      error_ = in.get_string();
      throw WriterError(error_, out_of_space_);
    }
  }
}

void WriterProcess::append_sample(std::span<const double> values) {
  Out out(msg::sample);
  out.put_array(values);
  send(out.take());
}

void WriterProcess::append_events(std::span<const graph::BondEvent> events) {
  if (events.empty()) return;
  Out out(msg::events);
  out.put(std::uint64_t{events.size()});
  for (const graph::BondEvent& e : events) {
    out.put(e.time_s);
    out.put(e.i);
    out.put(e.j);
    out.put(static_cast<std::uint8_t>(e.kind));
    out.put(e.overlap_m);
    out.put(e.normal_velocity_m_per_s);
  }
  send(out.take());
}

void WriterProcess::write_snapshot(double t_s, std::span<const Vec3> position_m, std::span<const Vec3> velocity_m_per_s,
                                   std::span<const std::int32_t> type, const SnapshotExtras& extras) {
  Out out(msg::snapshot);
  out.put(t_s);
  out.put_array(position_m);
  out.put_array(velocity_m_per_s);
  out.put_array(type);
  out.put_array(extras.diameter_m);
  out.put_array(extras.kinetic_energy_j);
  out.put_array(extras.bond_count);
  out.put_array(extras.bonds);
  out.put_array(extras.angular_velocity_rad_per_s);
  send(out.take());
}

void WriterProcess::set_attribute(const std::string& name, double value) {
  Out out(msg::attribute);
  out.put_string(name);
  out.put(value);
  send(out.take());
}

void WriterProcess::write_checkpoint(const Checkpoint& checkpoint) {
  Out out(msg::checkpoint);
  put_record(out, checkpoint.run);
  put_record(out, checkpoint.system);
  put_record(out, checkpoint.integrator);
  send(out.take());
}

void WriterProcess::sync() {
  send(Out(msg::sync).take());
  wait_for_reply();
}

void WriterProcess::end(std::uint32_t how) {
  if (ended_) return;
  try {
    send(Out(how).take());
    wait_for_reply();
  } catch (...) {
    reap();
    throw;
  }
  reap();
}

// The end of the stream tells the writer to stop (after an error it waits for nothing else).
void WriterProcess::reap() {
  if (pid_ < 0) return;
  ended_ = true;
  if (socket_ >= 0) {
    ::close(socket_);
    socket_ = -1;
  }
  int status = 0;
  while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
  }
  pid_ = -1;
}

void WriterProcess::finish() { end(msg::finish); }
void WriterProcess::close() { end(msg::close); }

}  // namespace dem
