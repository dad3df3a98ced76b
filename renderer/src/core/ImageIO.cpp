#include "epivol/ImageIO.h"

#include <fcntl.h>
#include <stb_image.h>
#include <stb_image_write.h>
#include <unistd.h>

#include <IexBaseExc.h>
#include <ImfChannelList.h>
#include <ImfDoubleAttribute.h>
#include <ImfIntAttribute.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <half.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <string>

#include "epivol/Error.h"
#include "epivol/QuiltMetadata.h"

namespace epivol {
namespace {

// The largest image accepted; 16384 x 16384 covers every quilt a Looking Glass display takes,
// and a corrupt header claiming more is refused outright.
constexpr std::int64_t kMaxPixels = std::int64_t{1} << 28;

std::size_t pixelCount(int width, int height) {
  return static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
}

void requireShape(const char* function, int width, int height, std::size_t rgbaSize) {
  if (width < 0 || height < 0 || std::int64_t{width} * height > kMaxPixels)
    throw Error(std::string(function) + ": bad image size " + std::to_string(width) + "x" +
                std::to_string(height));
  if (rgbaSize != pixelCount(width, height) * 4)
    throw Error(std::string(function) + ": pixel buffer holds " + std::to_string(rgbaSize) +
                " values, expected " + std::to_string(pixelCount(width, height) * 4));
}

// The file formats cannot hold an image without pixels.
void requireNonEmpty(const char* function, int width, int height) {
  if (width == 0 || height == 0)
    throw Error(std::string(function) + ": image is empty (" + std::to_string(width) + "x" +
                std::to_string(height) + ")");
}

double encodeSrgb(double linear) {
  if (!(linear > 0)) return 0;  // also maps NaN to black
  if (linear >= 1) return 1;
  return linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1 / 2.4) - 0.055;
}

double decodeSrgb(double encoded) {
  return encoded <= 0.04045 ? encoded / 12.92 : std::pow((encoded + 0.055) / 1.055, 2.4);
}

std::uint8_t quantize(double unit) { return static_cast<std::uint8_t>(std::lround(unit * 255)); }

double clampUnit(double v) { return v > 0 ? std::min(v, 1.0) : 0.0; }  // NaN -> 0

const std::array<float, 256>& srgbToLinearTable() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) t[i] = static_cast<float>(decodeSrgb(i / 255.0));
    return t;
  }();
  return table;
}

// OpenEXR reads and writes through these streams, so EXR bytes never touch the file system
// except through writeFileAtomic.
class ByteOStream final : public Imf::OStream {
 public:
  ByteOStream() : Imf::OStream("<memory>") {}

  void write(const char c[], int n) override {
    const std::size_t end = pos_ + static_cast<std::size_t>(n);
    if (end > bytes_.size()) bytes_.resize(end);
    std::memcpy(bytes_.data() + pos_, c, static_cast<std::size_t>(n));
    pos_ = end;
  }
  std::uint64_t tellp() override { return pos_; }
  // OpenEXR seeks back to fill in the line offset table, and never past what it wrote.
  void seekp(std::uint64_t pos) override { pos_ = static_cast<std::size_t>(pos); }

  Bytes take() { return std::move(bytes_); }

 private:
  Bytes bytes_;
  std::size_t pos_ = 0;
};

class ByteIStream final : public Imf::IStream {
 public:
  explicit ByteIStream(std::span<const std::uint8_t> bytes)
      : Imf::IStream("<memory>"), bytes_(bytes) {}

