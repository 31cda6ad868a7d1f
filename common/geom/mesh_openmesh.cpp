// mesh_openmesh.cpp: the C++ shim over OpenMesh behind mesh.h: loading OFF/PLY/OBJ/STL and
// decimation. Every exception stops at the extern "C" functions and becomes a result code.
//
// prt_mesh_load reads .off with our own reader (mesh_off.c); OpenMesh's path for it stays as
// the reference the tests and the benchmark compare with. Loading has two stages. First a structural pre-check of the bytes, in this file, that walks
// the file the way OpenMesh's reader will (same tokens, same element sizes) and rejects what
// OpenMesh would mishandle: counts the file cannot hold (so a 10^12-vertex header cannot
// exhaust memory), lists longer than the rest of the file, truncated binary data, indices out
// of range, coordinates that are not finite 32-bit floats. Then OpenMesh's reader, feeding a
// small importer that collects positions and fan-triangulated faces into plain arrays (no
// half-edge structure, so non-manifold files arrive as they are), and the finishing step of
// mesh.c.

// prt_error.h has no extern "C" block of its own.
extern "C" {
#include "prt_error.h"
}
#include "mesh_impl.h"

// OpenMesh's VectorT has a deliberately uninitialised default constructor, and gcc 12 warns
// about it in code instantiated from OpenMesh's own property containers (not ours).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

#include <sys/stat.h>

#include <cctype>
#include <cerrno>
#include <cstdarg>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <mutex>
#include <new>
#include <string>
#include <vector>

namespace {

// ---------------------------------------------------------------------------------------
// An error raised anywhere in the loader; caught once at the C boundary.
struct load_error {
    prt_rc_t rc;     // the result code to return
    std::string msg; // the message after "path: "
};

[[noreturn]] void fail(prt_rc_t rc, const std::string &msg) { throw load_error{rc, msg}; }

std::string fmt(const char *f, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;

std::string fmt(const char *f, ...)
{
    char buf[PRT_ERRMSG_MAX];
    va_list ap;
    va_start(ap, f);
    vsnprintf(buf, sizeof buf, f, ap);
    va_end(ap);
    return buf;
}

// A token shown in a message: at most 24 characters, non-printable bytes as '?'.
std::string shown(const char *p, size_t n)
{
    std::string s;
    for (size_t i = 0; i < n && i < 24; i++)
        s += (p[i] >= 0x20 && p[i] < 0x7f) ? p[i] : '?';
    if (n > 24) s += "...";
    return s;
}

// ---------------------------------------------------------------------------------------
// Reading the bytes of a whole file.

std::vector<char> read_all(const char *path)
{
    FILE *f = std::fopen(path, "rb");
    if (!f) fail(PRT_ERR_IO, fmt("cannot open: %s", std::strerror(errno)));
    struct stat st;
    if (fstat(fileno(f), &st) != 0 || !S_ISREG(st.st_mode)) {
        std::fclose(f);
        fail(PRT_ERR_IO, "not a regular file");
    }
    std::vector<char> data;
    char buf[1 << 16];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) data.insert(data.end(), buf, buf + n);
    bool bad = std::ferror(f) != 0;
    int e = errno;
    std::fclose(f);
    if (bad) fail(PRT_ERR_IO, fmt("cannot read: %s", std::strerror(e)));
    return data;
}

// ---------------------------------------------------------------------------------------
// Whitespace-separated tokens, as an std::istream reads them with operator>>.
struct tokens {
    const char *p;   // cursor
    const char *end; // end of the data

