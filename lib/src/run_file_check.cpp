// Reading a run file back whole (run_file_check.hpp), with the HDF5 1.10 C API.
//
// HDF5 verifies a chunk's Fletcher32 checksum when it reads the chunk, and the metadata
// checksums of the 1.8 file format (object headers, group heaps and B-trees) when it reads
// those; it never reads what nobody asks for. So the check asks for everything, walking
// the groups in name order: every object's header in full, every attribute, every
// dataset's chunk index (which has no checksum; check_chunk_index) and its data whole.
// What stays unchecked: the variable-length strings in the global heap (docs/output.md).
#include "dem/io/run_file_check.hpp"
#include "hdf5_handle.hpp"

#include <hdf5.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace dem {
namespace {

using Handle = Hdf5Handle;

// The first object that failed, and why.
struct Failure {
  std::string object;
  std::string reason;
};

herr_t collect_descriptions(unsigned /*n*/, const H5E_error2_t* e, void* data) {
  auto* descriptions = static_cast<std::vector<std::string>*>(data);
  descriptions->push_back(std::string(e->func_name != nullptr ? e->func_name : "?") + ": " +
                          (e->desc != nullptr ? e->desc : ""));
  return 0;
}

// Why the last HDF5 call failed, in words: the checksum cases by name, otherwise the
// innermost entry of the error stack (the root cause). Clears the stack.
std::string hdf5_reason(const std::string& doing) {
  std::vector<std::string> stack;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, &collect_descriptions, &stack);
  H5Eclear2(H5E_DEFAULT);
  for (const std::string& entry : stack)
    if (entry.find("Fletcher32") != std::string::npos) return "checksum mismatch (the raw data is damaged)";
  for (const std::string& entry : stack)
    if (entry.find("checksum") != std::string::npos)
      return "metadata checksum mismatch (the HDF5 structure is damaged: " + entry + ")";
  return doing + " failed (" + (stack.empty() ? std::string("no HDF5 error reported") : stack.back()) + ")";
}

[[noreturn]] void fail(const std::string& object, const std::string& doing) {
  throw Failure{object, hdf5_reason(doing)};
}

hid_t checked(hid_t id, const std::string& object, const std::string& doing) {
  if (id < 0) fail(object, doing);
  return id;
}

// Reads `elements` values of `file_type` through `read` (H5Aread or H5Dread with a memory
// type), into a buffer thrown away; variable-length strings are freed again.
void read_values(hid_t file_type, hssize_t elements, const std::function<herr_t(hid_t, void*)>& read,
                 const std::string& object, const std::string& doing) {
  if (elements <= 0) return;
  const auto n = static_cast<std::size_t>(elements);
  const H5T_class_t type_class = H5Tget_class(file_type);
  if (type_class == H5T_VLEN || type_class == H5T_REFERENCE) return;  // dem writes neither
  if (type_class == H5T_STRING && H5Tis_variable_str(file_type) > 0) {
    Handle type(checked(H5Tcopy(file_type), object, "H5Tcopy"), H5Tclose);
    std::vector<char*> strings(n, nullptr);
    if (read(type.get(), strings.data()) < 0) fail(object, doing);
    for (char* s : strings) H5free_memory(s);
    return;
  }
  Handle native(checked(H5Tget_native_type(file_type, H5T_DIR_ASCEND), object, "H5Tget_native_type"), H5Tclose);
  std::vector<unsigned char> bytes(n * H5Tget_size(native.get()));
  if (read(native.get(), bytes.data()) < 0) fail(object, doing);
}

struct AttributeVisit {
  std::string owner;  // full path of the object, "/" for the root
  RunFileContents* contents;
  std::optional<Failure> failure;
};

herr_t read_attribute(hid_t object, const char* name, const H5A_info_t* /*info*/, void* data) {
  auto* visit = static_cast<AttributeVisit*>(data);
  const std::string what = (visit->owner == "/" ? "/" : visit->owner + "/") + "@" + name;
  try {
    Handle attr(checked(H5Aopen(object, name, H5P_DEFAULT), what, "opening the attribute"), H5Aclose);
    Handle type(checked(H5Aget_type(attr.get()), what, "H5Aget_type"), H5Tclose);
    Handle space(checked(H5Aget_space(attr.get()), what, "H5Aget_space"), H5Sclose);
    read_values(type.get(), H5Sget_simple_extent_npoints(space.get()),
                [&](hid_t mem_type, void* buffer) { return H5Aread(attr.get(), mem_type, buffer); }, what,
                "reading the attribute");
    ++visit->contents->attributes;
    return 0;
  } catch (const Failure& f) {
    visit->failure = f;
    return -1;  // stops the iteration
  }
}

