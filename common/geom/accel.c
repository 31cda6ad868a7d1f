/* accel.c: the accel interface: names, creation, and dispatch to the backends by tag. */
#include "accel_impl.h"

#include <stdlib.h>
#include <string.h>

static const char *const KIND_NAMES[] = {"embree", "grid", "brute"};

prt_rc_t prt_accel_kind_parse(const char *name, prt_accel_kind_t *kind, prt_err_t *err)
{
    if (name)
        for (int k = 0; k < 3; k++)
            if (strcmp(name, KIND_NAMES[k]) == 0) {
                *kind = (prt_accel_kind_t)k;
                return PRT_OK;
            }
    return prt_err_set(err, PRT_ERR_ARG, "unknown ray-casting backend '%s' (expected embree, grid or brute)",
                       name ? name : "(null)");
}

const char *prt_accel_kind_name(prt_accel_kind_t kind)
{
    if ((int)kind >= 0 && (int)kind < 3)
        return KIND_NAMES[kind];
    return "unknown";
}

bool prt_accel_kind_available(prt_accel_kind_t kind)
{
    switch (kind) {
    case PRT_ACCEL_EMBREE:
#ifdef HAVE_EMBREE
        return true;
#else
        return false;
#endif
    case PRT_ACCEL_GRID:
    case PRT_ACCEL_BRUTE:
        return true;
    }
    return false;
}

prt_accel_kind_t prt_accel_default(void)
{
    return prt_accel_kind_available(PRT_ACCEL_EMBREE) ? PRT_ACCEL_EMBREE : PRT_ACCEL_GRID;
}

prt_rc_t prt_accel_check_mesh(const prt_mesh_t *mesh, prt_err_t *err)
{
    if (!mesh || !mesh->positions || !mesh->triangles || mesh->triangle_count == 0)
        return prt_err_set(err, PRT_ERR_ARG, "ray casting needs a mesh with at least one triangle");
    if (mesh->triangle_count > (size_t)UINT32_MAX - 1)
        return prt_err_set(err, PRT_ERR_ARG, "mesh has %zu triangles, more than ray casting supports",
                           mesh->triangle_count);
    for (size_t k = 0; k < 3 * mesh->triangle_count; k++)
        if (mesh->triangles[k] >= mesh->vertex_count)
            return prt_err_set(err, PRT_ERR_ARG, "triangle %zu: vertex index %u out of range (%zu vertices)",
                               k / 3, mesh->triangles[k], mesh->vertex_count);
    return PRT_OK;
}

prt_rc_t prt_accel_new(prt_accel_kind_t kind, const prt_mesh_t *mesh, prt_accel_t **out,
                       prt_err_t *err)
{
    *out = NULL;
    prt_rc_t rc = prt_accel_check_mesh(mesh, err);
    if (rc != PRT_OK)
        return rc;
    prt_accel_t *self = calloc(1, sizeof *self);
    if (!self)
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the ray-casting structure");
    self->kind = kind;
    for (int i = 0; i < 3; i++) {
        self->lo[i] = INFINITY;
        self->hi[i] = -INFINITY;
    }
    for (size_t k = 0; k < 3 * mesh->triangle_count; k++) {
        const float *p = mesh->positions + 3 * (size_t)mesh->triangles[k];
        for (int i = 0; i < 3; i++) {
            if (p[i] < self->lo[i]) self->lo[i] = p[i];
            if (p[i] > self->hi[i]) self->hi[i] = p[i];
        }
    }
    switch (kind) {
    case PRT_ACCEL_EMBREE: rc = prt_embree_build(mesh, (prt_embree_t **)&self->impl, err); break;
    case PRT_ACCEL_GRID: rc = prt_grid_build(mesh, (prt_grid_t **)&self->impl, err); break;
    case PRT_ACCEL_BRUTE: rc = prt_brute_build(mesh, (prt_brute_t **)&self->impl, err); break;
    default: rc = prt_err_set(err, PRT_ERR_ARG, "unknown ray-casting backend %d", (int)kind); break;
    }
    if (rc != PRT_OK)
        goto fail;
    *out = self;
    return PRT_OK;
fail:
    free(self);
    return rc;
}

