// Blender's hair curves drawn as Blender evaluates them: a Catmull-Rom control segment cut into
// hp_curve_subdivisions pieces (1: the control polygon, as poly curves are), each piece's ends on
// the uniform Catmull-Rom spline through the segment's neighbours, the ends of a strand doubled
// (Blender's curve_catmull_rom.cc). The renderer picks the count per object and frame from the
// longest control segment's size on screen (render/curve_subdivision.py), so far hair is drawn
// exactly as its control polygon at no extra cost.
#ifndef HP_RASTER_CURVE_PIECES_GLSL
#define HP_RASTER_CURVE_PIECES_GLSL

#include "common/strand_layout.glsl"

uniform int hp_curve_subdivisions;   // pieces per control segment (1: the polygon)
uniform int hp_segment_total;        // segments in the object's buffer (neighbour lookups stay inside)

struct CurvePiece {
    int i0;           // the control segment's first point (its second follows)
    vec4 a;           // the piece's ends: position.xyz + diameter
    vec4 b;
    float t0;         // where they lie along the control segment (0..1)
    float t1;
};

vec3 catmull_rom(vec3 p0, vec3 p1, vec3 p2, vec3 p3, float t) {
    float s = 1.0 - t;
    return 0.5 * (p0 * (-t * s * s) + p1 * (2.0 + t * t * (3.0 * t - 5.0))
                  + p2 * (2.0 + s * s * (3.0 * s - 5.0)) + p3 * (-s * t * t));
}

// Piece `piece` of the object's segments: segment piece / n, part piece % n.
CurvePiece curve_piece(int piece) {
    int n = max(hp_curve_subdivisions, 1);
    int segment = piece / n;
    int part = piece - segment * n;
    CurvePiece c;
    c.i0 = segment_first_point(segment);
    vec4 p1 = point_position(c.i0);
    vec4 p2 = point_position(c.i0 + 1);
    c.t0 = float(part) / float(n);
    c.t1 = float(part + 1) / float(n);
    if (n == 1) {
        c.a = p1;
        c.b = p2;
        return c;
    }
    // A neighbour segment belongs to the strand exactly when it starts at the adjacent point.
    bool has_prev = segment > 0 && segment_first_point(segment - 1) == c.i0 - 1;
    bool has_next = segment + 1 < hp_segment_total && segment_first_point(segment + 1) == c.i0 + 1;
    vec3 p0 = has_prev ? point_position(c.i0 - 1).xyz : p1.xyz;
    vec3 p3 = has_next ? point_position(c.i0 + 2).xyz : p2.xyz;
    c.a = vec4(catmull_rom(p0, p1.xyz, p2.xyz, p3, c.t0), mix(p1.w, p2.w, c.t0));
    c.b = vec4(catmull_rom(p0, p1.xyz, p2.xyz, p3, c.t1), mix(p1.w, p2.w, c.t1));
    return c;
}

#endif