// Reads every attribute of `object` (full path `where`).
void read_attributes(hid_t object, const std::string& where, RunFileContents& contents) {
  AttributeVisit visit{where, &contents, std::nullopt};
  hsize_t index = 0;
  const herr_t status = H5Aiterate2(object, H5_INDEX_NAME, H5_ITER_INC, &index, &read_attribute, &visit);
  if (visit.failure) throw *visit.failure;
  if (status < 0) fail(where, "listing its attributes");
}

// The object's header and the storage of its links and attributes in full (H5O_INFO_ALL
// sizes the heaps and B-trees of a group's or an object's dense storage, which reading
// the links and attributes by name alone does not touch: tried, a damaged block of /series
// that h5py's visititems tripped over and the name lookups did not).
void read_object_info(hid_t object, const std::string& where) {
  H5O_info_t info{};
  if (H5Oget_info2(object, &info, H5O_INFO_ALL) < 0) fail(where, "reading its object header");
}

bool has_fletcher32(hid_t dcpl) {
  if (H5Pget_layout(dcpl) != H5D_CHUNKED) return false;
  const int filters = H5Pget_nfilters(dcpl);
  for (int k = 0; k < filters; ++k) {
    unsigned flags = 0;
    std::size_t values = 0;
    unsigned filter_config = 0;
    if (H5Pget_filter2(dcpl, static_cast<unsigned>(k), &flags, &values, nullptr, 0, nullptr, &filter_config) ==
        H5Z_FILTER_FLETCHER32)
      return true;
  }
  return false;
}

[[noreturn]] void damaged_index(const std::string& where, const std::string& what) {
  throw Failure{where, "the chunk index is damaged (" + what + ")"};
}

// The chunk index (a version 1 B-tree) has no checksum. A damaged entry can point a chunk
// elsewhere, or give it a wrong position in the dataset, so that the dataset reads without
// an error but holds fill values (zeros) there: tried, a 16-byte overwrite of a B-tree node
// of /series/bond_count. dem writes every chunk of a dataset's extent, so the index must
// list exactly those, each once, inside the file.
void check_chunk_index(hid_t ds, hid_t dcpl, hid_t space, const std::string& where, std::uint64_t file_bytes) {
  const int rank = H5Sget_simple_extent_ndims(space);
  if (rank < 1 || H5Pget_layout(dcpl) != H5D_CHUNKED) return;
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank)), chunk(static_cast<std::size_t>(rank));
  if (H5Sget_simple_extent_dims(space, dims.data(), nullptr) < 0) fail(where, "H5Sget_simple_extent_dims");
  if (H5Pget_chunk(dcpl, rank, chunk.data()) != rank) fail(where, "H5Pget_chunk");
  hsize_t expected = 1;
  for (int k = 0; k < rank; ++k) {
    if (chunk[k] == 0) damaged_index(where, "a chunk dimension is 0");
    expected *= (dims[k] + chunk[k] - 1) / chunk[k];
  }
  hsize_t stored = 0;
  if (H5Dget_num_chunks(ds, space, &stored) < 0) fail(where, "counting its chunks");
  if (stored != expected)
    damaged_index(where, std::to_string(stored) + " chunks listed, " + std::to_string(expected) +
                             " in its extent: the others would read as zeros");
  std::vector<std::vector<hsize_t>> seen;
  std::vector<hsize_t> offset(static_cast<std::size_t>(rank));
  for (hsize_t k = 0; k < stored; ++k) {
    unsigned filter_mask = 0;
    haddr_t address = 0;
    hsize_t size = 0;
    if (H5Dget_chunk_info(ds, space, k, offset.data(), &filter_mask, &address, &size) < 0)
      fail(where, "reading its chunk index");
    for (int d = 0; d < rank; ++d)
      if (offset[d] % chunk[d] != 0 || offset[d] >= dims[d])
        damaged_index(where, "a chunk at an offset outside the dataset or between chunks");
    if (address == HADDR_UNDEF || address > file_bytes || size > file_bytes - address)
      damaged_index(where, "a chunk past the end of the file");
    seen.push_back(offset);
  }
  std::sort(seen.begin(), seen.end());
  if (std::adjacent_find(seen.begin(), seen.end()) != seen.end()) damaged_index(where, "a chunk listed twice");
}