    static bool space(char c)
    {
        return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
    }
    // The next token, or false at the end of the data.
    bool next(const char **tok, size_t *len)
    {
        while (p < end && space(*p)) p++;
        if (p == end) return false;
        *tok = p;
        while (p < end && !space(*p)) p++;
        *len = (size_t)(p - *tok);
        return true;
    }
    // Skips to just after the next newline (std::getline).
    void rest_of_line()
    {
        while (p < end && *p != '\n') p++;
        if (p < end) p++;
    }
    size_t left() const { return (size_t)(end - p); }
};

// The number syntax is mesh_off.c's (mesh_impl.h), shared with our own OFF reader.
bool parse_count(const char *t, size_t n, unsigned long long *out)
{
    return prt_mesh_parse_count(t, n, out);
}

int parse_real(const char *t, size_t n, double *out) { return prt_mesh_parse_real(t, n, out); }

// A coordinate token of vertex v (axis 0..2): finite as a float, or an error.
void check_coordinate(const char *t, size_t n, unsigned long long v, int axis)
{
    double x;
    int r = parse_real(t, n, &x);
    if (r < 0)
        fail(PRT_ERR_FORMAT, fmt("vertex %llu: coordinate %c '%s' is not a %snumber", v,
                                 "xyz"[axis], shown(t, n).c_str(), r == -2 ? "decimal " : ""));
    if (r > 0)
        fail(PRT_ERR_NUMERIC, fmt("vertex %llu has a non-finite coordinate %c = %s", v,
                                  "xyz"[axis], shown(t, n).c_str()));
}

// ---------------------------------------------------------------------------------------
// Steps the OFF and PLY pre-checks share.

// The line at p without its '\n'; p moves past it.
std::string take_line(const char *&p, const char *e)
{
    const char *nl = (const char *)std::memchr(p, '\n', (size_t)(e - p));
    std::string s(p, nl ? nl : e);
    p = nl ? nl + 1 : e;
    return s;
}

// A header's vertex count: indices are 32-bit.
void check_vertex_total(unsigned long long nv)
{
    if (nv > UINT32_MAX - 1)
        fail(PRT_ERR_UNSUPPORTED, fmt("header says %llu vertices: too many", nv));
}

// The cnt corner tokens of ASCII face r (of count, of element en): each a vertex index < nv
// when check is set, else any token.
void ascii_corners(tokens &tk, const char *en, unsigned long long r, unsigned long long count,
                   unsigned long long cnt, bool check, unsigned long long nv)
{
    const char *t;
    size_t n;
    for (unsigned long long c = 0; c < cnt; c++) {
        if (!tk.next(&t, &n))
            fail(PRT_ERR_FORMAT, fmt("truncated: the file ends in %s %llu of %llu", en, r, count));
        unsigned long long idx;
        if (check && (!parse_count(t, n, &idx) || idx >= nv))
            fail(PRT_ERR_FORMAT, fmt("face %llu has vertex index %s >= %llu vertices", r,
                                     shown(t, n).c_str(), nv));
    }
}

// ---------------------------------------------------------------------------------------
// OFF (ASCII): the header line [ST][C][N]OFF, then "nV nF nE", then each vertex "x y z
// [nx ny nz]" and the rest of its line, then each face "k i1 .. ik" (and, for COFF, the rest
// of its line), exactly as OpenMesh's OFF reader takes them.

// The header line's letters (vertex normals, face colours). Returns the next line's start.
const char *off_header_line(const std::vector<char> &d, bool *normals, bool *colors)
{
    const char *p = d.data();
    std::string head = take_line(p, d.data() + d.size());
    while (!head.empty() && tokens::space(head.back())) head.pop_back();
    size_t i = 0;
    if (head.compare(0, 2, "ST") == 0) i += 2;
    if (i < head.size() && head[i] == 'C') *colors = true, i++;
    if (i < head.size() && head[i] == 'N') *normals = true, i++;
    if (i < head.size() && (head[i] == '4' || head[i] == 'n'))
        fail(PRT_ERR_UNSUPPORTED, fmt("header '%s': only 3-dimensional OFF is supported",
                                      shown(head.data(), head.size()).c_str()));
    if (head.compare(i, 3, "OFF") != 0)
        fail(PRT_ERR_FORMAT, fmt("not an OFF file: first line '%s' is not an OFF header",
                                 shown(head.data(), head.size()).c_str()));
    std::string tail = head.substr(i + 3);
    if (tail.find("BINARY") != std::string::npos)
        fail(PRT_ERR_UNSUPPORTED, "binary OFF is not supported");
    if (tail.find_first_not_of(" \t\r") != std::string::npos)
        fail(PRT_ERR_FORMAT, fmt("header line '%s': counts must be on the next line",
                                 shown(head.data(), head.size()).c_str()));
    return p;
}

// The counts line: *nv vertices and *nf faces, checked against the bytes left.
void off_counts(tokens &tk, unsigned long long *nv, unsigned long long *nf)
{
    const char *t;
    size_t n;
    unsigned long long counts[3];
    static const char *what[3] = {"vertex", "face", "edge"};
    for (int k = 0; k < 3; k++) {
        if (!tk.next(&t, &n))
            fail(PRT_ERR_FORMAT, fmt("header: the file ends before the %s count", what[k]));
        if (!parse_count(t, n, &counts[k]))
            fail(PRT_ERR_FORMAT,
                 fmt("header: %s count '%s' is not a count", what[k], shown(t, n).c_str()));
    }
    *nv = counts[0];
    *nf = counts[1];
    // A vertex takes at least 6 bytes ("0 0 0\n"), a face at least 8 ("3 0 1 2\n").
    unsigned long long room = tk.left() + 1;
    if (*nv > room / 6 || *nf > room / 8 || *nv * 6 + *nf * 8 > room)
        fail(PRT_ERR_FORMAT, fmt("header says %llu vertices and %llu faces, more than the "
                                 "remaining %llu bytes can hold",
                                 *nv, *nf, room - 1));
    check_vertex_total(*nv);
}

// The nf faces, each "k i1 .. ik" with 3 <= k and every index < nv.
void off_faces(tokens &tk, unsigned long long nv, unsigned long long nf, bool colors)
{
    const char *t;
    size_t n;
    for (unsigned long long f = 0; f < nf; f++) {
        unsigned long long k;
        if (!tk.next(&t, &n))
            fail(PRT_ERR_FORMAT, fmt("truncated: the file ends before face %llu of %llu", f, nf));
        if (!parse_count(t, n, &k))
            fail(PRT_ERR_FORMAT,
                 fmt("face %llu: corner count '%s' is not a count", f, shown(t, n).c_str()));
        if (k < 3) fail(PRT_ERR_FORMAT, fmt("face %llu has %llu corners (3 or more needed)", f, k));
        if (k > (tk.left() + 1) / 2)
            fail(PRT_ERR_FORMAT, fmt("face %llu claims %llu corners, more than the rest of the "
                                     "file holds",
                                     f, k));
        ascii_corners(tk, "face", f, nf, k, true, nv);
        if (colors) tk.rest_of_line();
    }
}

// Value k of OFF vertex v (0..2 its coordinates, 3..5 its normal), the token at t: a finite
// float in decimal, or an error naming the line.
void off_vertex_value(const std::vector<char> &d, const char *t, size_t n, unsigned long long v,
                      int k)
{
    double x;
    int r = parse_real(t, n, &x);
    if (r == 0) return;
    unsigned long long line = 1;
    for (const char *p = d.data(); p < t; p++) line += *p == '\n';
    const char *what = k < 3 ? "coordinate" : "normal";
    if (r > 0)
        fail(PRT_ERR_NUMERIC, fmt("line %llu: vertex %llu has a non-finite %s %c = %s", line, v,
                                  what, "xyz"[k % 3], shown(t, n).c_str()));
    fail(PRT_ERR_FORMAT, fmt("line %llu: vertex %llu: %s %c '%s' is not a %snumber", line, v,
                             what, "xyz"[k % 3], shown(t, n).c_str(), r == -2 ? "decimal " : ""));
}

void precheck_off(const std::vector<char> &d)
{
    bool normals = false, colors = false;
    tokens tk{off_header_line(d, &normals, &colors), d.data() + d.size()};
    unsigned long long nv, nf;
    off_counts(tk, &nv, &nf);
    const char *t;
    size_t n;
    int per_vertex = normals ? 6 : 3;
    for (unsigned long long v = 0; v < nv; v++) {
        for (int k = 0; k < per_vertex; k++) {
            if (!tk.next(&t, &n))
                fail(PRT_ERR_FORMAT, fmt("truncated: the file ends in vertex %llu of %llu", v, nv));
            off_vertex_value(d, t, n, v, k);
        }
        tk.rest_of_line();
    }
    off_faces(tk, nv, nf, colors);
}

// ---------------------------------------------------------------------------------------
// PLY: the header, then a walk over every element, ASCII or binary.

struct ply_prop {
    std::string name; // property name
    int size;         // bytes of the value type in binary (0 for an unknown type)
    bool is_list;     // a list: count of type count_size, then values
    int count_size;   // bytes of the list count type
    bool count_signed; // the list count type is signed
    bool value_signed; // the value type (of a list's items too) is signed
    bool value_real;   // the value type is float or double (else an integer)
};

struct ply_element {
    std::string name;            // element name
    unsigned long long count;    // instances
    std::vector<ply_prop> props; // properties in order
};

// A PLY file as the header describes it, and what OpenMesh reads of it.
struct ply_file {
    std::vector<ply_element> els; // elements in order
    int format = -1;              // 0 ascii, 1 little-endian, 2 big-endian
    const char *body = nullptr;   // the first byte after end_header
    int vi = -1;                  // the vertex element (the first so named)
    int fi = -1;                  // the face element (the first so named)
    int axis_of[3] = {-1, -1, -1}; // property numbers of x, y, z in the vertex element
    unsigned long long nv = 0;    // vertices
};

int ply_type_size(const std::string &t, bool *is_signed)
{
    static const struct {
        const char *name;
        int size;
        bool sgn;
    } types[] = {{"char", 1, true},    {"uchar", 1, false},  {"short", 2, true},
                 {"ushort", 2, false}, {"int", 4, true},     {"uint", 4, false},
                 {"float", 4, true},   {"double", 8, true},  {"int8", 1, true},
                 {"uint8", 1, false},  {"int16", 2, true},   {"uint16", 2, false},
                 {"int32", 4, true},   {"uint32", 4, false}, {"float32", 4, true},
                 {"float64", 8, true}};
    for (const auto &ty : types)
        if (t == ty.name) {
            if (is_signed) *is_signed = ty.sgn;
            return ty.size;
        }
    return 0;
}

unsigned long long read_uint_le_be(const unsigned char *p, int size, bool big, bool sgn,
                                   bool *negative)
{
    unsigned long long v = 0;
    for (int i = 0; i < size; i++) v |= (unsigned long long)p[big ? size - 1 - i : i] << (8 * i);
    *negative = sgn && (v >> (8 * size - 1)) != 0;
    return v;
}

double read_real_le_be(const unsigned char *p, int size, bool big)
{
    unsigned char b[8];
    for (int i = 0; i < size; i++) b[i] = p[big ? size - 1 - i : i];
    if (size == 4) {
        float f;
        std::memcpy(&f, b, 4);
        return f;
    }
    double x;
    std::memcpy(&x, b, 8);
    return x;
}

// The words of a header line (separated by spaces and tabs).
std::vector<std::string> ply_words(const std::string &s)
{
    std::vector<std::string> w;
    size_t i = 0;
    while (i < s.size()) {
        while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) i++;
        size_t j = i;
        while (j < s.size() && s[j] != ' ' && s[j] != '\t') j++;
        if (j > i) w.push_back(s.substr(i, j - i));
        i = j;
    }
    return w;
}

