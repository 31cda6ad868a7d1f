/* camera.h: the pinhole camera of the renderer: eye, look-at point, up vector, vertical field
 * of view and image size, the ray through a pixel, and automatic framing of a model.
 *
 * Image conventions: pixel (x, y) covers [x, x+1) x [y, y+1) in image coordinates, its ray
 * goes through the centre (x + 0.5, y + 0.5); row 0 is the top of the image, x grows to the
 * right. Directions are unit vectors in world space. */
#ifndef PRT_CAMERA_H
#define PRT_CAMERA_H

#include "prt_error.h"

#include <stdint.h>

/* The camera settings (part of a render's cache key). */
typedef struct prt_camera {
    double eye[3];     /* centre of projection */
    double look_at[3]; /* the point seen at the centre of the image */
    double up[3];      /* world "up": the image's vertical is its part orthogonal to the view */
    double fov_y_deg;  /* vertical field of view in degrees, in (0, 180) */
    uint32_t width;    /* image width in pixels, > 0 */
    uint32_t height;   /* image height in pixels, > 0 */
} prt_camera_t;

/* A camera turned into vectors for fast ray generation (see prt_camera_frame). */
typedef struct prt_camera_frame {
    double eye[3];     /* ray origin */
    double corner[3];  /* unnormalised direction through image point (0, 0), the top-left corner */
    double dx[3];      /* change of that direction per pixel to the right */
    double dy[3];      /* change of that direction per pixel downwards */
    uint32_t width;    /* image width in pixels */
    uint32_t height;   /* image height in pixels */
} prt_camera_frame_t;

/* Checks cam and fills *frame. Returns PRT_OK, or PRT_ERR_ARG (zero size, fov outside
 * (0, 180), eye at the look-at point, up parallel to the view direction, non-finite
 * values, an eye or look-at coordinate beyond PRT_COORD_MAX of mesh.h) with a message. */
prt_rc_t prt_camera_frame(const prt_camera_t *cam, prt_camera_frame_t *frame, prt_err_t *err);

/* The ray through image point (px, py) (pixel (x, y)'s centre is (x + 0.5, y + 0.5)):
 * origin the eye, dir a unit vector. This function can't fail. */
void prt_camera_ray(const prt_camera_frame_t *frame, double px, double py, float org[3],
                    float dir[3]);

/* Frames the bounding sphere of the box [lo, hi] (centre the box's, radius half its diagonal)
 * from direction view_dir (centre towards eye; NULL: +z) with up (NULL: +y; another axis when
 * parallel), at the distance where the sphere just fits both fields of view (the horizontal
 * from width / height). Fills *cam and returns PRT_OK, or PRT_ERR_ARG (an empty or non-finite
 * box, fov outside (0, 180), zero size, a zero view_dir). */
prt_rc_t prt_camera_auto(const float lo[3], const float hi[3], double fov_y_deg,
                         uint32_t width, uint32_t height, const double view_dir[3],
                         const double up[3], prt_camera_t *cam, prt_err_t *err);

#endif