void read_dataset(hid_t ds, const std::string& where, RunFileContents& contents, std::uint64_t file_bytes) {
  read_object_info(ds, where);
  read_attributes(ds, where, contents);
  Handle type(checked(H5Dget_type(ds), where, "H5Dget_type"), H5Tclose);
  Handle space(checked(H5Dget_space(ds), where, "H5Dget_space"), H5Sclose);
  Handle dcpl(checked(H5Dget_create_plist(ds), where, "H5Dget_create_plist"), H5Pclose);
  const hssize_t elements = H5Sget_simple_extent_npoints(space.get());
  if (elements < 0) fail(where, "H5Sget_simple_extent_npoints");
  check_chunk_index(ds, dcpl.get(), space.get(), where, file_bytes);
  read_values(type.get(), elements,
              [&](hid_t mem_type, void* buffer) { return H5Dread(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer); },
              where, "reading the data");
  ++contents.datasets;
  if (elements > 0) {
    ++contents.with_data;
    if (has_fletcher32(dcpl.get())) ++contents.checksummed;
  }
  contents.bytes += H5Dget_storage_size(ds);
}

// Names of the links of a group, in name order.
std::vector<std::string> link_names(hid_t group, const std::string& where) {
  H5G_info_t info{};
  if (H5Gget_info(group, &info) < 0) fail(where, "reading the group");
  std::vector<std::string> names;
  for (hsize_t k = 0; k < info.nlinks; ++k) {
    const ssize_t length = H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, k, nullptr, 0, H5P_DEFAULT);
    if (length < 0) fail(where, "listing the group");
    std::string name(static_cast<std::size_t>(length) + 1, '\0');
    if (H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, k, name.data(), name.size(), H5P_DEFAULT) < 0)
      fail(where, "listing the group");
    name.resize(static_cast<std::size_t>(length));
    names.push_back(std::move(name));
  }
  return names;
}

// Reads group `group` (full path `where`) and everything below it. `reading` is told the
// path of each object before it is read.
void read_group(hid_t group, const std::string& where, RunFileContents& contents, std::uint64_t file_bytes,
                const std::function<void(const std::string&)>& reading) {
  read_object_info(group, where);
  read_attributes(group, where, contents);
  for (const std::string& name : link_names(group, where)) {
    const std::string what = (where == "/" ? "/" : where + "/") + name;
    reading(what);
    Handle object(checked(H5Oopen(group, name.c_str(), H5P_DEFAULT), what, "opening it"), H5Oclose);
    switch (H5Iget_type(object.get())) {
      case H5I_GROUP:
        read_group(object.get(), what, contents, file_bytes, reading);
        break;
      case H5I_DATASET:
        read_dataset(object.get(), what, contents, file_bytes);
        break;
      default:  // a named datatype: dem writes none, and it holds no data
        read_object_info(object.get(), what);
        read_attributes(object.get(), what, contents);
        break;
    }
  }
}

RunFileCheck check(const std::string& path, const std::function<void(const std::string&)>& reading) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // failures are reported, not printed
  RunFileCheck result;
  auto not_a_run_file = [&](const std::string& reason) {
    result.problem = RunFileProblem{RunFileProblem::Kind::not_a_run_file, "", reason};
    return result;
  };
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return not_a_run_file("no such file");
  if (!std::filesystem::is_regular_file(path, ec)) return not_a_run_file("not a regular file");
  try {
    const htri_t is_hdf5 = H5Fis_hdf5(path.c_str());
    if (is_hdf5 == 0) return not_a_run_file("not an HDF5 file");
    if (is_hdf5 < 0) fail("", "opening the file");
    Handle file(checked(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), "", "opening the file"), H5Fclose);
    Handle root(checked(H5Gopen2(file.get(), "/", H5P_DEFAULT), "/", "opening the root group"), H5Gclose);
    for (const char* attribute : {"scene", "version", "complete"}) {
      const htri_t exists = H5Aexists(root.get(), attribute);
      if (exists < 0) fail("/", "reading the root attributes");
      if (exists == 0) return not_a_run_file(std::string("not a dem run file (no root attribute '") + attribute + "')");
    }
    for (const char* group : {"series", "events"}) {
      const htri_t exists = H5Lexists(root.get(), group, H5P_DEFAULT);
      if (exists < 0) fail("/", "reading the root group");
      if (exists == 0) return not_a_run_file(std::string("not a dem run file (no group /") + group + ")");
    }
    read_group(root.get(), "/", result.contents, std::filesystem::file_size(path, ec), reading);
    Handle complete(checked(H5Aopen(root.get(), "complete", H5P_DEFAULT), "/@complete", "opening it"), H5Aclose);
    if (H5Aread(complete.get(), H5T_NATIVE_INT, &result.contents.complete) < 0) fail("/@complete", "reading it");
  } catch (const Failure& f) {
    result.problem = RunFileProblem{RunFileProblem::Kind::damaged, f.object, f.reason};
  }
  return result;
}

