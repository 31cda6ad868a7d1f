/* chunks.c: fixed cache chunks gathered from vertex ranges of any size. */
#include "chunks.h"

#include <stdlib.h>
#include <string.h>

/* A chunk being gathered. */
typedef struct partial {
    uint8_t *data;      /* its bytes, chunk length, then one flag a vertex (in so far) */
    uint32_t have;      /* vertices in so far */
} partial_t;

/* A chunk's held flag: absent, present in the cache from the start, completed by this run. */
enum { CHUNK_ABSENT = 0, CHUNK_PRESENT = 1, CHUNK_COMPLETED = 2 };

struct chunks {
    uint64_t V;            /* vertices */
    uint32_t per;          /* vertices a chunk */
    size_t vertex_bytes;   /* bytes a vertex */
    uint64_t count;        /* chunks */
    uint8_t *held;         /* count flags: present or completed */
    partial_t *partial;    /* count slots: chunks being gathered (data NULL when none) */
    uint8_t **done;        /* gathered buffers passed on, freed by chunks_release */
    size_t done_count;     /* how many */
    size_t done_cap;       /* room */
};

chunks_t *chunks_new(uint64_t vertex_count, uint32_t chunk_vertices, size_t vertex_bytes,
                     const uint8_t *present)
{
    chunks_t *self = calloc(1, sizeof *self);
    if (!self || chunk_vertices == 0) goto fail;
    self->V = vertex_count;
    self->per = chunk_vertices;
    self->vertex_bytes = vertex_bytes;
    self->count = (vertex_count + chunk_vertices - 1) / chunk_vertices;
    self->held = calloc(self->count ? self->count : 1, 1);
    self->partial = calloc(self->count ? self->count : 1, sizeof *self->partial);
    if (!self->held || !self->partial) goto fail;
    for (uint64_t c = 0; present && c < self->count; c++)
        self->held[c] = present[c] ? CHUNK_PRESENT : CHUNK_ABSENT;
    return self;
fail:
    chunks_destroy(&self);
    return NULL;
}

void chunks_destroy(chunks_t **self_p)
{
    if (!self_p || !*self_p) return;
    chunks_t *self = *self_p;
    chunks_release(self);
    for (uint64_t c = 0; self->partial && c < self->count; c++) free(self->partial[c].data);
    free(self->partial);
    free(self->held);
    free(self->done);
    free(self);
    *self_p = NULL;
}

uint64_t chunks_count(const chunks_t *self) { return self->count; }

size_t chunks_room(const chunks_t *self, uint64_t n)
{
    return (size_t)((n + self->per - 1) / self->per + 1);
}

void chunks_range(const chunks_t *self, uint64_t c, uint64_t *begin, uint64_t *end)
{
    *begin = c * self->per;
    *end = *begin + self->per < self->V ? *begin + self->per : self->V;
}

bool chunks_held(const chunks_t *self, uint64_t c) { return c < self->count && self->held[c]; }

/* Room in the done list for n more gathered buffers. */
static prt_rc_t done_room(chunks_t *self, size_t n, prt_err_t *err)
{
    size_t need = self->done_count + n;
    if (need <= self->done_cap) return PRT_OK;
    uint8_t **d = realloc(self->done, need * 2 * sizeof *d);
    if (!d) return prt_err_set(err, PRT_ERR_NOMEM, "out of memory gathering chunks");
    self->done = d;
    self->done_cap = need * 2;
    return PRT_OK;
}

/* Chunk c's gathering buffer (made on its first vertex): its bytes, then a flag a vertex. */
static partial_t *partial_of(chunks_t *self, uint64_t c, prt_err_t *err)
{
    partial_t *p = &self->partial[c];
    uint64_t begin, end;
    chunks_range(self, c, &begin, &end);
    size_t count = (size_t)(end - begin);
    if (!p->data && !(p->data = calloc(count * self->vertex_bytes + count, 1))) {
        prt_err_set(err, PRT_ERR_NOMEM, "out of memory gathering chunk %llu",
                    (unsigned long long)c);
        return NULL;
    }
    return p;
}

