"""Plain-Python reference implementations shared by several test files (independent of the code
under test: loops over rows, no vectorized shortcuts)."""


def upcoming_rows(sim, s, n):
    """Satellite ``s``'s upcoming targets by a plain loop over its window rows: known, not imaged,
    next window not closed, ordered by that window's open time; the first ``n`` rows."""
    w, t = sim.windows, sim.t_s
    best = {}
    for row in range(w.sat_offsets[s], w.sat_offsets[s + 1]):
        j = int(w.target[row])
        if not sim.knowledge.known[s, j] or sim.knowledge.imaged[s, j] or w.t_close_s[row] <= t:
            continue
        if j not in best or w.t_open_s[row] < w.t_open_s[best[j]]:
            best[j] = row
    return sorted(best.values(), key=lambda r: (w.t_open_s[r], w.target[r]))[:n]
