/* degree.h: the SH degree L of a bake, a render and the wire: N = (L+1)^2 coefficients of light
 * (METHOD.md section 2), the occlusion's to 2L. One word (degree), one type (int), one limit. */
#ifndef PRT_DEGREE_H
#define PRT_DEGREE_H

/* The highest degree L: N = 289, and the occlusion's coefficients to 32 (1089 a vertex). */
#define PRT_MAX_DEGREE 16

#endif
