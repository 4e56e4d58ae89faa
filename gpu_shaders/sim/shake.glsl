// Rigid lengths' SHAKE Newton step (constraints.shake_step) for constraints.glsl, all of it on
// the slot's lead thread (no barrier between it and the local shape pass before it): the
// strand's segments and residuals, its tridiagonal system solved by elimination
// (constraints.tridiagonal_solve), the step backtracked (constraints.backtracked), the vertices
// put back from the root along the segments found (the root plus their running sum, numpy's
// cumsum). The rows (segment j's at SIM_ROW(at, j)) are the lead's registers or shared memory
// (constraints.glsl's SIM_LEAD_ROWS); every loop over them runs SIM_ROWS times, the rows past
// the strand's m segments skipped, so that it unrolls.
#ifndef HP_SIM_SHAKE_GLSL
#define HP_SIM_SHAKE_GLSL
#if HP_SIM_SHAKE

const float SIM_FLT_MAX = 3.4028234663852886e38;  // |x| <= it: finite (NaN fails the test)

// Per row j: the segment's vector at the substep's start d_j (xyz) and rest length squared (w),
// kept over the substep's passes; in a pass, its vector now r_j and the elimination's (c_j,
// y_j), y_j then the step x_j; a trial's segment.
SIM_LEAD_ROWS(vec4, r_start);
SIM_LEAD_ROWS(vec3, r_segment);
SIM_LEAD_ROWS(vec2, r_elimination);
SIM_LEAD_ROWS(vec3, r_trial);

// The start rows of a strand of m segments (its points from `first`), once a substep: the
// substep's start positions are the previous ones (s_q) but the root's, where its pin puts it
// now (s_p: no constraint moves it).
void shake_start(uint m, uint first, uint at) {
    vec3 a = s_p[at];
    for (uint j = 0u; j < SIM_ROWS; ++j) {
        if (j < m) {
            vec3 b = s_q[at + j + 1u];
            float rest = sim_rest_segments[first + j].w;
            r_start[SIM_ROW(at, j)] = vec4(b - a, rest * rest);
            a = b;
        }
    }
}

// The segments now and Newton's step: row j is r_j . (lower d_{j-1}, diagonal w_j d_j, upper
// d_{j+1}) with the factors -2, 2, -2 (w_j = 1 + [j > 0]), the right side -residual_j. Returns
// the largest |residual|, or -1 (no step) where a pivot vanishes or is not finite, the step is
// not finite or a residual is NaN (numpy's max is NaN then: no trial is below it).
float shake_newton(uint m, uint at) {
    bool ok = true;
    float worst = 0.0;
    float c = 0.0;
    float y = 0.0;
    vec3 a = s_p[at];
    for (uint j = 0u; j < SIM_ROWS; ++j) {
        if (j < m) {
            vec3 b = s_p[at + j + 1u];
            vec3 r = b - a;
            a = b;
            vec4 start = r_start[SIM_ROW(at, j)];
            precise float residual = sim_dot(r, r) - start.w;
            ok = ok && !isnan(residual);
            worst = max(worst, abs(residual));
            vec3 d_next = j + 1u < m ? r_start[SIM_ROW(at, j + 1u)].xyz : vec3(0.0);
            vec3 d_prev = j > 0u ? r_start[SIM_ROW(at, j > 0u ? j - 1u : 0u)].xyz : vec3(0.0);
            float diagonal = (j == 0u ? 2.0 : 4.0) * sim_dot(r, start.xyz);
            float upper = -2.0 * sim_dot(r, d_next);
            float lower = -2.0 * sim_dot(r, d_prev);       // the factor of x_{j-1}
            precise float pivot = j == 0u ? diagonal : diagonal - lower * c;
            ok = ok && abs(pivot) > 1e-30 && abs(pivot) <= SIM_FLT_MAX;
            float safe = ok ? pivot : 1.0;
            c = upper / safe;
            precise float rhs = j == 0u ? -residual : -residual - lower * y;
            y = rhs / safe;
            r_segment[SIM_ROW(at, j)] = r;
            r_elimination[SIM_ROW(at, j)] = vec2(c, y);
        }
    }
    float x = 0.0;
    for (uint k = 0u; k < SIM_ROWS; ++k) {
        uint j = SIM_ROWS - 1u - k;
        if (j < m) {
            vec2 cy = r_elimination[SIM_ROW(at, j)];
            precise float back = j + 1u < m ? cy.y - cy.x * x : cy.y;
            x = back;
            ok = ok && abs(x) <= SIM_FLT_MAX;
            r_elimination[SIM_ROW(at, j)].y = x;
        }
    }
    return ok ? worst : -1.0;
}

// The segments after t times the step (constraints.chain_segments: r_j + w_j move_j -
// move_{j+1} - move_{j-1}, move = t x d) into r_trial; whether every residual is below `worst`.
bool shake_trial(uint m, uint at, float t, float worst) {
    bool below = true;
    vec3 move_prev = vec3(0.0);
    vec3 move = (t * r_elimination[SIM_ROW(at, 0u)].y) * r_start[SIM_ROW(at, 0u)].xyz;
    for (uint j = 0u; j < SIM_ROWS; ++j) {
        if (j < m) {
            bool next = j + 1u < m;
            uint k = next ? j + 1u : j;                      // (a row in range where there is none)
            vec3 move_next = next ? (t * r_elimination[SIM_ROW(at, k)].y) * r_start[SIM_ROW(at, k)].xyz : vec3(0.0);
            vec3 r = r_segment[SIM_ROW(at, j)] + (j == 0u ? 1.0 : 2.0) * move;
            if (next) r = r - move_next;
            if (j > 0u) r = r - move_prev;
            precise float residual = sim_dot(r, r) - r_start[SIM_ROW(at, j)].w;
            below = below && abs(residual) < worst;
            r_trial[SIM_ROW(at, j)] = r;
            move_prev = move;
            move = move_next;
        }
    }
    return below;
}

// One SHAKE step on the lead thread's strand of n vertices (shake_start filled its start rows):
// t = 1, 1/2, ... (HP_SIM_BACKTRACKS halvings at most), the first whose largest residual is
// below the current one, the segments as they are where none is (nor a step); then the
// vertices.
void shake_step(uint n, uint at) {
    uint m = n - 1u;
    float worst = shake_newton(m, at);
    bool found = false;
    float t = 1.0;
    for (int k = 0; k <= HP_SIM_BACKTRACKS; ++k) {
        if (worst >= 0.0 && !found) found = shake_trial(m, at, t, worst);
        t = t * 0.5;
    }
    vec3 root = s_p[at];
    vec3 sum = vec3(0.0);
    for (uint j = 0u; j < SIM_ROWS; ++j) {
        if (j < m) {
            sum = sum + (found ? r_trial[SIM_ROW(at, j)] : r_segment[SIM_ROW(at, j)]);
            s_p[at + j + 1u] = root + sum;
        }
    }
}

#endif
#endif
