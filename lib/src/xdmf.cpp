// The XDMF 3 text of a run's snapshots (dem/io/xdmf.hpp). The layout ParaView 5.11 reads
// with each of its XDMF readers (Xdmf3ReaderS, Xdmf3ReaderT, XDMFReader), as tested by
// tests/pv_check_xdmf.py:
// - the Polyvertex topology lists its vertices (the snapshot's `id` dataset): without the
//   list, the XDMF 3 readers make no cells and ParaView draws nothing in Surface mode;
// - a step without bonds has a Polyline topology with NumberOfElements="0" and no DataItem
//   (a 0 x 2 DataItem makes the XDMF 2 reader fail, and leaving the grid out makes the
//   readers show another step's bonds).
#include "dem/io/xdmf.hpp"

#include "dem/io/run_writer.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fmt/format.h>
#include <stdexcept>

namespace dem {
namespace {

std::string xml_escaped(const std::string& text) {
  std::string out;
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

// A DataItem naming one HDF5 dataset. `dims` as XDMF writes them ("4129 3").
std::string data_item(const std::string& dims, const char* number_type, int precision, const std::string& dataset) {
  return fmt::format(R"(<DataItem Dimensions="{}" NumberType="{}" Precision="{}" Format="HDF">{}</DataItem>)", dims,
                     number_type, precision, dataset);
}

std::string attribute(const char* name, const char* kind, const std::string& item) {
  return fmt::format("        <Attribute Name=\"{}\" AttributeType=\"{}\" Center=\"Node\">\n          {}\n"
                     "        </Attribute>\n",
                     name, kind, item);
}

std::string step_text(const std::string& file, std::uint64_t n, const SnapshotEntry& s) {
  const std::string at = xml_escaped(file) + ":/snapshots/" + s.name + "/";
  const std::string nn = std::to_string(n);
  const std::string geometry = "        <Geometry GeometryType=\"XYZ\">\n          " +
                               data_item(nn + " 3", "Float", 8, at + "position") + "\n        </Geometry>\n";
  std::string text = fmt::format("    <Grid Name=\"snapshot {}\" GridType=\"Collection\" CollectionType=\"Spatial\">\n"
                                 "      <Time Value=\"{:.17g}\"/>\n"
                                 "      <Grid Name=\"particles\" GridType=\"Uniform\">\n",
                                 s.name, s.t_s);
  if (s.full)
    text += fmt::format("        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\" NodesPerElement=\"1\">\n"
                        "          {}\n        </Topology>\n",
                        n, data_item(nn, "UInt", 4, at + "id"));
  else
    text += fmt::format("        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\" NodesPerElement=\"1\"/>\n", n);
  // The bond grid carries the same point arrays (the same datasets): a filter on them, such
  // as a threshold on type, then selects particles and bonds alike.
  std::string attributes = attribute("velocity", "Vector", data_item(nn + " 3", "Float", 8, at + "velocity"));
  attributes += attribute("type", "Scalar", data_item(nn, "Int", 4, at + "type"));
  if (s.full) {
    attributes += attribute("diameter", "Scalar", data_item(nn, "Float", 8, at + "diameter"));
    attributes += attribute("kinetic_energy", "Scalar", data_item(nn, "Float", 8, at + "kinetic_energy"));
    attributes += attribute("bond_count", "Scalar", data_item(nn, "Int", 4, at + "bond_count"));
  }
  if (s.angular_velocity)
    attributes +=
        attribute("angular_velocity", "Vector", data_item(nn + " 3", "Float", 8, at + "angular_velocity"));
  text += geometry + attributes;
  text += "      </Grid>\n";
  if (s.full) {
    text += "      <Grid Name=\"bonds\" GridType=\"Uniform\">\n";
    if (s.bond_rows > 0)
      text += fmt::format("        <Topology TopologyType=\"Polyline\" NumberOfElements=\"{}\" NodesPerElement=\"2\">\n"
                          "          {}\n        </Topology>\n",
                          s.bond_rows, data_item(fmt::format("{} 2", s.bond_rows), "UInt", 4, at + "bonds"));
    else
      text += "        <Topology TopologyType=\"Polyline\" NumberOfElements=\"0\" NodesPerElement=\"2\"/>\n";
    text += geometry + attributes;
    text += "      </Grid>\n";
  }
  text += "    </Grid>\n";
  return text;
}

}  // namespace

std::string xdmf_text(const std::string& h5_reference, const SnapshotIndex& snapshots) {
  std::string text =
      "<?xml version=\"1.0\" ?>\n"
      "<!-- Written by dem: the snapshots of " + xml_escaped(h5_reference) +
      " (docs/visualisation.md). Open this file in ParaView. -->\n"
      "<Xdmf Version=\"3.0\">\n"
      "  <Domain>\n"
      "  <Grid Name=\"run\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (const SnapshotEntry& s : snapshots.entries) text += step_text(h5_reference, snapshots.n_particles, s);
  text += "  </Grid>\n  </Domain>\n</Xdmf>\n";
  return text;
}

std::string xdmf_path_for(const std::string& h5_path) {
  return std::filesystem::path(h5_path).replace_extension(".xdmf").string();
}

void write_file_atomically(const std::string& path, const std::string& text) {
  const std::string temporary = path + ".tmp";
  // A full disk is reported as such (OutOfSpaceError): the run file stays resumable.
  auto fail = [&](const char* what) {
    const int error = errno;
    ::unlink(temporary.c_str());
    const std::string message = "cannot write " + path + ": " + what + ": " + std::strerror(error);
    if (error == ENOSPC || error == EDQUOT || error == EFBIG) throw OutOfSpaceError(message);
    throw std::runtime_error(message);
  };
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail("open");
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      ::close(fd);
      fail("write");
    }
    done += static_cast<std::size_t>(n);
  }
  // Synced before the rename: after a crash the name holds the old text or the new, whole.
  if (::fsync(fd) != 0) {
    ::close(fd);
    fail("fsync");
  }
  if (::close(fd) != 0) fail("close");
  if (std::rename(temporary.c_str(), path.c_str()) != 0) fail("rename");
}

}  // namespace dem

namespace dem {

XdmfSidecar::XdmfSidecar(const std::string& h5_path, std::uint64_t n_particles) : h5_path_(h5_path) {
  snapshots_.n_particles = n_particles;
  std::error_code ec;
  std::filesystem::remove(xdmf_path_for(h5_path_), ec);  // it would name another run's snapshots
}

XdmfSidecar::XdmfSidecar(const std::string& h5_path, const SnapshotIndex& kept) : h5_path_(h5_path), snapshots_(kept) {}

void XdmfSidecar::write() const {
  const std::string path = xdmf_path_for(h5_path_);
  if (snapshots_.entries.empty()) {
    std::error_code ec;
    std::filesystem::remove(path, ec);
    return;
  }
  write_file_atomically(path, xdmf_text(std::filesystem::path(h5_path_).filename().string(), snapshots_));
}

void XdmfSidecar::add(SnapshotEntry entry) {
  snapshots_.entries.push_back(std::move(entry));
  write();
}

}  // namespace dem
