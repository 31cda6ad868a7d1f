/* camera.c: pinhole camera frame, pixel rays and automatic framing. */
#include "camera.h"

#include "mesh.h"

#include <math.h>
#include <stddef.h>

static const double PI = 3.14159265358979323846;

static double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void cross3(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* Normalises a in place; returns its former length. */
static double normalize3(double a[3])
{
    double n = sqrt(dot3(a, a));
    if (n > 0)
        for (int i = 0; i < 3; i++)
            a[i] /= n;
    return n;
}

static int finite3(const double a[3]) { return isfinite(a[0]) && isfinite(a[1]) && isfinite(a[2]); }

prt_rc_t prt_camera_frame(const prt_camera_t *cam, prt_camera_frame_t *frame, prt_err_t *err)
{
    if (cam->width == 0 || cam->height == 0)
        return prt_err_set(err, PRT_ERR_ARG, "camera: image size %ux%u is empty", cam->width, cam->height);
    if (!(cam->fov_y_deg > 0 && cam->fov_y_deg < 180))
        return prt_err_set(err, PRT_ERR_ARG, "camera: vertical field of view %g degrees is outside (0, 180)",
                           cam->fov_y_deg);
    if (!finite3(cam->eye) || !finite3(cam->look_at) || !finite3(cam->up))
        return prt_err_set(err, PRT_ERR_ARG, "camera: eye, look-at or up is not finite");
    for (int i = 0; i < 3; i++)
        if (fabs(cam->eye[i]) > PRT_COORD_MAX || fabs(cam->look_at[i]) > PRT_COORD_MAX)
            return prt_err_set(err, PRT_ERR_ARG, "camera: eye or look-at has a coordinate beyond "
                               "the limit |x| <= %g", PRT_COORD_MAX);
    double f[3] = {cam->look_at[0] - cam->eye[0], cam->look_at[1] - cam->eye[1], cam->look_at[2] - cam->eye[2]};
    if (!(normalize3(f) > 0))
        return prt_err_set(err, PRT_ERR_ARG, "camera: the eye is at the look-at point");
    double r[3], u[3];
    cross3(f, cam->up, r);
    double up_len = sqrt(dot3(cam->up, cam->up));
    if (!(normalize3(r) > 1e-9 * up_len) || up_len == 0)
        return prt_err_set(err, PRT_ERR_ARG, "camera: up (%g, %g, %g) is zero or parallel to the view direction",
                           cam->up[0], cam->up[1], cam->up[2]);
    cross3(r, f, u);
    double h = tan(0.5 * cam->fov_y_deg * PI / 180.0);
    double w = h * (double)cam->width / (double)cam->height;
    for (int i = 0; i < 3; i++) {
        frame->eye[i] = cam->eye[i];
        frame->corner[i] = f[i] - w * r[i] + h * u[i];
        frame->dx[i] = 2.0 * w / (double)cam->width * r[i];
        frame->dy[i] = -2.0 * h / (double)cam->height * u[i];
    }
    frame->width = cam->width;
    frame->height = cam->height;
    return PRT_OK;
}

void prt_camera_ray(const prt_camera_frame_t *frame, double px, double py, float org[3],
                    float dir[3])
{
    double d[3];
    for (int i = 0; i < 3; i++)
        d[i] = frame->corner[i] + px * frame->dx[i] + py * frame->dy[i];
    normalize3(d);
    for (int i = 0; i < 3; i++) {
        org[i] = (float)frame->eye[i];
        dir[i] = (float)d[i];
    }
}

prt_rc_t prt_camera_auto(const float lo[3], const float hi[3], double fov_y_deg,
                         uint32_t width, uint32_t height, const double view_dir[3],
                         const double up[3], prt_camera_t *cam, prt_err_t *err)
{
    double c[3], r2 = 0;
    for (int i = 0; i < 3; i++) {
        if (!isfinite(lo[i]) || !isfinite(hi[i]) || !(lo[i] <= hi[i]))
            return prt_err_set(err, PRT_ERR_ARG, "camera: bounding box is empty or not finite");
        c[i] = 0.5 * ((double)lo[i] + (double)hi[i]);
        r2 += 0.25 * ((double)hi[i] - lo[i]) * ((double)hi[i] - lo[i]);
    }
    double radius = sqrt(r2);
    if (!(radius > 0))
        return prt_err_set(err, PRT_ERR_ARG, "camera: bounding box has zero size");
    if (!(fov_y_deg > 0 && fov_y_deg < 180))
        return prt_err_set(err, PRT_ERR_ARG, "camera: vertical field of view %g degrees is outside (0, 180)", fov_y_deg);
    if (width == 0 || height == 0)
        return prt_err_set(err, PRT_ERR_ARG, "camera: image size %ux%u is empty", width, height);
    double v[3] = {0, 0, 1}, u[3] = {0, 1, 0};
    if (view_dir)
        for (int i = 0; i < 3; i++)
            v[i] = view_dir[i];
    if (up)
        for (int i = 0; i < 3; i++)
            u[i] = up[i];
    if (!finite3(v) || !(normalize3(v) > 0))
        return prt_err_set(err, PRT_ERR_ARG, "camera: view direction is zero or not finite");
    double x[3];
    cross3(v, u, x);
    if (!finite3(u) || !(normalize3(x) > 1e-6 * sqrt(dot3(u, u)))) {
        /* up is parallel to the view (or zero): take the axis least aligned with it. */
        int k = fabs(v[0]) <= fabs(v[1]) && fabs(v[0]) <= fabs(v[2]) ? 0 : fabs(v[1]) <= fabs(v[2]) ? 1 : 2;
        u[0] = u[1] = u[2] = 0;
        u[k] = 1;
    }
    double half_y = 0.5 * fov_y_deg * PI / 180.0;
    double half_x = atan(tan(half_y) * (double)width / (double)height);
    double half = half_x < half_y ? half_x : half_y;
    double dist = radius / sin(half);
    for (int i = 0; i < 3; i++) {
        cam->eye[i] = c[i] + dist * v[i];
        cam->look_at[i] = c[i];
        cam->up[i] = u[i];
    }
    cam->fov_y_deg = fov_y_deg;
    cam->width = width;
    cam->height = height;
    return PRT_OK;
}
