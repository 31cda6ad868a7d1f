// exr_io.cpp: the C++ shim behind exr_io.h, over OpenEXR 3's C++ API (Imf::InputFile,
// Imf::OutputFile, Imf::TiledOutputFile with a FrameBuffer).
//
// Every entry point catches every exception and turns it into a prt_rc_t and a message
// naming the file. The file's bytes go through our own streams: a read loads the whole file
// into memory first (so an I/O error is PRT_ERR_IO and everything after it, a short read
// included, is the file's fault: PRT_ERR_FORMAT), and a write goes through a FILE* whose
// failures are recorded even where OpenEXR swallows them (it writes the offset table in a
// destructor, inside catch (...)).
#include "exr_io.h"

#include <ImfChannelList.h>
#include <ImfCompression.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfPartType.h>
#include <ImfThreading.h>
#include <ImfTileDescription.h>
#include <ImfTiledOutputFile.h>
#include <ImfVersion.h>
#include <Iex.h>
#include <half.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <new>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include <sys/stat.h>

namespace {

// An error of ours, with its code, thrown inside the shim and caught at the boundary.
struct Failure {
    prt_rc_t rc;      // the code to return
    std::string msg;  // the message, without the file name
};

[[noreturn]] void fail(prt_rc_t rc, const std::string &msg) { throw Failure{rc, msg}; }

// The library-wide settings, made once before any file is touched: limits that stop a
// damaged header from making OpenEXR allocate huge tables, and the global thread pool.
std::once_flag g_init_once;

void init_once()
{
    std::call_once(g_init_once, [] {
        Imf::Header::setMaxImageSize(PRT_IMAGE_MAX_SIDE, PRT_IMAGE_MAX_SIDE);
        Imf::Header::setMaxTileSize(PRT_IMAGE_MAX_SIDE, PRT_IMAGE_MAX_SIDE);
        if (Imf::globalThreadCount() == 0) {
            unsigned n = std::thread::hardware_concurrency();
            if (n > 1) Imf::setGlobalThreadCount((int)std::min(n, 8u));
        }
    });
}

// Message text on one line: control characters become spaces.
std::string one_line(const char *s)
{
    std::string out(s ? s : "");
    for (char &c : out)
        if ((unsigned char)c < 0x20) c = ' ';
    return out;
}

// An input stream over the whole file held in memory. A read past the end throws
// Iex::InputExc, which the boundary reports as a truncated file.
class MemoryIStream : public Imf::IStream {
  public:
    MemoryIStream(const char *name, std::vector<char> &&bytes)
        : Imf::IStream(name), bytes_(std::move(bytes)), pos_(0) {}

    bool read(char c[], int n) override
    {
        if (n < 0 || pos_ > bytes_.size() || (uint64_t)n > bytes_.size() - pos_)
            THROW(Iex::InputExc, "unexpected end of file at byte " << pos_ << " (file has "
                                                                  << bytes_.size() << ")");
        if (n > 0) std::memcpy(c, bytes_.data() + pos_, (size_t)n);
        pos_ += (uint64_t)n;
        return pos_ < bytes_.size();
    }
    uint64_t tellg() override { return pos_; }
    void seekg(uint64_t pos) override { pos_ = pos; }
    uint64_t size() const { return bytes_.size(); }

  private:
    std::vector<char> bytes_;  // the file's contents
    uint64_t pos_;             // the next byte to read; may lie past the end after a seek
};

// An output stream over a FILE*. Every failure sets failed() (and throws, which OpenEXR
// either passes on or, in its destructors, swallows).
class FileOStream : public Imf::OStream {
  public:
    explicit FileOStream(const char *name) : Imf::OStream(name), f_(std::fopen(name, "wb"))
    {
        if (!f_) fail(PRT_ERR_IO, std::string("cannot create: ") + std::strerror(errno));
    }
    ~FileOStream() override
    {
        if (f_) std::fclose(f_);
    }
    void write(const char c[], int n) override
    {
        if (n < 0 || (n > 0 && std::fwrite(c, 1, (size_t)n, f_) != (size_t)n)) io_error("write");
    }
    uint64_t tellp() override
    {
        off_t p = ftello(f_);
        if (p < 0) io_error("tell");
        return (uint64_t)p;
    }
    void seekp(uint64_t pos) override
    {
        if (pos > (uint64_t)INT64_MAX || fseeko(f_, (off_t)pos, SEEK_SET) != 0) io_error("seek");
    }
    // Flushes and closes the file; returns false if that or any earlier operation failed.
    bool close()
    {
        int rc = std::fclose(f_);
        f_ = nullptr;
        if (rc != 0 && !failed_) {
            failed_ = true;
            error_ = std::string("close: ") + std::strerror(errno);
        }
        return !failed_;
    }
    const std::string &error() const { return error_; }