// The format line's words w (header line index line): 0 ascii, 1 little-, 2 big-endian.
int ply_format(const std::vector<std::string> &w, int line)
{
    if (w.size() != 3) fail(PRT_ERR_FORMAT, fmt("header line %d: bad format line", line + 1));
    double version;
    if (parse_real(w[2].data(), w[2].size(), &version) != 0)
        fail(PRT_ERR_FORMAT, fmt("header line %d: format version '%s' is not a number", line + 1,
                                 shown(w[2].data(), w[2].size()).c_str()));
    if (w[1] == "ascii") return 0;
    if (w[1] == "binary_little_endian") return 1;
    if (w[1] == "binary_big_endian") return 2;
    fail(PRT_ERR_UNSUPPORTED,
         fmt("header: unknown PLY format '%s'", shown(w[1].data(), w[1].size()).c_str()));
}

// A property line's words w (header line index line) as a property.
ply_prop ply_property(const std::vector<std::string> &w, int line)
{
    ply_prop pr{};
    if (w.size() == 5 && w[1] == "list") {
        pr.is_list = true;
        pr.count_size = ply_type_size(w[2], &pr.count_signed);
        pr.size = ply_type_size(w[3], &pr.value_signed);
        pr.name = w[4];
        if (!pr.count_size || !pr.size || w[2] == "float" || w[2] == "double" ||
            w[2] == "float32" || w[2] == "float64")
            fail(PRT_ERR_FORMAT, fmt("header line %d: bad list types", line + 1));
    } else if (w.size() == 3) {
        pr.size = ply_type_size(w[1], &pr.value_signed);
        pr.value_real = w[1].compare(0, 5, "float") == 0 || w[1] == "double";
        pr.name = w[2];
        if (!pr.size)
            fail(PRT_ERR_FORMAT, fmt("header line %d: unknown type '%s'", line + 1,
                                     shown(w[1].data(), w[1].size()).c_str()));
    } else {
        fail(PRT_ERR_FORMAT, fmt("header line %d: bad property line", line + 1));
    }
    return pr;
}

// The header up to end_header: the format, the elements and the body's start into pf.
void ply_header(const std::vector<char> &d, ply_file &pf)
{
    const char *p = d.data(), *e = p + d.size();
    bool ended = false;
    for (int line = 0; p < e; line++) {
        std::string s = take_line(p, e);
        if (!s.empty() && s.back() == '\r') s.pop_back();
        if (line == 0) {
            if (s != "ply") fail(PRT_ERR_FORMAT, "not a PLY file: the first line is not 'ply'");
            continue;
        }
        std::vector<std::string> w = ply_words(s);
        if (w.empty() || w[0] == "comment" || w[0] == "obj_info") continue;
        if (w[0] == "end_header") {
            ended = true;
            break;
        }
        if (w[0] == "format") {
            pf.format = ply_format(w, line);
        } else if (w[0] == "element") {
            unsigned long long c;
            if (w.size() != 3 || !parse_count(w[2].data(), w[2].size(), &c))
                fail(PRT_ERR_FORMAT, fmt("header line %d: bad element line", line + 1));
            pf.els.push_back(ply_element{w[1], c, {}});
        } else if (w[0] == "property") {
            if (pf.els.empty())
                fail(PRT_ERR_FORMAT, fmt("header line %d: property before any element", line + 1));
            pf.els.back().props.push_back(ply_property(w, line));
        } else {
            fail(PRT_ERR_FORMAT, fmt("header line %d: unknown keyword '%s'", line + 1,
                                     shown(w[0].data(), w[0].size()).c_str()));
        }
    }
    if (!ended) fail(PRT_ERR_FORMAT, "truncated header: no end_header");
    if (pf.format < 0) fail(PRT_ERR_FORMAT, "header: no format line");
    pf.body = p;
}

