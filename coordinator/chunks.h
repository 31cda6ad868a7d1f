/* chunks.h: the cache's fixed chunks of one per-vertex artifact, filled from job results of
 * any vertex range. A chunk a result covers whole is passed on in place; one it covers in
 * part is gathered in a buffer of its own until all its vertices are in. So the chunk size
 * is the cache's business and the job size the user's. Touches no socket and no file. */
#ifndef PRT_CHUNKS_H
#define PRT_CHUNKS_H

#include "cache.h"
#include "prt_error.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

typedef struct chunks chunks_t;

/* Creates the chunking of vertex_count vertices into chunks of chunk_vertices (the last one
 * shorter), vertex_bytes bytes a vertex. present (chunk count bytes, copied; NULL: none)
 * marks chunks the cache holds already: they are never passed on. NULL on no memory. */
chunks_t *chunks_new(uint64_t vertex_count, uint32_t chunk_vertices, size_t vertex_bytes,
                     const uint8_t *present);

/* Frees the chunking and its buffers and sets *self_p to NULL; safe on NULL and twice. */
void chunks_destroy(chunks_t **self_p);

/* The number of chunks, and the most chunks one range of n vertices can complete (the room
 * chunks_add needs). These functions can't fail. */
uint64_t chunks_count(const chunks_t *self);
size_t chunks_room(const chunks_t *self, uint64_t n);

/* Vertices [*begin, *end) of chunk c < chunks_count. This function can't fail. */
void chunks_range(const chunks_t *self, uint64_t c, uint64_t *begin, uint64_t *end);

/* Whether chunk c is held (present from the start, or completed since). Can't fail. */
bool chunks_held(const chunks_t *self, uint64_t c);

/* Takes the bytes of vertices [begin, end) (data, (end - begin) * vertex_bytes) and appends
 * to out each chunk they complete (at most chunks_room(end - begin); *n counts them): a
 * whole chunk points into data, a gathered one into its buffer, valid until
 * chunks_release. Vertices of held chunks are ignored; a vertex that comes again (a job
 * computed again) replaces its bytes.
 * Returns PRT_OK, or PRT_ERR_NOMEM with err set (the chunking is then unusable). */
prt_rc_t chunks_add(chunks_t *self, uint64_t begin, uint64_t end, const uint8_t *data,
                    prt_cache_chunk_t *out, size_t *n, prt_err_t *err);

/* As chunks_add for n listed vertices (vertices[i] < the vertex count: row i of data is that
 * vertex's, any order): every chunk one of them completes goes to out (at most n of them),
 * from its gathering buffer. Returns PRT_OK, or PRT_ERR_NOMEM with err set. */
prt_rc_t chunks_add_list(chunks_t *self, const uint32_t *vertices, uint64_t n,
                         const uint8_t *data, prt_cache_chunk_t *out, size_t *n_out,
                         prt_err_t *err);

/* Chunk c, completed by this run or being gathered, is to be gathered again from nothing (a
 * result in it was wrong): returns true and marks it absent; false (nothing changes) for a
 * chunk present from the start or absent. This function can't fail. */
bool chunks_forget(chunks_t *self, uint64_t c);

/* Frees the buffers of the gathered chunks passed on so far (once they are written). This
 * function can't fail. */
void chunks_release(chunks_t *self);

#endif