  private:
    [[noreturn]] void io_error(const char *what)
    {
        if (!failed_) {
            failed_ = true;
            error_ = std::string(what) + ": " + std::strerror(errno);
        }
        THROW(Iex::IoExc, error_);
    }
    std::FILE *f_;           // the open file, NULL after close()
    bool failed_ = false;    // an operation has failed
    std::string error_;      // the first failure
};

// Removes a partly written output, if it is a regular file (never a device like /dev/full).
void remove_partial(const char *path)
{
    struct stat st;
    if (lstat(path, &st) == 0 && S_ISREG(st.st_mode)) std::remove(path);
}

// Reads the whole file into memory: PRT_ERR_IO when it cannot be opened or read, or is not
// a regular file.
std::vector<char> slurp(const char *path)
{
    std::FILE *f = std::fopen(path, "rb");
    if (!f) fail(PRT_ERR_IO, std::string("cannot open: ") + std::strerror(errno));
    std::unique_ptr<std::FILE, int (*)(std::FILE *)> guard(f, std::fclose);
    struct stat st;
    if (fstat(fileno(f), &st) != 0) fail(PRT_ERR_IO, std::string("stat: ") + std::strerror(errno));
    if (!S_ISREG(st.st_mode)) fail(PRT_ERR_IO, "not a regular file");
    std::vector<char> bytes((size_t)st.st_size);
    size_t got = bytes.empty() ? 0 : std::fread(bytes.data(), 1, bytes.size(), f);
    if (std::ferror(f)) fail(PRT_ERR_IO, std::string("read: ") + std::strerror(errno));
    bytes.resize(got);  // the file may have shrunk since fstat
    return bytes;
}

// Checks the magic number and version field; returns the version field.
int check_magic(const std::vector<char> &bytes)
{
    if (bytes.empty()) fail(PRT_ERR_FORMAT, "empty file, not an OpenEXR image");
    if (bytes.size() < 8 || !Imf::isImfMagic(bytes.data()))
        fail(PRT_ERR_FORMAT, "not an OpenEXR file (no magic number)");
    const unsigned char *b = (const unsigned char *)bytes.data() + 4;
    int version = (int)((uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 |
                        (uint32_t)b[3] << 24);
    if (Imf::getVersion(version) != Imf::EXR_VERSION)
        fail(PRT_ERR_UNSUPPORTED, "OpenEXR file version " + std::to_string(Imf::getVersion(version)) +
                                      " (only 2 is known)");
    if (!Imf::supportsFlags(Imf::getFlags(version)))
        fail(PRT_ERR_UNSUPPORTED, "unknown flags in the version field");
    return version;
}

// The bytes OpenEXR reads for a value of a fixed-size attribute type, whatever the size
// field says (-1: a type whose value is as long as its size field).
int fixed_value_size(const std::string &type)
{
    static const struct { const char *type; int size; } sizes[] = {
        {"box2i", 16}, {"box2f", 16}, {"v2i", 8}, {"v2f", 8}, {"v2d", 16}, {"v3i", 12},
        {"v3f", 12}, {"v3d", 24}, {"int", 4}, {"float", 4}, {"double", 8}, {"compression", 1},
        {"lineOrder", 1}, {"envmap", 1}, {"deepImageState", 1}, {"chromaticities", 32},
        {"m33f", 36}, {"m33d", 72}, {"m44f", 64}, {"m44d", 128}, {"rational", 8},
        {"keycode", 28}, {"timecode", 8}, {"tiledesc", 9},
    };
    for (const auto &s : sizes)
        if (type == s.type) return s.size;
    return -1;
}

// The bytes OpenEXR reads for a channel list at b[0 .. n): entries of a name (1..255 bytes
// and a NUL) and 16 bytes, then a NUL; n + 1 when the list does not end within n bytes.
size_t channel_list_size(const unsigned char *b, size_t n)
{
    size_t pos = 0;
    while (pos < n && b[pos] != 0) {
        size_t start = pos;
        while (pos < n && b[pos] != 0 && pos - start < 255) pos++;
        if (pos >= n || b[pos] != 0) return n + 1;
        pos += 1 + 16;
    }
    return pos < n ? pos + 1 : n + 1;
}

// Refuses an attribute whose size field differs from the bytes OpenEXR reads for its value:
// the reader would then take the next attribute from the wrong place (and allocate what
// garbage claims there).
void check_value_size(const std::string &name, const std::string &type,
                      const unsigned char *value, size_t size)
{
    int fixed = fixed_value_size(type);
    size_t wanted = type == "chlist" ? channel_list_size(value, size)
                    : fixed >= 0     ? (size_t)fixed
                                     : size;
    if (wanted != size)
        fail(PRT_ERR_FORMAT, "attribute '" + name + "' of type " + type + " has " +
                                 std::to_string(size) + " bytes, not the size of its value");
}

// Walks the attribute lists of the file's header(s) (name\0 type\0 size value ..., an empty
// name ending each header, an empty header ending a multi-part file's list) and checks
// that every size fits in the file, before OpenEXR allocates what the sizes claim.
void check_header_bytes(const std::vector<char> &bytes, int version)
{
    const size_t n = bytes.size();
    const unsigned char *b = (const unsigned char *)bytes.data();
    const size_t max_name = (version & Imf::LONG_NAMES_FLAG) ? 256 : 32;
    size_t pos = 8;
    auto text = [&](const char *what) {
        size_t start = pos;
        while (pos < n && b[pos] != 0 && pos - start < max_name) pos++;
        if (pos >= n) fail(PRT_ERR_FORMAT, "truncated header");
        if (b[pos] != 0) fail(PRT_ERR_FORMAT, std::string("header ") + what + " too long");
        pos++;
        return std::string((const char *)b + start, pos - 1 - start);
    };
    for (int part = 0;; part++) {
        if (pos >= n) fail(PRT_ERR_FORMAT, "truncated header");
        if (b[pos] == 0) {  // an empty header: the end of a multi-part list
            if (!Imf::isMultiPart(version) || part == 0) fail(PRT_ERR_FORMAT, "empty header");
            return;
        }
        while (true) {
            if (pos >= n) fail(PRT_ERR_FORMAT, "truncated header");
            if (b[pos] == 0) { pos++; break; }
            std::string name = text("attribute name");
            std::string type = text("attribute type");
            if (n - pos < 4) fail(PRT_ERR_FORMAT, "truncated header");
            int32_t size = (int32_t)((uint32_t)b[pos] | (uint32_t)b[pos + 1] << 8 |
                                     (uint32_t)b[pos + 2] << 16 | (uint32_t)b[pos + 3] << 24);
            pos += 4;
            if (size < 0 || (size_t)size > n - pos)
                fail(PRT_ERR_FORMAT, "attribute '" + name + "' claims " + std::to_string(size) +
                                         " bytes, more than the file holds");
            check_value_size(name, type, b + pos, (size_t)size);
            if (type == "preview") {  // width, height, then 4 bytes a pixel
                if (size < 8) fail(PRT_ERR_FORMAT, "bad preview attribute");
                uint64_t w = (uint64_t)b[pos] | (uint64_t)b[pos + 1] << 8 |
                             (uint64_t)b[pos + 2] << 16 | (uint64_t)b[pos + 3] << 24;
                uint64_t h = (uint64_t)b[pos + 4] | (uint64_t)b[pos + 5] << 8 |
                             (uint64_t)b[pos + 6] << 16 | (uint64_t)b[pos + 7] << 24;
                if (w * h * 4 != (uint64_t)size - 8) fail(PRT_ERR_FORMAT, "bad preview attribute");
            }
            pos += (size_t)size;
        }
        if (!Imf::isMultiPart(version)) return;
    }
}

// Scan lines per chunk of each compression method.
int lines_per_chunk(Imf::Compression c)
{
    switch (c) {
    case Imf::ZIP_COMPRESSION: case Imf::PXR24_COMPRESSION: return 16;
    case Imf::PIZ_COMPRESSION: case Imf::B44_COMPRESSION: case Imf::B44A_COMPRESSION:
    case Imf::DWAA_COMPRESSION: return 32;
    case Imf::DWAB_COMPRESSION: return 256;
    default: return 1;
    }
}

// Every chunk of level 0 has an 8-byte entry in the offset table, so a header whose chunk
// count exceeds the file's size / 8 is damaged; refusing it bounds the tables OpenEXR
// allocates by a small multiple of the file's size.
void check_chunk_count(const Imf::Header &hdr, int64_t w, int64_t h, uint64_t file_size)
{
    int64_t chunks;
    if (hdr.hasTileDescription()) {
        const Imf::TileDescription &td = hdr.tileDescription();
        if (td.xSize < 1 || td.ySize < 1 || td.xSize > PRT_IMAGE_MAX_SIDE || td.ySize > PRT_IMAGE_MAX_SIDE)
            fail(PRT_ERR_FORMAT, "bad tile size");
        chunks = ((w + td.xSize - 1) / td.xSize) * ((h + td.ySize - 1) / td.ySize);
    } else {
        int lines = lines_per_chunk(hdr.compression());
        chunks = (h + lines - 1) / lines;
    }
    if ((uint64_t)chunks > file_size / 8)
        fail(PRT_ERR_FORMAT, "truncated: " + std::to_string(chunks) + " chunks cannot fit in " +
                                 std::to_string(file_size) + " bytes");
}

// Names of the channels of a header, for messages: "R, G, B" (at most 8, then "...").
std::string channel_names(const Imf::ChannelList &cl)
{
    std::string s;
    int k = 0;
    for (auto it = cl.begin(); it != cl.end(); ++it, ++k) {
        if (k == 8) { s += ", ..."; break; }
        if (k) s += ", ";
        s += it.name();
    }
    return s.empty() ? "none" : s;
}

// The colour channels prt_exr_read takes from a header.
std::vector<std::string> pick_colour(const Imf::Header &hdr)
{
    const Imf::ChannelList &cl = hdr.channels();
    if (cl.findChannel("R") && cl.findChannel("G") && cl.findChannel("B")) {
        if (cl.findChannel("A")) return {"R", "G", "B", "A"};
        return {"R", "G", "B"};
    }
    if (cl.findChannel("Y")) {
        if (cl.findChannel("RY") || cl.findChannel("BY"))
            fail(PRT_ERR_UNSUPPORTED, "luminance/chroma (Y, RY, BY) images are not supported");
        return {"Y"};
    }
    fail(PRT_ERR_UNSUPPORTED, "no R, G, B or Y channels (channels: " + channel_names(cl) + ")");
}

struct FreeDeleter {
    void operator()(float *p) const { std::free(p); }
};

// The reader: loads path, checks its header, and reads the channels pick(header) names.
template <class Pick>
void read_core(const char *path, Pick pick, prt_image_t *out)
{
    std::vector<char> bytes = slurp(path);
    int version = check_magic(bytes);
    check_header_bytes(bytes, version);
    MemoryIStream is(path, std::move(bytes));

    // First the header alone, without OpenEXR's own sanity check, so that the size, the
    // type and the channels are judged before InputFile allocates anything.
    Imf::Header hdr;
    is.seekg(8);
    hdr.readFrom(is, version);
    if ((!Imf::isMultiPart(version) && Imf::isNonImage(version)) ||
        (hdr.hasType() && Imf::isDeepData(hdr.type())))
        fail(PRT_ERR_UNSUPPORTED, "deep data is not supported");
    const Imath::Box2i dw = hdr.dataWindow();
    int64_t w = (int64_t)dw.max.x - dw.min.x + 1, h = (int64_t)dw.max.y - dw.min.y + 1;
    if (w < 1 || h < 1) fail(PRT_ERR_FORMAT, "empty or inverted data window");
    if (w > PRT_IMAGE_MAX_SIDE || h > PRT_IMAGE_MAX_SIDE || (uint64_t)(w * h) > PRT_IMAGE_MAX_PIXELS)
        fail(PRT_ERR_UNSUPPORTED, "image of " + std::to_string(w) + " x " + std::to_string(h) +
                                      " pixels is larger than this program accepts");
    check_chunk_count(hdr, w, h, is.size());
    std::vector<std::string> names = pick(hdr);
    const size_t nc = names.size();
    for (const std::string &n : names) {
        const Imf::Channel *c = hdr.channels().findChannel(n);
        if (!c) fail(PRT_ERR_UNSUPPORTED, "no channel '" + n + "' (channels: " +
                                              channel_names(hdr.channels()) + ")");
        if (c->xSampling != 1 || c->ySampling != 1)
            fail(PRT_ERR_UNSUPPORTED, "channel '" + n + "' is subsampled");
    }

    const size_t count = (size_t)w * (size_t)h * nc;
    std::unique_ptr<float, FreeDeleter> pixels((float *)std::malloc(count * sizeof(float)));
    if (!pixels) fail(PRT_ERR_NOMEM, "out of memory for " + std::to_string(count) + " values");

    is.seekg(0);
    {
        Imf::InputFile file(is, Imf::globalThreadCount());
        if (file.header().dataWindow() != dw)
            fail(PRT_ERR_FORMAT, "inconsistent header");
        Imf::FrameBuffer fb;
        for (size_t k = 0; k < nc; k++)
            fb.insert(names[k], Imf::Slice::Make(Imf::FLOAT, pixels.get() + k, dw,
                                                 nc * sizeof(float), nc * sizeof(float) * (size_t)w));
        file.setFrameBuffer(fb);
        file.readPixels(dw.min.y, dw.max.y);
    }

    const float *p = pixels.get();
    for (size_t i = 0; i < count; i++) {
        if (!std::isfinite(p[i])) {
            size_t pix = i / nc;
            fail(PRT_ERR_NUMERIC, std::string(std::isnan(p[i]) ? "NaN" : "infinite") +
                                      " value at pixel x=" + std::to_string(pix % (size_t)w) +
                                      " y=" + std::to_string(pix / (size_t)w) + " channel " +
                                      names[i % nc]);
        }
    }
    out->width = (int)w;
    out->height = (int)h;
    out->channels = (int)nc;
    out->pixels = pixels.release();
}

// Runs body and turns whatever it throws into a code and message naming path. io_rc is the
// code for an Iex::IoExc/ErrnoExc, other_rc for any other OpenEXR or standard exception.
template <class Body>
prt_rc_t guarded(const char *path, prt_err_t *err, prt_rc_t io_rc, prt_rc_t other_rc, Body body)
{
    const char *name = path ? path : "(null)";
    try {
        body();
        prt_err_clear(err);
        return PRT_OK;
    } catch (const Failure &f) {
        return prt_err_set(err, f.rc, "%s: %s", name, one_line(f.msg.c_str()).c_str());
    } catch (const std::bad_alloc &) {
        return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", name);
    } catch (const Iex::IoExc &e) {
        return prt_err_set(err, io_rc, "%s: %s", name, one_line(e.what()).c_str());
    } catch (const Iex::ErrnoExc &e) {
        return prt_err_set(err, io_rc, "%s: %s", name, one_line(e.what()).c_str());
    } catch (const std::exception &e) {
        return prt_err_set(err, other_rc, "%s: %s", name, one_line(e.what()).c_str());
    } catch (...) {
        return prt_err_set(err, PRT_ERR_INTERNAL, "%s: unknown exception", name);
    }
}

// The value of a C enum field as an integer. C lets a caller store any int in it; in C++
// reading an out-of-range value as the enum type is undefined, so the bytes are copied.
template <class E>
long long enum_value(const E &field)
{
    std::underlying_type_t<E> v;
    std::memcpy(&v, &field, sizeof v);
    return (long long)v;
}

Imf::Compression to_imf_compression(long long c)
{
    switch (c) {
    case PRT_EXR_ZIP: return Imf::ZIP_COMPRESSION;
    case PRT_EXR_NONE: return Imf::NO_COMPRESSION;
    case PRT_EXR_RLE: return Imf::RLE_COMPRESSION;
    case PRT_EXR_ZIPS: return Imf::ZIPS_COMPRESSION;
    case PRT_EXR_PIZ: return Imf::PIZ_COMPRESSION;
    case PRT_EXR_PXR24: return Imf::PXR24_COMPRESSION;
    case PRT_EXR_B44: return Imf::B44_COMPRESSION;
    case PRT_EXR_B44A: return Imf::B44A_COMPRESSION;
    case PRT_EXR_DWAA: return Imf::DWAA_COMPRESSION;
    case PRT_EXR_DWAB: return Imf::DWAB_COMPRESSION;
    }
    fail(PRT_ERR_ARG, "unknown compression " + std::to_string(c));
}

Imf::PixelType to_imf_pixel(long long t)
{
    switch (t) {
    case PRT_EXR_PIXEL_FLOAT: return Imf::FLOAT;
    case PRT_EXR_PIXEL_HALF: return Imf::HALF;
    case PRT_EXR_PIXEL_UINT: return Imf::UINT;
    }
    fail(PRT_ERR_ARG, "unknown pixel type " + std::to_string(t));
}

// One channel converted to the file's storage type (OpenEXR's writers take the frame
// buffer in the file's own type): half rounds to nearest, uint takes the integer part of
// values in [0, 2^32) and clamps the rest (NaN to 0).
std::vector<char> convert_plane(const float *src, size_t n, size_t stride, Imf::PixelType type)
{
    std::vector<char> out;
    if (type == Imf::HALF) {
        out.resize(n * sizeof(half));
        half *d = reinterpret_cast<half *>(out.data());
        for (size_t i = 0; i < n; i++) d[i] = half(src[i * stride]);
    } else {
        out.resize(n * sizeof(uint32_t));
        uint32_t *d = reinterpret_cast<uint32_t *>(out.data());
        for (size_t i = 0; i < n; i++) {
            float v = src[i * stride];
            d[i] = !(v > 0) ? 0u : v >= 4294967296.0f ? UINT32_MAX : (uint32_t)v;
        }
    }
    return out;
}

void write_core(const char *path, int width, int height, size_t nchannels,
                const char *const *names, const float *const *planes, const size_t *strides,
                const prt_exr_write_opts_t &opts)
{
    if (width < 1 || height < 1 || width > PRT_IMAGE_MAX_SIDE || height > PRT_IMAGE_MAX_SIDE)
        fail(PRT_ERR_ARG, "bad size " + std::to_string(width) + " x " + std::to_string(height));
    if (nchannels < 1 || nchannels > PRT_EXR_MAX_CHANNELS || !names || !planes)
        fail(PRT_ERR_ARG, "bad channel count " + std::to_string(nchannels));
    for (size_t k = 0; k < nchannels; k++) {
        if (!names[k] || !names[k][0] || std::strlen(names[k]) > 255 || !planes[k])
            fail(PRT_ERR_ARG, "channel " + std::to_string(k) + " has no name, no data or too long a name");
        if (strides && (strides[k] < 1 || strides[k] > 256))
            fail(PRT_ERR_ARG, "channel " + std::to_string(k) + " has a stride outside 1 .. 256");
        for (size_t j = 0; j < k; j++)
            if (std::strcmp(names[j], names[k]) == 0)
                fail(PRT_ERR_ARG, std::string("channel name '") + names[k] + "' given twice");
    }
    const bool tiled = opts.tile_width != 0 || opts.tile_height != 0;
    if (tiled && (opts.tile_width < 1 || opts.tile_height < 1 || opts.tile_width > PRT_IMAGE_MAX_SIDE ||
                  opts.tile_height > PRT_IMAGE_MAX_SIDE))
        fail(PRT_ERR_ARG, "bad tile size");
    const int lim = 1 << 30;
    if (opts.origin_x < -lim || opts.origin_x > lim || opts.origin_y < -lim || opts.origin_y > lim)
        fail(PRT_ERR_ARG, "data window origin out of range");
    const Imf::PixelType type = to_imf_pixel(enum_value(opts.pixel_type));
    const Imf::Compression comp = to_imf_compression(enum_value(opts.compression));

    Imath::Box2i dw(Imath::V2i(opts.origin_x, opts.origin_y),
                    Imath::V2i(opts.origin_x + width - 1, opts.origin_y + height - 1));
    Imf::Header hdr(dw, dw, 1.0f, Imath::V2f(0, 0), 1.0f, Imf::INCREASING_Y, comp);
    Imf::FrameBuffer fb;
    std::vector<std::vector<char>> converted(type == Imf::FLOAT ? 0 : nchannels);
    const size_t n = (size_t)width * (size_t)height;
    for (size_t k = 0; k < nchannels; k++) {
        hdr.channels().insert(names[k], Imf::Channel(type));
        const void *data = planes[k];
        size_t stride = strides ? strides[k] : 1, size = sizeof(float);
        if (type != Imf::FLOAT) {
            converted[k] = convert_plane(planes[k], n, stride, type);
            data = converted[k].data();
            size = type == Imf::HALF ? sizeof(half) : sizeof(uint32_t);
            stride = 1;
        }
        fb.insert(names[k], Imf::Slice::Make(type, data, dw, size * stride,
                                             size * stride * (size_t)width));
    }
    if (tiled)
        hdr.setTileDescription(Imf::TileDescription((unsigned)opts.tile_width,
                                                    (unsigned)opts.tile_height, Imf::ONE_LEVEL));

    FileOStream os(path);
    try {
        if (tiled) {
            Imf::TiledOutputFile file(os, hdr, Imf::globalThreadCount());
            file.setFrameBuffer(fb);
            file.writeTiles(0, file.numXTiles() - 1, 0, file.numYTiles() - 1);
        } else {
            Imf::OutputFile file(os, hdr, Imf::globalThreadCount());
            file.setFrameBuffer(fb);
            file.writePixels(height);
        }
    } catch (...) {
        bool io = !os.error().empty();
        std::string why = os.error();
        os.close();
        remove_partial(path);
        if (io) fail(PRT_ERR_IO, why);
        throw;
    }
    if (!os.close()) {
        std::string why = os.error();
        remove_partial(path);
        fail(PRT_ERR_IO, why);
    }
}

}  // namespace

extern "C" {

prt_rc_t prt_exr_read(const char *path, prt_image_t *out, prt_err_t *err)
{
    if (!path || !out) return prt_err_set(err, PRT_ERR_ARG, "prt_exr_read: NULL argument");
    *out = prt_image_t{};
    return guarded(path, err, PRT_ERR_FORMAT, PRT_ERR_FORMAT, [&] {
        init_once();
        read_core(path, pick_colour, out);
    });
}

prt_rc_t prt_exr_read_channels(const char *path, size_t nchannels, const char *const *names,
                               prt_image_t *out, prt_err_t *err)
{
    if (!path || !out) return prt_err_set(err, PRT_ERR_ARG, "prt_exr_read_channels: NULL argument");
    *out = prt_image_t{};
    if (nchannels < 1 || nchannels > PRT_EXR_MAX_CHANNELS || !names)
        return prt_err_set(err, PRT_ERR_ARG, "%s: bad channel count %zu", path, nchannels);
    for (size_t k = 0; k < nchannels; k++)
        if (!names[k] || !names[k][0])
            return prt_err_set(err, PRT_ERR_ARG, "%s: channel %zu has no name", path, k);
    return guarded(path, err, PRT_ERR_FORMAT, PRT_ERR_FORMAT, [&] {
        init_once();
        read_core(path, [&](const Imf::Header &) {
            return std::vector<std::string>(names, names + nchannels);
        }, out);
    });
}

prt_rc_t prt_exr_write(const char *path, int width, int height, size_t nchannels,
                       const char *const *names, const float *const *planes, prt_err_t *err)
{
    return prt_exr_write_ex(path, width, height, nchannels, names, planes, nullptr, err);
}

prt_rc_t prt_exr_write_ex(const char *path, int width, int height, size_t nchannels,
                          const char *const *names, const float *const *planes,
                          const prt_exr_write_opts_t *opts, prt_err_t *err)
{
    if (!path) return prt_err_set(err, PRT_ERR_ARG, "prt_exr_write: NULL path");
    prt_exr_write_opts_t o = opts ? *opts : prt_exr_write_opts_t{};
    return guarded(path, err, PRT_ERR_IO, PRT_ERR_INTERNAL, [&] {
        init_once();
        write_core(path, width, height, nchannels, names, planes, nullptr, o);
    });
}

prt_rc_t prt_exr_write_strided(const char *path, int width, int height, size_t nchannels,
                               const char *const *names, const float *const *planes,
                               const size_t *strides, const prt_exr_write_opts_t *opts,
                               prt_err_t *err)
{
    if (!path || !strides) return prt_err_set(err, PRT_ERR_ARG, "prt_exr_write: NULL path or strides");
    prt_exr_write_opts_t o = opts ? *opts : prt_exr_write_opts_t{};
    return guarded(path, err, PRT_ERR_IO, PRT_ERR_INTERNAL, [&] {
        init_once();
        write_core(path, width, height, nchannels, names, planes, strides, o);
    });
}

void prt_image_free(prt_image_t *img)
{
    if (!img) return;
    std::free(img->pixels);
    *img = prt_image_t{};
}

}  // extern "C"