// What OpenMesh reads: a vertex element with x, y, z and a face element with a list
// vertex_indices (or vertex_index), vertices first. Other lists it cannot skip reliably.
void ply_layout(ply_file &pf)
{
    for (size_t k = 0; k < pf.els.size(); k++) {
        const ply_element &el = pf.els[k];
        if (el.name == "vertex" && pf.vi < 0) pf.vi = (int)k;
        if (el.name == "face" && pf.fi < 0) pf.fi = (int)k;
        for (size_t q = 0; q < el.props.size(); q++) {
            const ply_prop &pr = el.props[q];
            bool indices = el.name == "face" &&
                           (pr.name == "vertex_indices" || pr.name == "vertex_index");
            if (pr.is_list && !indices)
                fail(PRT_ERR_UNSUPPORTED, fmt("list property '%s' of element '%s' is not supported",
                                              shown(pr.name.data(), pr.name.size()).c_str(),
                                              shown(el.name.data(), el.name.size()).c_str()));
            if (indices && !pr.is_list)
                fail(PRT_ERR_FORMAT, "face property vertex_indices is not a list");
            if ((int)k == pf.vi)
                for (int a = 0; a < 3; a++)
                    if (pr.name == std::string(1, (char)('x' + a))) pf.axis_of[a] = (int)q;
        }
    }
    if (pf.vi < 0) fail(PRT_ERR_FORMAT, "no vertex element");
    if (pf.axis_of[0] < 0 || pf.axis_of[1] < 0 || pf.axis_of[2] < 0)
        fail(PRT_ERR_FORMAT, "the vertex element lacks property x, y or z");
    if (pf.fi < 0 || pf.els[pf.fi].count == 0) fail(PRT_ERR_FORMAT, "no faces");
    if (pf.fi < pf.vi) fail(PRT_ERR_UNSUPPORTED, "faces before vertices");
    bool has_list = false;
    for (const ply_prop &pr : pf.els[pf.fi].props) has_list |= pr.is_list;
    if (!has_list) fail(PRT_ERR_FORMAT, "the face element has no vertex_indices list");
    pf.nv = pf.els[pf.vi].count;
    check_vertex_total(pf.nv);
}

// Counts against the body's size (up to e): each instance takes at least its minimal record.
void ply_room(const ply_file &pf, const char *e)
{
    unsigned long long room = (unsigned long long)(e - pf.body) + 1, need = 0;
    for (const ply_element &el : pf.els) {
        unsigned long long rec = 0;
        for (const ply_prop &pr : el.props)
            rec += pf.format == 0 ? 2 : (unsigned long long)(pr.is_list ? pr.count_size : pr.size);
        if (rec == 0) rec = 1;
        if (el.count > room / rec || need + el.count * rec > room)
            fail(PRT_ERR_FORMAT, fmt("header says %llu elements '%s', more than the %llu bytes "
                                     "after the header can hold",
                                     el.count, shown(el.name.data(), el.name.size()).c_str(),
                                     room - 1));
        need += el.count * rec;
    }
}

// The walk over a PLY body, one value (or list) at a time, as ASCII tokens or binary bytes.
struct ply_walk {
    const std::vector<char> &d;      // the file
    const ply_file &pf;              // its header
    tokens tk;                       // ASCII: the cursor
    const unsigned char *bp;         // binary: the cursor
    const ply_element *el = nullptr; // the element walked
    unsigned long long r = 0;        // its instance
    bool is_f = false;               // it is the face element

    // An ASCII value t of scalar property pr other than a coordinate: what the stream reads
    // of its type whole (a finite decimal real, or an integer in the type's range), since a
    // failed read leaves the rest of the file read from values no byte gave.
    void ascii_value(const ply_prop &pr, const char *t, size_t n)
    {
        const char *en = el->name.c_str(), *name = pr.name.c_str();
        double x = 0;
        int k = parse_real(t, n, &x);
        if (k > 0 && pr.value_real)
            fail(PRT_ERR_NUMERIC, fmt("%s %llu has a non-finite property %s = %s", en, r, name,
                                      shown(t, n).c_str()));
        size_t sign = t[0] == '+' || t[0] == '-', end = sign;
        while (end < n && t[end] >= '0' && t[end] <= '9') end++;
        bool whole = k == 0 && end == n && n > sign;
        double lo = pr.value_signed ? -std::ldexp(1, 8 * pr.size - 1) : 0;
        double hi = std::ldexp(1, 8 * pr.size - (pr.value_signed ? 1 : 0)) - 1;
        if (k < 0 || (!pr.value_real && (!whole || x < lo || x > hi)))
            fail(PRT_ERR_FORMAT, fmt("%s %llu: property %s '%s' is not %s", en, r, name,
                                     shown(t, n).c_str(),
                                     pr.value_real ? (k == -2 ? "a decimal number" : "a number")
                                                   : "an integer of its type"));
    }

    // An ASCII value of property pr (axis: the coordinate it is, else -1).
    void ascii(const ply_prop &pr, int axis)
    {
        const char *en = el->name.c_str(), *t;
        size_t n;
        if (!tk.next(&t, &n))
            fail(PRT_ERR_FORMAT, fmt("truncated: the file ends in %s %llu of %llu", en, r,
                                     el->count));
        if (!pr.is_list) {
            if (axis >= 0) check_coordinate(t, n, r, axis);
            else ascii_value(pr, t, n);
            return;
        }
        unsigned long long cnt;
        if (!parse_count(t, n, &cnt))
            fail(PRT_ERR_FORMAT,
                 fmt("%s %llu: list count '%s' is not a count", en, r, shown(t, n).c_str()));
        if (cnt > (tk.left() + 1) / 2)
            fail(PRT_ERR_FORMAT, fmt("%s %llu claims %llu corners, more than the rest of the "
                                     "file holds",
                                     en, r, cnt));
        if (is_f && cnt < 3)
            fail(PRT_ERR_FORMAT, fmt("face %llu has %llu corners (3 or more needed)", r, cnt));
        ascii_corners(tk, en, r, el->count, cnt, is_f, pf.nv);
    }