// The child's report on the pipe, one line each: "> object" before reading an object, then
// "= datasets with_data checksummed attributes bytes complete" or "! kind\tobject\treason".
void write_line(int fd, const std::string& line) {
  const std::string text = line + "\n";
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    done += static_cast<std::size_t>(n);
  }
}

[[noreturn]] void child_main(int fd, const std::string& path) {
  const RunFileCheck result = check(path, [&](const std::string& object) { write_line(fd, "> " + object); });
  if (result.problem) {
    const RunFileProblem& p = *result.problem;
    write_line(fd, "! " + std::to_string(static_cast<int>(p.kind)) + "\t" + p.object + "\t" + p.reason);
  } else {
    const RunFileContents& c = result.contents;
    write_line(fd, "= " + std::to_string(c.datasets) + " " + std::to_string(c.with_data) + " " +
                       std::to_string(c.checksummed) + " " + std::to_string(c.attributes) + " " +
                       std::to_string(c.bytes) + " " + std::to_string(c.complete));
  }
  std::_Exit(0);  // no atexit handlers: HDF5's own can crash on a damaged file
}

// Reads the child's report (above) up to the end of the pipe.
RunFileCheck parse_report(const std::string& report, int wait_status) {
  RunFileCheck result;
  std::string last_object;
  std::size_t start = 0;
  while (start < report.size()) {
    std::size_t end = report.find('\n', start);
    if (end == std::string::npos) end = report.size();
    const std::string line = report.substr(start, end - start);
    start = end + 1;
    if (line.rfind("> ", 0) == 0) {
      last_object = line.substr(2);
    } else if (line.rfind("! ", 0) == 0) {
      const std::size_t tab1 = line.find('\t');
      const std::size_t tab2 = line.find('\t', tab1 + 1);
      RunFileProblem p;
      p.kind = line.compare(2, 1, "0") == 0 ? RunFileProblem::Kind::not_a_run_file : RunFileProblem::Kind::damaged;
      p.object = line.substr(tab1 + 1, tab2 - tab1 - 1);
      p.reason = line.substr(tab2 + 1);
      result.problem = p;
      return result;
    } else if (line.rfind("= ", 0) == 0) {
      RunFileContents& c = result.contents;
      unsigned long long datasets = 0, with_data = 0, checksummed = 0, attributes = 0, bytes = 0;
      if (std::sscanf(line.c_str() + 2, "%llu %llu %llu %llu %llu %d", &datasets, &with_data, &checksummed,
                      &attributes, &bytes, &c.complete) == 6) {
        c.datasets = datasets;
        c.with_data = with_data;
        c.checksummed = checksummed;
        c.attributes = attributes;
        c.bytes = bytes;
        return result;
      }
    }
  }
  std::string reason = "reading it stopped without a report";
  if (WIFSIGNALED(wait_status)) reason = "reading it crashed HDF5 (signal " + std::to_string(WTERMSIG(wait_status)) + ")";
  result.problem = RunFileProblem{RunFileProblem::Kind::damaged, last_object, reason};
  return result;
}

}  // namespace

RunFileCheck check_run_file(const std::string& path) {
  return check(path, [](const std::string&) {});
}

RunFileCheck check_run_file_in_child(const std::string& path) {
  auto could_not = [](const std::string& what) {
    RunFileCheck result;
    result.problem = RunFileProblem{RunFileProblem::Kind::damaged, "",
                                    "it could not be checked (" + what + ": " + std::strerror(errno) + ")"};
    return result;
  };
  int fds[2];
  if (::pipe(fds) != 0) return could_not("pipe");
  std::fflush(nullptr);  // nothing buffered is written twice
  const pid_t child = ::fork();
  if (child < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    return could_not("fork");
  }
  if (child == 0) {
    ::close(fds[0]);
    child_main(fds[1], path);
  }
  ::close(fds[1]);
  std::string report;
  char buffer[4096];
  ssize_t n = 0;
  while ((n = ::read(fds[0], buffer, sizeof buffer)) > 0 || (n < 0 && errno == EINTR))
    if (n > 0) report.append(buffer, static_cast<std::size_t>(n));
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(child, &status, 0) < 0)
    if (errno != EINTR) return could_not("waitpid");
  return parse_report(report, status);
}

}  // namespace dem
