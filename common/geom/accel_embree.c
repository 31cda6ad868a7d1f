/* accel_embree.c: the Embree 3 backend. One device per accel, one scene built once with
 * medium build quality (on the bunny it traces as fast as high quality and builds in a fifth
 * of the time), then shared read-only by every thread. Closest hit through rtcIntersect1
 * (rtcIntersect16 packets for batches), occlusion through rtcOccluded1 and, for rays from
 * one origin, rtcOccluded16 packets.
 * Embree's error callback is turned into a prt_rc_t and message at build time.
 *
 * This is the only file (with accel.c) that knows whether Embree was found: without
 * HAVE_EMBREE, prt_embree_build returns PRT_ERR_UNSUPPORTED. */
#include "accel_impl.h"

#include <stdlib.h>
#include <string.h>

#ifdef HAVE_EMBREE

#include "vertex_order.h"

#include <embree3/rtcore.h>

struct prt_embree {
    RTCDevice device; /* the Embree device, owned */
    RTCScene scene;   /* the committed scene holding one triangle geometry, owned */
    prt_err_t error;  /* the first error Embree reported through the callback */
};

/* Embree's error callback: keeps the first error in the accel's record. */
static void on_error(void *user, enum RTCError code, const char *str)
{
    prt_embree_t *self = user;
    if (self->error.rc != PRT_OK)
        return;
    prt_err_set(&self->error, code == RTC_ERROR_OUT_OF_MEMORY ? PRT_ERR_NOMEM : PRT_ERR_INTERNAL,
                "embree error %d: %s", (int)code, str ? str : "(no message)");
}

void prt_embree_free(prt_embree_t *self)
{
    if (!self)
        return;
    if (self->scene)
        rtcReleaseScene(self->scene);
    if (self->device)
        rtcReleaseDevice(self->device);
    free(self);
}

/* Embree's vertex buffer holds the vertices in Morton order (vertex_order.h, one window) and
 * its index buffer names them there: every triangle keeps its corners' coordinates in their
 * order and its primitive id, so the tree and every hit are the same, but the vertices of
 * triangles that lie together share cache lines. With the vertex jobs in the cast order too
 * (runtime.c), a ray meets vertices its vertex's neighbours just read: docs/kernels.md has
 * the figures. */
static prt_rc_t fill_buffers(const prt_mesh_t *mesh, float *vb, unsigned *ib, prt_err_t *err)
{
    size_t V = mesh->vertex_count;
    uint32_t *order = malloc(V * sizeof *order), *at = malloc(V * sizeof *at);
    prt_rc_t rc = order && at ? prt_vertex_order(mesh, (uint32_t)V, order, err)
                              : prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the embree "
                                            "backend's vertex order");
    for (size_t i = 0; !rc && i < V; i++) {
        at[order[i]] = (uint32_t)i;
        memcpy(vb + 3 * i, mesh->positions + 3 * (size_t)order[i], 3 * sizeof *vb);
    }
    for (size_t t = 0; !rc && t < 3 * mesh->triangle_count; t++) ib[t] = at[mesh->triangles[t]];
    free(order);
    free(at);
    return rc;
}