    // Fails unless size bytes are left at bp.
    void need(size_t size) const
    {
        const unsigned char *b = (const unsigned char *)d.data();
        if ((size_t)(b + d.size() - bp) < size)
            fail(PRT_ERR_FORMAT, fmt("truncated binary PLY: %s %llu of %llu ends past the end "
                                     "of the file (byte %zu of %zu)",
                                     el->name.c_str(), r, el->count, (size_t)(bp - b), d.size()));
    }

    // A binary list of property pr: its count, then (for the face element) its indices.
    void binary_list(const ply_prop &pr)
    {
        const char *en = el->name.c_str();
        const unsigned char *be = (const unsigned char *)d.data() + d.size();
        bool big = pf.format == 2, neg;
        need((size_t)pr.count_size);
        unsigned long long cnt = read_uint_le_be(bp, pr.count_size, big, pr.count_signed, &neg);
        bp += pr.count_size;
        if (neg) fail(PRT_ERR_FORMAT, fmt("%s %llu: negative list count", en, r));
        if (is_f && cnt < 3)
            fail(PRT_ERR_FORMAT, fmt("face %llu has %llu corners (3 or more needed)", r, cnt));
        if (cnt > (unsigned long long)(be - bp) / (unsigned)pr.size)
            fail(PRT_ERR_FORMAT, fmt("truncated binary PLY: %s %llu of %llu (%llu corners) ends "
                                     "past the end of the file (%zu bytes)",
                                     en, r, el->count, cnt, d.size()));
        for (unsigned long long c = 0; c < cnt && is_f; c++) {
            bool ineg;
            unsigned long long idx = read_uint_le_be(bp + c * (unsigned)pr.size, pr.size, big,
                                                     pr.value_signed, &ineg);
            if (ineg || idx >= pf.nv)
                fail(PRT_ERR_FORMAT, fmt("face %llu has vertex index %s%llu >= %llu vertices", r,
                                         ineg ? "(negative) " : "", idx, pf.nv));
        }
        bp += cnt * (unsigned)pr.size;
    }

    // A binary value of property pr (axis: the coordinate it is, else -1).
    void binary_value(const ply_prop &pr, int axis)
    {
        need((size_t)pr.size);
        if (axis >= 0) {
            if (pr.size != 4 && pr.size != 8)
                fail(PRT_ERR_UNSUPPORTED,
                     fmt("vertex coordinate %c is not float or double", "xyz"[axis]));
            double x = read_real_le_be(bp, pr.size, pf.format == 2);
            if (!std::isfinite(x) || std::fabs(x) > FLT_MAX)
                fail(PRT_ERR_NUMERIC, fmt("vertex %llu has a non-finite coordinate %c = %g", r,
                                          "xyz"[axis], x));
        }
        bp += pr.size;
    }

    // Every instance of every element in turn.
    void run()
    {
        for (size_t k = 0; k < pf.els.size(); k++) {
            el = &pf.els[k];
            is_f = (int)k == pf.fi;
            for (r = 0; r < el->count; r++) {
                for (size_t q = 0; q < el->props.size(); q++) {
                    const ply_prop &pr = el->props[q];
                    int axis = -1;
                    if ((int)k == pf.vi)
                        for (int a = 0; a < 3; a++)
                            if (pf.axis_of[a] == (int)q) axis = a;
                    if (pf.format == 0) ascii(pr, axis);
                    else if (pr.is_list) binary_list(pr);
                    else binary_value(pr, axis);
                }
            }
        }
    }
};

void precheck_ply(const std::vector<char> &d)
{
    ply_file pf;
    ply_header(d, pf);
    ply_layout(pf);
    ply_room(pf, d.data() + d.size());
    ply_walk walk{d, pf, tokens{pf.body, d.data() + d.size()}, (const unsigned char *)pf.body};
    walk.run();
}

// ---------------------------------------------------------------------------------------
// OBJ: line by line; "v x y z", "f a b c ..." with a, b, c of the forms i, i/t, i//n, i/t/n,
// 1-based, negative = relative to the last vertex.
void precheck_obj(const std::vector<char> &d)
{
    const char *p = d.data(), *e = p + d.size();
    unsigned long long nv = 0, nf = 0;
    for (unsigned long long line = 1; p < e; line++) {
        const char *nl = (const char *)std::memchr(p, '\n', (size_t)(e - p));
        tokens tk{p, nl ? nl : e};
        p = nl ? nl + 1 : e;
        const char *t;
        size_t n;
        if (!tk.next(&t, &n)) continue;
        if (n == 1 && t[0] == 'v') {
            for (int a = 0; a < 3; a++) {
                if (!tk.next(&t, &n))
                    fail(PRT_ERR_FORMAT, fmt("vertex %llu (line %llu) has fewer than 3 coordinates",
                                             nv, line));
                check_coordinate(t, n, nv, a);
            }
            nv++;
        } else if (n == 1 && t[0] == 'f') {
            unsigned long long corners = 0;
            while (tk.next(&t, &n)) {
                size_t k = 0;
                bool neg = k < n && t[k] == '-';
                if (neg) k++;
                size_t start = k;
                unsigned long long idx = 0;
                while (k < n && t[k] >= '0' && t[k] <= '9' && k - start < 19)
                    idx = idx * 10 + (unsigned)(t[k++] - '0');
                if (k == start || (k < n && t[k] != '/'))
                    fail(PRT_ERR_FORMAT, fmt("face %llu (line %llu): bad corner '%s'", nf, line,
                                             shown(t, n).c_str()));
                if (idx == 0 || idx > nv)
                    fail(PRT_ERR_FORMAT, fmt("face %llu (line %llu) has vertex index %s >= %llu "
                                             "vertices so far",
                                             nf, line, shown(t, n).c_str(), nv));
                corners++;
            }
            if (corners < 3)
                fail(PRT_ERR_FORMAT, fmt("face %llu (line %llu) has %llu corners (3 or more "
                                         "needed)",
                                         nf, line, corners));
            nf++;
        }
    }
    if (nf == 0) fail(PRT_ERR_FORMAT, fmt("no faces (%llu vertices)", nv));
}