  bool read(char c[], int n) override {
    if (n < 0 || static_cast<std::size_t>(n) > bytes_.size() - pos_)
      // Iex exceptions are what OpenEXR expects from a stream (it handles them when probing
      // incomplete files); decodeExr turns them into epivol::Error.
      throw Iex::InputExc("unexpected end of data at byte " + std::to_string(pos_));
    std::memcpy(c, bytes_.data() + pos_, static_cast<std::size_t>(n));
    pos_ += static_cast<std::size_t>(n);
    return pos_ < bytes_.size();
  }
  std::uint64_t tellg() override { return pos_; }
  void seekg(std::uint64_t pos) override {
    // A seek past the end (corrupt offset table) is clamped so that the next read reports it.
    pos_ = static_cast<std::size_t>(std::min<std::uint64_t>(pos, bytes_.size()));
  }

 private:
  std::span<const std::uint8_t> bytes_;
  std::size_t pos_ = 0;
};

void appendToBytes(void* context, void* data, int size) {
  auto* out = static_cast<Bytes*>(context);
  const auto* p = static_cast<const std::uint8_t*>(data);
  out->insert(out->end(), p, p + size);
}

std::string lowerExtension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

[[noreturn]] void unsupportedExtension(const char* function, const std::filesystem::path& path) {
  const std::string ext = path.extension().string();
  throw Error(std::string(function) + ": unsupported extension '" + (ext.empty() ? "(none)" : ext) +
              "' in " + path.string() + " (use .png or .exr)");
}

// Returns 0 or the errno of the failed write.
int writeAll(int fd, std::span<const std::uint8_t> bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    done += static_cast<std::size_t>(n);
  }
  return 0;
}

std::string systemError(const std::string& what, const std::filesystem::path& path, int err) {
  return what + " " + path.string() + ": " + std::strerror(err);
}

// The quilt's metadata as EXR attributes named as the sidecar's JSON paths, so one name serves
// both (QuiltMetadata.h).
constexpr const char* kViewX = "quilt_settings.viewX";
constexpr const char* kViewY = "quilt_settings.viewY";
constexpr const char* kViewTotal = "quilt_settings.viewTotal";
constexpr const char* kAspect = "quilt_settings.aspect";
constexpr const char* kInvertViews = "quilt_settings.invertViews";
constexpr const char* kFocus = "focus";
constexpr const char* kZoom = "zoom";

void addQuiltAttributes(Imf::Header& header, const QuiltMetadata& q) {
  header.insert(kViewX, Imf::IntAttribute(q.viewX));
  header.insert(kViewY, Imf::IntAttribute(q.viewY));
  header.insert(kViewTotal, Imf::IntAttribute(q.viewTotal));
  header.insert(kAspect, Imf::DoubleAttribute(q.aspect));
  header.insert(kInvertViews, Imf::IntAttribute(q.invertViews ? 1 : 0));
  header.insert(kFocus, Imf::DoubleAttribute(q.focus));
  header.insert(kZoom, Imf::DoubleAttribute(q.zoom));
}

// nullopt when the grid attributes are absent; the others fall back to their defaults.
std::optional<QuiltMetadata> quiltAttributes(const Imf::Header& header) {
  const auto* x = header.findTypedAttribute<Imf::IntAttribute>(kViewX);
  const auto* y = header.findTypedAttribute<Imf::IntAttribute>(kViewY);
  if (!x || !y) return std::nullopt;
  QuiltMetadata q;
  q.viewX = x->value();
  q.viewY = y->value();
  const auto* total = header.findTypedAttribute<Imf::IntAttribute>(kViewTotal);
  q.viewTotal = total ? total->value() : q.viewX * q.viewY;
  if (const auto* a = header.findTypedAttribute<Imf::DoubleAttribute>(kAspect)) q.aspect = a->value();
  if (const auto* inv = header.findTypedAttribute<Imf::IntAttribute>(kInvertViews))
    q.invertViews = inv->value() != 0;
  if (const auto* f = header.findTypedAttribute<Imf::DoubleAttribute>(kFocus)) q.focus = f->value();
  if (const auto* z = header.findTypedAttribute<Imf::DoubleAttribute>(kZoom)) q.zoom = z->value();
  return q;
}

}  // namespace