prt_rc_t prt_embree_build(const prt_mesh_t *mesh, prt_embree_t **out, prt_err_t *err)
{
    prt_rc_t rc;
    RTCGeometry geom = NULL;
    prt_embree_t *self = calloc(1, sizeof *self);
    if (!self)
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the embree backend");
    self->device = rtcNewDevice(NULL);
    if (!self->device) {
        rc = prt_err_set(err, PRT_ERR_INTERNAL, "embree: rtcNewDevice failed (error %d)",
                         (int)rtcGetDeviceError(NULL));
        goto fail;
    }
    rtcSetDeviceErrorFunction(self->device, on_error, self);
    self->scene = rtcNewScene(self->device);
    geom = rtcNewGeometry(self->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    if (!self->scene || !geom)
        goto embree_fail;
    /* Embree's own buffers (padded as it requires), filled from the mesh. */
    float *vb = rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                        3 * sizeof(float), mesh->vertex_count);
    unsigned *ib = rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                           3 * sizeof(unsigned), mesh->triangle_count);
    if (!vb || !ib)
        goto embree_fail;
    if ((rc = fill_buffers(mesh, vb, ib, err)) != PRT_OK) goto fail;
    rtcSetGeometryBuildQuality(geom, RTC_BUILD_QUALITY_MEDIUM);
    rtcCommitGeometry(geom);
    rtcAttachGeometry(self->scene, geom);
    rtcReleaseGeometry(geom);
    geom = NULL;
    rtcSetSceneBuildQuality(self->scene, RTC_BUILD_QUALITY_MEDIUM);
    /* Robust (watertight) traversal: without it a ray through an edge two triangles share
     * can miss both, and a camera ray along a sphere's meridian then sees the back face. */
    rtcSetSceneFlags(self->scene, RTC_SCENE_FLAG_ROBUST);
    rtcCommitScene(self->scene);
    if (self->error.rc != PRT_OK)
        goto embree_fail;
    *out = self;
    return PRT_OK;
embree_fail:
    if (self->error.rc != PRT_OK)
        rc = prt_err_set(err, self->error.rc, "%s", self->error.msg);
    else
        rc = prt_err_set(err, PRT_ERR_INTERNAL, "embree: scene construction failed (error %d)",
                         (int)rtcGetDeviceError(self->device));
fail:
    if (geom)
        rtcReleaseGeometry(geom);
    prt_embree_free(self);
    return rc;
}

void prt_embree_intersect(const prt_embree_t *self, const prt_ray_t *ray, prt_hit_t *hit)
{
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRayHit rh;
    rh.ray.org_x = ray->org[0];
    rh.ray.org_y = ray->org[1];
    rh.ray.org_z = ray->org[2];
    rh.ray.tnear = ray->tnear;
    rh.ray.dir_x = ray->dir[0];
    rh.ray.dir_y = ray->dir[1];
    rh.ray.dir_z = ray->dir[2];
    rh.ray.time = 0.0f;
    rh.ray.tfar = ray->tfar;
    rh.ray.mask = UINT32_MAX;
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(self->scene, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) {
        hit->triangle = PRT_NO_HIT;
        hit->t = ray->tfar;
        hit->u = hit->v = 0.0f;
    } else {
        hit->triangle = rh.hit.primID;
        hit->t = rh.ray.tfar;
        hit->u = rh.hit.u;
        hit->v = rh.hit.v;
    }
}

bool prt_embree_occluded(const prt_embree_t *self, const prt_ray_t *ray)
{
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRay r;
    r.org_x = ray->org[0];
    r.org_y = ray->org[1];
    r.org_z = ray->org[2];
    r.tnear = ray->tnear;
    r.dir_x = ray->dir[0];
    r.dir_y = ray->dir[1];
    r.dir_z = ray->dir[2];
    r.time = 0.0f;
    r.tfar = ray->tfar;
    r.mask = UINT32_MAX;
    r.id = 0;
    r.flags = 0;
    rtcOccluded1(self->scene, &ctx, &r);
    return r.tfar < 0.0f; /* Embree sets tfar to -inf on a hit */
}

void prt_embree_intersect_batch(const prt_embree_t *self, const prt_ray_t *rays, size_t n,
                                prt_hit_t *hits)
{
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    struct RTCRayHit16 rh;
    _Alignas(64) int valid[16]; /* Embree loads the mask as one aligned vector */
    for (size_t k = 0; k < n; k += 16) {
        size_t m = n - k < 16 ? n - k : 16;
        for (size_t i = 0; i < 16; i++) {
            const prt_ray_t *r = rays + k + (i < m ? i : 0);
            valid[i] = i < m ? -1 : 0;
            rh.ray.org_x[i] = r->org[0];
            rh.ray.org_y[i] = r->org[1];
            rh.ray.org_z[i] = r->org[2];
            rh.ray.tnear[i] = r->tnear;
            rh.ray.dir_x[i] = r->dir[0];
            rh.ray.dir_y[i] = r->dir[1];
            rh.ray.dir_z[i] = r->dir[2];
            rh.ray.time[i] = 0.0f;
            rh.ray.tfar[i] = r->tfar;
            rh.ray.mask[i] = UINT32_MAX;
            rh.ray.id[i] = (unsigned)i;
            rh.ray.flags[i] = 0;
            rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
            rh.hit.primID[i] = RTC_INVALID_GEOMETRY_ID;
        }
        rtcIntersect16(valid, self->scene, &ctx, &rh);
        for (size_t i = 0; i < m; i++) {
            prt_hit_t *h = hits + k + i;
            if (rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID) {
                h->triangle = PRT_NO_HIT;
                h->t = rays[k + i].tfar;
                h->u = h->v = 0.0f;
            } else {
                h->triangle = rh.hit.primID[i];
                h->t = rh.ray.tfar[i];
                h->u = rh.hit.u[i];
                h->v = rh.hit.v[i];
            }
        }
    }
}