// ---------------------------------------------------------------------------------------
// STL: binary when the size is 84 + 50 n for the count n at byte 80 (as OpenMesh decides),
// else ASCII, which must start with "solid".

// The line walk of OpenMesh's ASCII STL reader: a line holding "outer" or "OUTER" starts a
// facet and it takes the next three lines as its vertices, whatever they hold, and a vertex
// line elsewhere is skipped. So each such line must be followed by three "vertex x y z"
// lines, and no vertex line may stand outside them: otherwise a facet would be read from
// values no line gave (uninitialised) or dropped without a word.
void stl_loops(const std::vector<char> &d)
{
    const char *p = d.data(), *e = d.data() + d.size();
    unsigned long long line = 0, facets = 0, begun = 0;
    int pending = 0; // vertex lines the current facet still takes (it began on line begun)
    while (p < e) {
        std::string s = take_line(p, e);
        line++;
        tokens tk{s.data(), s.data() + s.size()};
        const char *t;
        size_t n;
        bool vertex = tk.next(&t, &n) && n == 6 && std::memcmp(t, "vertex", 6) == 0;
        if (pending > 0) {
            if (!vertex)
                fail(PRT_ERR_FORMAT, fmt("line %llu: '%s' where vertex %d of facet %llu is "
                                         "expected (line %llu holds 'outer', which begins one)",
                                         line, shown(s.data(), s.size()).c_str(), 4 - pending,
                                         facets - 1, begun));
            pending--;
        } else if (s.find("outer") != std::string::npos || s.find("OUTER") != std::string::npos) {
            facets++;
            begun = line;
            pending = 3;
        } else if (vertex) {
            fail(PRT_ERR_FORMAT, fmt("line %llu: a vertex outside any facet's 'outer loop'", line));
        }
    }
    if (pending > 0)
        fail(PRT_ERR_FORMAT, fmt("truncated: the file ends in facet %llu (line %llu holds "
                                 "'outer', which begins one)", facets - 1, begun));
}

void precheck_stl(const std::vector<char> &d)
{
    if (d.size() >= 84) {
        const unsigned char *b = (const unsigned char *)d.data();
        unsigned long long n = (unsigned long long)b[80] | (unsigned long long)b[81] << 8 |
                               (unsigned long long)b[82] << 16 | (unsigned long long)b[83] << 24;
        if (84 + 50 * n == d.size()) {
            if (n == 0) fail(PRT_ERR_FORMAT, "no faces (binary STL with 0 triangles)");
            for (unsigned long long f = 0; f < n; f++)
                for (int c = 0; c < 9; c++) {
                    float x;
                    std::memcpy(&x, b + 84 + 50 * f + 12 + 4 * c, 4);
                    if (!std::isfinite(x))
                        fail(PRT_ERR_NUMERIC, fmt("facet %llu corner %d has a non-finite "
                                                  "coordinate %c = %g",
                                                  f, c / 3, "xyz"[c % 3], (double)x));
                }
            return;
        }
    }
    tokens tk{d.data(), d.data() + d.size()};
    const char *t;
    size_t n;
    if (!tk.next(&t, &n) || n != 5 || std::memcmp(t, "solid", 5) != 0)
        fail(PRT_ERR_FORMAT, "neither binary STL (size is not 84 + 50 x the triangle count at "
                             "byte 80) nor ASCII STL (no 'solid' at the start)");
    unsigned long long facets = 0, v = 0, corners = 0;
    bool open = false; // inside a facet whose corners are not yet checked
    auto close_facet = [&] {
        if (open && corners != 3)
            fail(PRT_ERR_FORMAT, fmt("facet %llu has %llu vertices (3 needed)", facets - 1, corners));
        corners = 0;
        open = false;
    };
    while (tk.next(&t, &n)) {
        if (n == 5 && std::memcmp(t, "facet", 5) == 0) {
            close_facet();
            facets++;
            open = true;
        }
        if (n == 8 && std::memcmp(t, "endsolid", 8) == 0) close_facet();
        if (n == 6 && std::memcmp(t, "vertex", 6) == 0) {
            corners++;
            for (int a = 0; a < 3; a++) {
                if (!tk.next(&t, &n))
                    fail(PRT_ERR_FORMAT, fmt("truncated: the file ends in facet %llu", facets));
                check_coordinate(t, n, v, a);
            }
            v++;
        }
    }
    close_facet();
    if (facets == 0) fail(PRT_ERR_FORMAT, "no faces (no facet in the ASCII STL)");
    stl_loops(d);
}

// ---------------------------------------------------------------------------------------
// The importer: OpenMesh's readers call it; it keeps positions and triangles as arrays.
class soup_importer : public OpenMesh::IO::BaseImporter {
  public:
    explicit soup_importer(size_t limit) : limit_(limit) {}

    std::vector<float> positions;      // 3 a vertex
    std::vector<uint32_t> triangles;   // 3 a triangle, fan-triangulated faces
    size_t faces = 0;                  // faces as the file numbers them