Image8 toSrgb8(const ImageF& linear) {
  requireShape("toSrgb8", linear.width, linear.height, linear.rgba.size());
  Image8 out;
  out.width = linear.width;
  out.height = linear.height;
  out.rgba.resize(linear.rgba.size());
  for (std::size_t i = 0; i < linear.rgba.size(); i += 4) {
    for (std::size_t c = 0; c < 3; ++c) out.rgba[i + c] = quantize(encodeSrgb(linear.rgba[i + c]));
    out.rgba[i + 3] = quantize(clampUnit(linear.rgba[i + 3]));
  }
  return out;
}

ImageF fromSrgb8(const Image8& srgb) {
  requireShape("fromSrgb8", srgb.width, srgb.height, srgb.rgba.size());
  const auto& table = srgbToLinearTable();
  ImageF out;
  out.width = srgb.width;
  out.height = srgb.height;
  out.rgba.resize(srgb.rgba.size());
  for (std::size_t i = 0; i < srgb.rgba.size(); i += 4) {
    for (std::size_t c = 0; c < 3; ++c) out.rgba[i + c] = table[srgb.rgba[i + c]];
    out.rgba[i + 3] = srgb.rgba[i + 3] / 255.0f;
  }
  return out;
}

Bytes encodePng(const Image8& image) {
  requireShape("encodePng", image.width, image.height, image.rgba.size());
  requireNonEmpty("encodePng", image.width, image.height);
  Bytes out;
  if (!stbi_write_png_to_func(appendToBytes, &out, image.width, image.height, 4, image.rgba.data(),
                              image.width * 4))
    throw Error("encodePng: stb_image_write failed for a " + std::to_string(image.width) + "x" +
                std::to_string(image.height) + " image");
  return out;
}

Image8 decodePng(std::span<const std::uint8_t> bytes) {
  if (bytes.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw Error("PNG: data too large (" + std::to_string(bytes.size()) + " bytes)");
  int width = 0, height = 0, channels = 0;
  // Check the header first so a huge declared size is refused before stb allocates for it.
  if (!stbi_info_from_memory(bytes.data(), static_cast<int>(bytes.size()), &width, &height,
                             &channels))
    throw Error(std::string("PNG: cannot decode: ") + stbi_failure_reason());
  if (std::int64_t{width} * height > kMaxPixels)
    throw Error("PNG: image too large (" + std::to_string(width) + "x" + std::to_string(height) +
                ")");
  stbi_uc* pixels = stbi_load_from_memory(bytes.data(), static_cast<int>(bytes.size()), &width,
                                          &height, &channels, 4);
  if (!pixels) throw Error(std::string("PNG: cannot decode: ") + stbi_failure_reason());
  Image8 out;
  out.width = width;
  out.height = height;
  out.rgba.assign(pixels, pixels + pixelCount(width, height) * 4);
  stbi_image_free(pixels);
  return out;
}

namespace {
Bytes encodeExrWith(const ImageF& image, bool withDepth, const QuiltMetadata* quilt);
}

Bytes encodeExr(const ImageF& image, bool withDepth) {
  return encodeExrWith(image, withDepth, nullptr);
}

Bytes encodeExr(const ImageF& image, bool withDepth, const QuiltMetadata& quilt) {
  return encodeExrWith(image, withDepth, &quilt);
}

namespace {
Bytes encodeExrWith(const ImageF& image, bool withDepth, const QuiltMetadata* quilt) {
  requireShape("encodeExr", image.width, image.height, image.rgba.size());
  requireNonEmpty("encodeExr", image.width, image.height);
  const bool depth = withDepth && image.hasDepth();
  if (depth && image.depth.size() != pixelCount(image.width, image.height))
    throw Error("encodeExr: depth plane holds " + std::to_string(image.depth.size()) +
                " values, expected " + std::to_string(pixelCount(image.width, image.height)));

  std::vector<half> halves(image.rgba.size());
  std::transform(image.rgba.begin(), image.rgba.end(), halves.begin(),
                 [](float v) { return half(v); });

  Imf::Header header(image.width, image.height);
  header.compression() = Imf::ZIP_COMPRESSION;
  if (quilt) addQuiltAttributes(header, *quilt);
  Imf::FrameBuffer frame;
  const std::size_t pixelStride = 4 * sizeof(half);
  const std::size_t rowStride = pixelStride * static_cast<std::size_t>(image.width);
  const char* names[] = {"R", "G", "B", "A"};
  for (std::size_t c = 0; c < 4; ++c) {
    header.channels().insert(names[c], Imf::Channel(Imf::HALF));
    frame.insert(names[c], Imf::Slice(Imf::HALF, reinterpret_cast<char*>(halves.data() + c),
                                      pixelStride, rowStride));
  }
  if (depth) {
    // Depth stays 32-bit: half would quantise far distances to steps of metres.
    header.channels().insert("Z", Imf::Channel(Imf::FLOAT));
    frame.insert(
        "Z", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(const_cast<float*>(image.depth.data())),
                        sizeof(float), sizeof(float) * image.width));
  }

  ByteOStream stream;
  try {
    Imf::OutputFile file(stream, header);
    file.setFrameBuffer(frame);
    file.writePixels(image.height);
  } catch (const std::exception& e) {
    throw Error(std::string("encodeExr: ") + e.what());
  }
  return stream.take();
}
}  // namespace