size_t prt_embree_occluded_fan(const prt_embree_t *self, const float org[3], float tnear,
                               float tfar, const float *dirs, size_t n, uint8_t *occluded)
{
    /* Packets of 16 rays from one vertex (bench-rays measures single rays and packets of 8
     * and 16 in its bare loop; 8 and 16 are within noise of each other on the bunny, single
     * rays some 20% slower). */
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRay16 r;
    _Alignas(64) int valid[16]; /* Embree loads the mask as one aligned vector */
    size_t hits = 0;
    /* The lanes that do not change from packet to packet. */
    for (int i = 0; i < 16; i++) {
        r.org_x[i] = org[0];
        r.org_y[i] = org[1];
        r.org_z[i] = org[2];
        r.tnear[i] = tnear;
        r.time[i] = 0.0f;
        r.mask[i] = UINT32_MAX;
        r.id[i] = (unsigned)i;
        r.flags[i] = 0;
    }
    for (size_t k = 0; k < n; k += 16) {
        size_t m = n - k < 16 ? n - k : 16;
        const float *d = dirs + 3 * k;
        for (size_t i = 0; i < 16; i++) {
            size_t j = i < m ? i : 0;
            valid[i] = i < m ? -1 : 0;
            r.dir_x[i] = d[3 * j];
            r.dir_y[i] = d[3 * j + 1];
            r.dir_z[i] = d[3 * j + 2];
            r.tfar[i] = tfar;
        }
        rtcOccluded16(valid, self->scene, &ctx, &r);
        for (size_t i = 0; i < m; i++) {
            uint8_t o = r.tfar[i] < 0.0f;
            occluded[k + i] = o;
            hits += o;
        }
    }
    return hits;
}

#else /* !HAVE_EMBREE */

struct prt_embree {
    int unused; /* never created */
};

prt_rc_t prt_embree_build(const prt_mesh_t *mesh, prt_embree_t **out, prt_err_t *err)
{
    (void)mesh;
    *out = NULL;
    return prt_err_set(err, PRT_ERR_UNSUPPORTED, "ray-casting backend 'embree' is not built in (Embree 3 was not found at build time)");
}

void prt_embree_free(prt_embree_t *self) { free(self); }

void prt_embree_intersect(const prt_embree_t *self, const prt_ray_t *ray, prt_hit_t *hit)
{
    (void)self;
    hit->triangle = PRT_NO_HIT;
    hit->t = ray->tfar;
    hit->u = hit->v = 0.0f;
}

bool prt_embree_occluded(const prt_embree_t *self, const prt_ray_t *ray)
{
    (void)self;
    (void)ray;
    return false;
}

void prt_embree_intersect_batch(const prt_embree_t *self, const prt_ray_t *rays, size_t n,
                                prt_hit_t *hits)
{
    for (size_t k = 0; k < n; k++)
        prt_embree_intersect(self, rays + k, hits + k);
}

size_t prt_embree_occluded_fan(const prt_embree_t *self, const float org[3], float tnear,
                               float tfar, const float *dirs, size_t n, uint8_t *occluded)
{
    (void)self;
    (void)org;
    (void)tnear;
    (void)tfar;
    (void)dirs;
    memset(occluded, 0, n);
    return 0;
}

#endif