    OpenMesh::VertexHandle add_vertex(const OpenMesh::Vec3f &p) override
    {
        size_t n = positions.size() / 3;
        if (n >= limit_) fail(PRT_ERR_FORMAT, fmt("more vertices than the file's size allows"));
        positions.insert(positions.end(), {p[0], p[1], p[2]});
        return OpenMesh::VertexHandle((int)n);
    }
    OpenMesh::VertexHandle add_vertex(const OpenMesh::Vec3d &p) override
    {
        return add_vertex(OpenMesh::Vec3f((float)p[0], (float)p[1], (float)p[2]));
    }
    OpenMesh::VertexHandle add_vertex() override { return add_vertex(OpenMesh::Vec3f(0, 0, 0)); }
    void set_point(OpenMesh::VertexHandle vh, const OpenMesh::Vec3f &p) override
    {
        size_t i = (size_t)vh.idx();
        if (vh.idx() < 0 || i >= positions.size() / 3) return;
        for (int a = 0; a < 3; a++) positions[3 * i + a] = p[a];
    }
    OpenMesh::FaceHandle add_face(const VHandles &vs) override
    {
        size_t f = faces++;
        size_t nv = positions.size() / 3;
        if (faces > limit_) fail(PRT_ERR_FORMAT, "more faces than the file's size allows");
        if (vs.size() < 3)
            fail(PRT_ERR_FORMAT, fmt("face %zu has %zu corners (3 or more needed)", f, vs.size()));
        for (const auto &vh : vs)
            if (vh.idx() < 0 || (size_t)vh.idx() >= nv)
                fail(PRT_ERR_FORMAT, fmt("face %zu has vertex index %u >= %zu vertices", f,
                                         (unsigned)vh.idx(), nv));
        for (size_t k = 1; k + 1 < vs.size(); k++)
            triangles.insert(triangles.end(), {(uint32_t)vs[0].idx(), (uint32_t)vs[k].idx(),
                                               (uint32_t)vs[k + 1].idx()});
        return OpenMesh::FaceHandle((int)f);
    }

    // Everything else a reader may offer is not kept.
    OpenMesh::HalfedgeHandle add_edge(OpenMesh::VertexHandle, OpenMesh::VertexHandle) override
    {
        return OpenMesh::HalfedgeHandle();
    }
    OpenMesh::FaceHandle add_face(OpenMesh::HalfedgeHandle) override
    {
        fail(PRT_ERR_UNSUPPORTED, "half-edge face input is not supported");
    }
    void add_face_texcoords(OpenMesh::FaceHandle, OpenMesh::VertexHandle,
                            const std::vector<OpenMesh::Vec2f> &) override {}
    void add_face_texcoords(OpenMesh::FaceHandle, OpenMesh::VertexHandle,
                            const std::vector<OpenMesh::Vec3f> &) override {}
    void set_face_texindex(OpenMesh::FaceHandle, int) override {}
    void set_halfedge(OpenMesh::VertexHandle, OpenMesh::HalfedgeHandle) override {}
    void set_normal(OpenMesh::VertexHandle, const OpenMesh::Vec3f &) override {}
    void set_normal(OpenMesh::VertexHandle, const OpenMesh::Vec3d &) override {}
    void set_color(OpenMesh::VertexHandle, const OpenMesh::Vec3uc &) override {}
    void set_color(OpenMesh::VertexHandle, const OpenMesh::Vec4uc &) override {}
    void set_color(OpenMesh::VertexHandle, const OpenMesh::Vec3f &) override {}
    void set_color(OpenMesh::VertexHandle, const OpenMesh::Vec4f &) override {}
    void set_texcoord(OpenMesh::VertexHandle, const OpenMesh::Vec2f &) override {}
    void set_status(OpenMesh::VertexHandle, const OpenMesh::Attributes::StatusInfo &) override {}
    void set_next(OpenMesh::HalfedgeHandle, OpenMesh::HalfedgeHandle) override {}
    void set_face(OpenMesh::HalfedgeHandle, OpenMesh::FaceHandle) override {}
    void request_face_texcoords2D() override {}
    void set_texcoord(OpenMesh::HalfedgeHandle, const OpenMesh::Vec2f &) override {}
    void set_texcoord(OpenMesh::VertexHandle, const OpenMesh::Vec3f &) override {}
    void set_texcoord(OpenMesh::HalfedgeHandle, const OpenMesh::Vec3f &) override {}
    void set_status(OpenMesh::HalfedgeHandle, const OpenMesh::Attributes::StatusInfo &) override {}
    void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec3uc &) override {}
    void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec4uc &) override {}
    void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec3f &) override {}
    void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec4f &) override {}
    void set_status(OpenMesh::EdgeHandle, const OpenMesh::Attributes::StatusInfo &) override {}
    void set_normal(OpenMesh::FaceHandle, const OpenMesh::Vec3f &) override {}
    void set_normal(OpenMesh::FaceHandle, const OpenMesh::Vec3d &) override {}
    void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec3uc &) override {}
    void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec4uc &) override {}
    void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec3f &) override {}
    void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec4f &) override {}
    void set_status(OpenMesh::FaceHandle, const OpenMesh::Attributes::StatusInfo &) override {}
    void add_texture_information(int, std::string) override {}
    size_t n_vertices() const override { return positions.size() / 3; }
    size_t n_faces() const override { return faces; }
    size_t n_edges() const override { return 0; }

  private:
    size_t limit_; // most vertices or faces the file can hold (its size in bytes)
};

// OpenMesh's log streams are global; silence them once (messages come back as results).
void quiet_openmesh()
{
    static std::once_flag once;
    std::call_once(once, [] {
        omlog().disable();
        omout().disable();
        omerr().disable();
    });
}

std::string extension_of(const char *path)
{
    const char *slash = std::strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    const char *dot = std::strrchr(base, '.');
    if (!dot || dot == base) return "";
    std::string ext(dot + 1);
    for (char &c : ext) c = (char)std::tolower((unsigned char)c);
    return ext;
}

// Copies a vector into a malloc'd array (the finishing step takes malloc'd arrays).
template <typename T> T *to_malloc(const std::vector<T> &v)
{
    if (v.empty()) return nullptr;
    T *p = static_cast<T *>(std::malloc(v.size() * sizeof(T)));
    if (!p) throw std::bad_alloc();
    std::memcpy(p, v.data(), v.size() * sizeof(T));
    return p;
}

typedef OpenMesh::TriMesh_ArrayKernelT<> om_mesh;

} // namespace

extern "C" prt_rc_t prt_mesh_load(const char *path, const prt_mesh_load_opts_t *opts,
                                  prt_mesh_t **out, prt_err_t *err)
{
    *out = nullptr;
    if (!path) return prt_err_set(err, PRT_ERR_ARG, "prt_mesh_load: no path");
    bool off;
    try {
        off = extension_of(path) == "off";
    } catch (const std::bad_alloc &) {
        return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", path);
    }
    return off ? prt_mesh_load_off(path, opts, out, err)
               : prt_mesh_load_openmesh(path, opts, out, err);
}