/* Marks vertices [lo, hi) of chunk c in (their bytes are copied) and, when that completes
 * it, appends it to out and hands its buffer to the done list (room made by the caller). */
static void partial_in(chunks_t *self, uint64_t c, uint64_t lo, uint64_t hi,
                       prt_cache_chunk_t *out, size_t *n)
{
    partial_t *p = &self->partial[c];
    uint64_t begin, end;
    chunks_range(self, c, &begin, &end);
    size_t len = (size_t)(end - begin) * self->vertex_bytes;
    uint8_t *in = p->data + len; /* a vertex that comes again replaces its bytes */
    for (uint64_t v = lo - begin; v < hi - begin; v++) {
        p->have += !in[v];
        in[v] = 1;
    }
    if (p->have < end - begin) return;
    out[(*n)++] = (prt_cache_chunk_t){c, p->data, len};
    self->done[self->done_count++] = p->data;
    p->data = NULL;
    p->have = 0;
    self->held[c] = CHUNK_COMPLETED;
}

prt_rc_t chunks_add(chunks_t *self, uint64_t begin, uint64_t end, const uint8_t *data,
                    prt_cache_chunk_t *out, size_t *n, prt_err_t *err)
{
    size_t vb = self->vertex_bytes;
    *n = 0;
    /* Room first, so that a failure takes nothing. */
    if (done_room(self, chunks_room(self, end - begin), err)) return err->rc;
    for (uint64_t c = begin / self->per; c < self->count && c * self->per < end; c++) {
        if (self->held[c]) continue;
        uint64_t chunk_begin, chunk_end;
        chunks_range(self, c, &chunk_begin, &chunk_end);
        if (chunk_begin >= begin && chunk_end <= end) { /* whole: in place */
            out[(*n)++] = (prt_cache_chunk_t){c, data + (chunk_begin - begin) * vb,
                                              (size_t)(chunk_end - chunk_begin) * vb};
            self->held[c] = CHUNK_COMPLETED;
            continue;
        }
        partial_t *p = partial_of(self, c, err);
        if (!p) return err->rc;
        uint64_t lo = chunk_begin > begin ? chunk_begin : begin;
        uint64_t hi = chunk_end < end ? chunk_end : end;
        memcpy(p->data + (lo - chunk_begin) * vb, data + (lo - begin) * vb,
               (size_t)(hi - lo) * vb);
        partial_in(self, c, lo, hi, out, n);
    }
    return PRT_OK;
}

prt_rc_t chunks_add_list(chunks_t *self, const uint32_t *vertices, uint64_t n,
                         const uint8_t *data, prt_cache_chunk_t *out, size_t *n_out,
                         prt_err_t *err)
{
    size_t vb = self->vertex_bytes;
    *n_out = 0;
    if (done_room(self, (size_t)n, err)) return err->rc;
    for (uint64_t i = 0; i < n; i++) {
        uint64_t v = vertices[i], c = v / self->per;
        if (v >= self->V || self->held[c]) continue;
        partial_t *p = partial_of(self, c, err);
        if (!p) return err->rc;
        memcpy(p->data + (v - c * self->per) * vb, data + i * vb, vb);
        partial_in(self, c, v, v + 1, out, n_out);
    }
    return PRT_OK;
}

void chunks_release(chunks_t *self)
{
    for (size_t i = 0; i < self->done_count; i++) free(self->done[i]);
    self->done_count = 0;
}

bool chunks_forget(chunks_t *self, uint64_t c)
{
    if (c >= self->count) return false;
    partial_t *p = &self->partial[c];
    if (p->data) { /* being gathered: start again */
        free(p->data);
        p->data = NULL;
        p->have = 0;
        return true;
    }
    if (self->held[c] != CHUNK_COMPLETED) return false;
    self->held[c] = CHUNK_ABSENT;
    return true;
}