std::optional<QuiltMetadata> readExrQuiltMetadata(std::span<const std::uint8_t> bytes) {
  ByteIStream stream(bytes);
  try {
    Imf::InputFile file(stream);
    return quiltAttributes(file.header());
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(std::string("EXR: ") + e.what(), ErrorKind::BadInput);
  }
}

ImageF decodeExr(std::span<const std::uint8_t> bytes) {
  ByteIStream stream(bytes);
  try {
    Imf::InputFile file(stream);
    const Imath::Box2i window = file.header().dataWindow();
    const std::int64_t width = std::int64_t{window.max.x} - window.min.x + 1;
    const std::int64_t height = std::int64_t{window.max.y} - window.min.y + 1;
    if (width <= 0 || height <= 0 || width * height > kMaxPixels)
      throw Error("EXR: bad data window " + std::to_string(width) + "x" + std::to_string(height));

    const Imf::ChannelList& channels = file.header().channels();
    for (const char* name : {"R", "G", "B"})
      if (!channels.findChannel(name))
        throw Error(std::string("EXR: no '") + name + "' channel (only RGB(A)(Z) files are read)");
    for (auto it = channels.begin(); it != channels.end(); ++it)
      if (it.channel().xSampling != 1 || it.channel().ySampling != 1)
        throw Error(std::string("EXR: channel '") + it.name() + "' is subsampled");

    ImageF out;
    out.width = static_cast<int>(width);
    out.height = static_cast<int>(height);
    const bool hasDepth = channels.findChannel("Z") != nullptr;
    // Decode in bands of rows into buffers that are reserved (address space only) and grown band
    // by band, so a corrupt header claiming a huge image fails on its first band instead of
    // after zero-filling gigabytes. A band is at most 64 MiB and 256 rows (a multiple of every
    // compression's block height, so no block is decoded twice).
    const std::size_t pixels = static_cast<std::size_t>(width * height);
    out.rgba.reserve(pixels * 4);
    if (hasDepth) out.depth.reserve(pixels);
    constexpr std::int64_t kBandBytes = std::int64_t{64} << 20;
    const int bandRows = static_cast<int>(std::clamp<std::int64_t>(
        kBandBytes / (width * static_cast<std::int64_t>(4 * sizeof(float))), 1, 256));
    const std::size_t pixelStride = 4 * sizeof(float);
    const char* names[] = {"R", "G", "B", "A"};
    for (int y = 0; y < out.height; y += bandRows) {
      const int rows = std::min(bandRows, out.height - y);
      const std::size_t first = static_cast<std::size_t>(y) * out.width;
      const std::size_t end = first + static_cast<std::size_t>(rows) * out.width;
      const Imath::V2i origin(window.min.x, window.min.y + y);
      out.rgba.resize(end * 4);
      Imf::FrameBuffer frame;
      for (std::size_t c = 0; c < 4; ++c) {
        // A missing A channel reads as opaque through the slice's fill value.
        frame.insert(names[c], Imf::Slice::Make(Imf::FLOAT, out.rgba.data() + first * 4 + c, origin,
                                                width, rows, pixelStride, pixelStride * out.width,
                                                1, 1, c == 3 ? 1.0 : 0.0));
      }
      if (hasDepth) {
        out.depth.resize(end);
        frame.insert("Z", Imf::Slice::Make(Imf::FLOAT, out.depth.data() + first, origin, width,
                                           rows, sizeof(float), sizeof(float) * out.width));
      }
      file.setFrameBuffer(frame);
      file.readPixels(origin.y, origin.y + rows - 1);
    }
    return out;
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(std::string("EXR: cannot decode: ") + e.what());
  }
}