extern "C" prt_rc_t prt_mesh_load_openmesh(const char *path, const prt_mesh_load_opts_t *opts,
                                           prt_mesh_t **out, prt_err_t *err)
{
    *out = nullptr;
    if (!path) return prt_err_set(err, PRT_ERR_ARG, "prt_mesh_load: no path");
    try {
        std::string ext = extension_of(path);
        void (*precheck)(const std::vector<char> &) = nullptr;
        if (ext == "off") precheck = precheck_off;
        else if (ext == "ply") precheck = precheck_ply;
        else if (ext == "obj") precheck = precheck_obj;
        else if (ext == "stl") precheck = precheck_stl;
        else if (ext.empty())
            fail(PRT_ERR_UNSUPPORTED, "no extension: the format is chosen by .off, .ply, .obj "
                                      "or .stl");
        else
            fail(PRT_ERR_UNSUPPORTED, fmt("unknown mesh format '.%s' (known: .off .ply .obj .stl)",
                                          shown(ext.data(), ext.size()).c_str()));
        std::vector<char> bytes = read_all(path);
        if (bytes.empty()) fail(PRT_ERR_FORMAT, "empty file");
        precheck(bytes);

        quiet_openmesh();
        soup_importer imp(bytes.size());
        OpenMesh::IO::Options o = OpenMesh::IO::Options::Default;
        bool ok = OpenMesh::IO::IOManager().read(std::string(path), imp, o);
        if (!ok) fail(PRT_ERR_FORMAT, "OpenMesh could not read the file");
        size_t welded = 0;
        if (ext == "stl") {
            // The STL reader merges corners at identical positions as it reads.
            size_t corners = 3 * imp.faces, nv = imp.positions.size() / 3;
            welded = corners > nv ? corners - nv : 0;
        }
        float *pos = to_malloc(imp.positions);
        uint32_t *tri = nullptr;
        try {
            tri = to_malloc(imp.triangles);
        } catch (...) {
            std::free(pos);
            throw;
        }
        prt_rc_t rc = prt_mesh_adopt_arrays(path, pos, imp.positions.size() / 3, tri,
                                            imp.triangles.size() / 3, opts, out, err);
        if (rc == PRT_OK) (*out)->welded += welded;
        return rc;
    } catch (const load_error &e) {
        return prt_err_set(err, e.rc, "%s: %s", path, e.msg.c_str());
    } catch (const std::bad_alloc &) {
        return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", path);
    } catch (const std::exception &e) {
        return prt_err_set(err, PRT_ERR_INTERNAL, "%s: OpenMesh failed: %s", path, e.what());
    } catch (...) {
        return prt_err_set(err, PRT_ERR_INTERNAL, "%s: OpenMesh failed", path);
    }
}

extern "C" prt_rc_t prt_mesh_decimate(const prt_mesh_t *in, size_t target_vertices,
                                      prt_mesh_t **out, prt_err_t *err)
{
    static const char *name = "decimate";
    *out = nullptr;
    if (!in) return prt_err_set(err, PRT_ERR_ARG, "%s: no input mesh", name);
    if (target_vertices < 4)
        return prt_err_set(err, PRT_ERR_ARG, "%s: target of %zu vertices (4 or more needed)", name,
                           target_vertices);
    prt_mesh_load_opts_t o = {};
    o.drop_unreferenced = true;
    if (in->vertex_count <= target_vertices)
        return prt_mesh_from_arrays(name, in->positions, in->vertex_count, in->triangles,
                                    in->triangle_count, &o, out, err);
    try {
        quiet_openmesh();
        om_mesh m;
        m.reserve(in->vertex_count, 3 * in->vertex_count, in->triangle_count);
        std::vector<om_mesh::VertexHandle> vh(in->vertex_count);
        for (size_t v = 0; v < in->vertex_count; v++) {
            const float *p = &in->positions[3 * v];
            vh[v] = m.add_vertex(om_mesh::Point(p[0], p[1], p[2]));
        }
        for (size_t t = 0; t < in->triangle_count; t++) {
            const uint32_t *c = &in->triangles[3 * t];
            m.add_face(vh[c[0]], vh[c[1]], vh[c[2]]); // a non-manifold face is refused
        }
        typedef OpenMesh::Decimater::DecimaterT<om_mesh> decimater_t;
        typedef OpenMesh::Decimater::ModQuadricT<om_mesh>::Handle quadric_t;
        decimater_t dec(m);
        quadric_t quadric;
        dec.add(quadric);
        dec.module(quadric).unset_max_err();
        if (!dec.initialize())
            return prt_err_set(err, PRT_ERR_INTERNAL, "%s: OpenMesh's decimater did not initialise",
                               name);
        dec.decimate_to(target_vertices);
        m.garbage_collection();

        std::vector<float> pos;
        std::vector<uint32_t> tri;
        pos.reserve(3 * m.n_vertices());
        for (auto v : m.vertices()) {
            const auto &p = m.point(v);
            pos.insert(pos.end(), {p[0], p[1], p[2]});
        }
        tri.reserve(3 * m.n_faces());
        for (auto f : m.faces())
            for (auto v : m.fv_range(f)) tri.push_back((uint32_t)v.idx());
        float *pp = to_malloc(pos);
        uint32_t *tp = nullptr;
        try {
            tp = to_malloc(tri);
        } catch (...) {
            std::free(pp);
            throw;
        }
        return prt_mesh_adopt_arrays(name, pp, pos.size() / 3, tp, tri.size() / 3, &o, out, err);
    } catch (const std::bad_alloc &) {
        return prt_err_set(err, PRT_ERR_NOMEM, "%s: out of memory", name);
    } catch (const std::exception &e) {
        return prt_err_set(err, PRT_ERR_INTERNAL, "%s: OpenMesh failed: %s", name, e.what());
    } catch (...) {
        return prt_err_set(err, PRT_ERR_INTERNAL, "%s: OpenMesh failed", name);
    }
}
