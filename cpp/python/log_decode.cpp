// Bulk decoding of a chunk's MCAP Message records for servo_cli.log (the `_core` module).
//
// Two loops over the messages of one channel in a decompressed chunk, each one pass with the
// GIL released, replacing a dozen numpy passes over strided views:
//   - message_heads: checks each Message record (opcode, channel id, length inside the buffer,
//     log_time below 2**63, the MessageIndex time when given) and writes log_time and the
//     payload's offset and length;
//   - decode_fixed_layout: checks each payload (size within the fixed CDR layout plus padding,
//     the plain-CDR encapsulation) and copies the wanted fields into native-order columns,
//     byte-swapping big-endian payloads.
// Neither raises for bad data: each returns (status, index of the first bad message) and the
// Python side (servo_cli/log/reader.py, decode.py) words the error with the file's context.
// Record layout (MCAP spec, Message): opcode u8 | length u64 | channel_id u16 | sequence u32 |
// log_time u64 | publish_time u64 | data; all little-endian.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <cstring>
#include <limits>
#include <tuple>
#include <vector>

#include "log_decode.hpp"

namespace py = pybind11;

namespace servo_cli_core {
namespace {

constexpr std::uint8_t kMessageOpcode = 0x05;
constexpr std::int64_t kHeadSize = 31;        // opcode .. publish_time
constexpr std::uint64_t kContentHead = 22;    // channel_id .. publish_time, inside `length`
constexpr std::int64_t kPrefix = 9;           // opcode + length

template <typename T>
T load_le(const std::uint8_t* p) {
  T v = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<T>(static_cast<T>(p[i]) << (8 * i));
  return v;
}

bool host_is_little_endian() {
  const std::uint16_t one = 1;
  std::uint8_t first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

using Bytes = py::array_t<std::uint8_t, py::array::c_style>;

// Status codes (mirrored in servo_cli/log/reader.py and decode.py).
enum HeadStatus : int { kHeadOk = 0, kOutside = 1, kNotMessage = 2, kBadLength = 3, kTimeTooLarge = 4,
                        kIndexMismatch = 5 };
enum PayloadStatus : int { kPayloadOk = 0, kPayloadSize = 1, kEncapsulation = 2, kPayloadOutside = 3 };

std::tuple<int, py::ssize_t> message_heads(const Bytes& data, const py::array_t<std::int64_t>& offsets,
                                           int channel, const py::object& index_times,
                                           py::array_t<std::int64_t>& log_time,
                                           py::array_t<std::int64_t>& payload_offset,
                                           py::array_t<std::int64_t>& payload_length) {
  const auto off = offsets.unchecked<1>();
  const py::ssize_t n = off.shape(0);
  if (log_time.ndim() != 1 || payload_offset.ndim() != 1 || payload_length.ndim() != 1 ||
      log_time.shape(0) != n || payload_offset.shape(0) != n || payload_length.shape(0) != n)
    throw py::value_error("message_heads: the output arrays must be 1-D with one entry per offset");
  bool have_index = !index_times.is_none();
  py::array_t<std::uint64_t> idx_arr;
  if (have_index) {
    idx_arr = py::array_t<std::uint64_t>::ensure(index_times);
    if (!idx_arr || idx_arr.ndim() != 1 || idx_arr.shape(0) != n)
      throw py::value_error("message_heads: index_times must be a 1-D uint64 array with one entry per offset");
  }
  const std::uint8_t* buf = data.data();
  const std::int64_t size = static_cast<std::int64_t>(data.size());
  auto t = log_time.mutable_unchecked<1>();
  auto po = payload_offset.mutable_unchecked<1>();
  auto pl = payload_length.mutable_unchecked<1>();
  const std::uint64_t time_limit = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
  int status = kHeadOk;
  py::ssize_t at = -1;
  {
    py::gil_scoped_release release;
    const std::uint64_t* idx = nullptr;
    py::ssize_t idx_stride = 0;
    if (have_index) {
      idx = idx_arr.data();
      idx_stride = idx_arr.strides(0) / static_cast<py::ssize_t>(sizeof(std::uint64_t));
    }
    for (py::ssize_t i = 0; i < n; ++i) {
      const std::int64_t o = off(i);
      if (o < 0 || o > size - kHeadSize) { status = kOutside; at = i; break; }
      const std::uint8_t* rec = buf + o;
      if (rec[0] != kMessageOpcode || load_le<std::uint16_t>(rec + 9) != channel) { status = kNotMessage; at = i; break; }
      const std::uint64_t length = load_le<std::uint64_t>(rec + 1);
      if (length < kContentHead || length > static_cast<std::uint64_t>(size - o - kPrefix)) {
        status = kBadLength; at = i; break;
      }
      const std::uint64_t time = load_le<std::uint64_t>(rec + 15);
      if (time > time_limit) { status = kTimeTooLarge; at = i; break; }
      if (idx != nullptr && idx[i * idx_stride] != time) { status = kIndexMismatch; at = i; break; }
      t(i) = static_cast<std::int64_t>(time);
      po(i) = o + kHeadSize;
      pl(i) = static_cast<std::int64_t>(length - kContentHead);
    }
  }
  return {status, at};
}

std::tuple<int, py::ssize_t> decode_fixed_layout(const Bytes& data, const py::array_t<std::int64_t>& offsets,
                                                 const py::array_t<std::int64_t>& lengths, std::int64_t payload_size,
                                                 std::int64_t max_padding, const py::list& fields) {
  const auto off = offsets.unchecked<1>();
  const auto len = lengths.unchecked<1>();
  const py::ssize_t n = off.shape(0);
  if (len.shape(0) != n) throw py::value_error("decode_fixed_layout: offsets and lengths differ in length");
  struct Field {
    std::int64_t at;      // byte offset in the payload (after the 4-byte encapsulation header)
    std::int64_t width;   // item size [bytes]
    std::uint8_t* out;
  };
  std::vector<Field> cols;
  std::vector<py::array> keep;  // the output arrays stay referenced while the GIL is released
  for (const py::handle item : fields) {
    const auto spec = item.cast<py::tuple>();
    if (spec.size() != 2) throw py::value_error("decode_fixed_layout: a field is (byte offset, output array)");
    const auto at = spec[0].cast<std::int64_t>();
    py::array out = spec[1].cast<py::array>();
    if (out.ndim() != 1 || out.shape(0) != n || !(out.flags() & py::array::c_style) || !out.writeable())
      throw py::value_error("decode_fixed_layout: each output must be a writable contiguous 1-D array, one item per message");
    const auto width = static_cast<std::int64_t>(out.itemsize());
    if (at < 0 || width < 1 || width > 16 || 4 + at + width > payload_size)
      throw py::value_error("decode_fixed_layout: a field lies outside the payload layout");
    cols.push_back({at, width, static_cast<std::uint8_t*>(out.mutable_data())});
    keep.push_back(std::move(out));
  }
  const std::uint8_t* buf = data.data();
  const std::int64_t size = static_cast<std::int64_t>(data.size());
  const bool host_le = host_is_little_endian();
  int status = kPayloadOk;
  py::ssize_t bad = -1;
  {
    py::gil_scoped_release release;
    for (py::ssize_t i = 0; i < n; ++i) {
      const std::int64_t o = off(i), l = len(i);
      if (l < payload_size || l > payload_size + max_padding) { status = kPayloadSize; bad = i; break; }
      if (o < 0 || o > size - l) { status = kPayloadOutside; bad = i; break; }
      const std::uint8_t* p = buf + o;
      if (p[0] != 0 || p[1] > 1) { status = kEncapsulation; bad = i; break; }
      const bool swap = (p[1] == 1) != host_le;  // 0x0001 little-endian, 0x0000 big-endian
      for (const Field& c : cols) {
        const std::uint8_t* src = p + 4 + c.at;
        std::uint8_t* dst = c.out + i * c.width;
        if (!swap) {
          switch (c.width) {  // fixed sizes compile to one load and store
            case 8: std::memcpy(dst, src, 8); break;
            case 4: std::memcpy(dst, src, 4); break;
            case 2: std::memcpy(dst, src, 2); break;
            case 1: *dst = *src; break;
            default: std::memcpy(dst, src, static_cast<std::size_t>(c.width));
          }
        } else {
          for (std::int64_t b = 0; b < c.width; ++b) dst[b] = src[c.width - 1 - b];
        }
      }
    }
  }
  return {status, bad};
}

}  // namespace

void register_log_decode(py::module_& m) {
  m.def("message_heads", &message_heads, py::arg("data"), py::arg("offsets"), py::arg("channel"),
        py::arg("index_times"), py::arg("log_time"), py::arg("payload_offset"), py::arg("payload_length"),
        "Checks the Message records at ``offsets`` (int64) in ``data`` (uint8, one chunk's records) "
        "for channel ``channel`` (against ``index_times``, uint64, unless None) and fills ``log_time``, "
        "``payload_offset`` and ``payload_length`` (int64 arrays of the same length). Returns "
        "(status, index): 0 ok; 1 a record runs past the buffer; 2 not a Message on that channel; "
        "3 a bad record length; 4 log_time >= 2**63; 5 the index time differs; index is the first bad message "
        "(-1 when ok).");
  m.def("decode_fixed_layout", &decode_fixed_layout, py::arg("data"), py::arg("offsets"), py::arg("lengths"),
        py::arg("payload_size"), py::arg("max_padding"), py::arg("fields"),
        "Decodes fixed-layout CDR payloads at ``offsets`` with ``lengths`` (int64) in ``data`` (uint8): "
        "``fields`` is a list of (byte offset in the body after the 4-byte encapsulation, output array "
        "of the field's native dtype, one item per payload); big-endian payloads are byte-swapped. "
        "Returns (status, index): 0 ok; 1 a payload size outside [payload_size, payload_size + max_padding]; "
        "2 an encapsulation other than plain CDR (0x0000, 0x0001); 3 a payload past the buffer.");
}

}  // namespace servo_cli_core