void writeFileAtomic(const std::filesystem::path& path, std::span<const std::uint8_t> bytes) {
  // pid and counter keep concurrent writers (threads or processes) off each other's temp file.
  static std::atomic<unsigned> counter{0};
  const std::filesystem::path temp = path.string() + ".tmp-" + std::to_string(::getpid()) + "-" +
                                     std::to_string(counter.fetch_add(1));

  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0) throw Error(systemError("cannot create a temporary file for", path, errno));

  const char* step = "cannot write";
  int err = writeAll(fd, bytes);
  // Without fsync a crash after the rename could leave an empty file under the final name.
  if (err == 0 && ::fsync(fd) != 0) {
    err = errno;
    step = "cannot flush";
  }
  if (::close(fd) != 0 && err == 0) {
    err = errno;
    step = "cannot close";
  }
  if (err == 0 && ::rename(temp.c_str(), path.c_str()) != 0) {
    err = errno;
    step = "cannot rename a temporary file onto";
  }
  if (err != 0) {
    ::unlink(temp.c_str());
    throw Error(systemError(step, path, err));
  }

  // Make the rename itself durable. Best effort: the new file is already in place, and some
  // file systems refuse fsync on a directory.
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : ".";
  const int dirFd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dirFd >= 0) {
    ::fsync(dirFd);
    ::close(dirFd);
  }
}

void writeFileAtomic(const std::filesystem::path& path, std::string_view text) {
  writeFileAtomic(path, std::span(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()));
}

Bytes readFile(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(systemError("cannot open", path, errno));
  Bytes out;
  std::uint8_t buffer[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      throw Error(systemError("cannot read", path, err));
    }
    if (n == 0) break;
    out.insert(out.end(), buffer, buffer + n);
  }
  ::close(fd);
  return out;
}

void writeImage(const std::filesystem::path& path, const ImageF& image, bool withDepth) {
  const std::string ext = lowerExtension(path);
  if (ext == ".png") return writeFileAtomic(path, encodePng(toSrgb8(image)));
  if (ext == ".exr") return writeFileAtomic(path, encodeExr(image, withDepth));
  unsupportedExtension("writeImage", path);
}

ImageF readImage(const std::filesystem::path& path) {
  const std::string ext = lowerExtension(path);
  if (ext != ".png" && ext != ".exr") unsupportedExtension("readImage", path);
  const Bytes bytes = readFile(path);
  try {
    return ext == ".png" ? fromSrgb8(decodePng(bytes)) : decodeExr(bytes);
  } catch (const Error& e) {
    throw Error(path.string() + ": " + e.what());
  }
}

}  // namespace epivol