prt_rc_t prt_accel_new_by_name(const char *name, const prt_mesh_t *mesh, prt_accel_t **out,
                               prt_err_t *err)
{
    prt_accel_kind_t kind = PRT_ACCEL_GRID;
    *out = NULL;
    prt_rc_t rc = prt_accel_kind_parse(name, &kind, err);
    if (rc != PRT_OK)
        return rc;
    return prt_accel_new(kind, mesh, out, err);
}

void prt_accel_destroy(prt_accel_t **self_p)
{
    if (!self_p || !*self_p)
        return;
    prt_accel_t *self = *self_p;
    switch (self->kind) {
    case PRT_ACCEL_EMBREE: prt_embree_free(self->impl); break;
    case PRT_ACCEL_GRID: prt_grid_free(self->impl); break;
    case PRT_ACCEL_BRUTE: prt_brute_free(self->impl); break;
    }
    free(self);
    *self_p = NULL;
}

prt_accel_kind_t prt_accel_kind(const prt_accel_t *self) { return self->kind; }

void prt_accel_bounds(const prt_accel_t *self, float lo[3], float hi[3])
{
    memcpy(lo, self->lo, sizeof self->lo);
    memcpy(hi, self->hi, sizeof self->hi);
}

void prt_accel_intersect(const prt_accel_t *self, const prt_ray_t *ray, prt_hit_t *hit)
{
    switch (self->kind) {
    case PRT_ACCEL_EMBREE: prt_embree_intersect(self->impl, ray, hit); return;
    case PRT_ACCEL_GRID: prt_grid_intersect(self->impl, ray, hit); return;
    case PRT_ACCEL_BRUTE: prt_brute_intersect(self->impl, ray, hit); return;
    }
}

bool prt_accel_occluded(const prt_accel_t *self, const prt_ray_t *ray)
{
    switch (self->kind) {
    case PRT_ACCEL_EMBREE: return prt_embree_occluded(self->impl, ray);
    case PRT_ACCEL_GRID: return prt_grid_occluded(self->impl, ray);
    case PRT_ACCEL_BRUTE: return prt_brute_occluded(self->impl, ray);
    }
    return false;
}

void prt_accel_intersect_batch(const prt_accel_t *self, const prt_ray_t *rays, size_t n,
                               prt_hit_t *hits)
{
    switch (self->kind) {
    case PRT_ACCEL_EMBREE:
        prt_embree_intersect_batch(self->impl, rays, n, hits);
        return;
    case PRT_ACCEL_GRID:
        for (size_t k = 0; k < n; k++)
            prt_grid_intersect(self->impl, rays + k, hits + k);
        return;
    case PRT_ACCEL_BRUTE:
        for (size_t k = 0; k < n; k++)
            prt_brute_intersect(self->impl, rays + k, hits + k);
        return;
    }
}

size_t prt_accel_occluded_fan(const prt_accel_t *self, const float org[3], float tnear,
                              float tfar, const float *dirs, size_t n, uint8_t *occluded)
{
    switch (self->kind) {
    case PRT_ACCEL_EMBREE:
        return prt_embree_occluded_fan(self->impl, org, tnear, tfar, dirs, n, occluded);
    case PRT_ACCEL_GRID:
        return prt_grid_occluded_fan(self->impl, org, tnear, tfar, dirs, n, occluded);
    case PRT_ACCEL_BRUTE: {
        size_t hits = 0;
        prt_ray_t ray = {{org[0], org[1], org[2]}, tnear, {0, 0, 0}, tfar};
        for (size_t k = 0; k < n; k++) {
            memcpy(ray.dir, dirs + 3 * k, sizeof ray.dir);
            occluded[k] = prt_brute_occluded(self->impl, &ray);
            hits += occluded[k];
        }
        return hits;
    }
    }
    return 0;
}
