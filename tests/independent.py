"""A second, independent implementation of docs/semantics.md, written from the text.

It shares no code with `rsrl`: coordinates instead of state numbers, a dict Q-table, its own
map reader. It draws random numbers by the documented convention (one `random()` for the
ε test each learning step, one more for any choice among k > 1 candidates, candidate
floor(u*k) in action order), so it must agree with rsrl exactly on the same generator.
Besides the paper's rules and methods it has the baselines (random trials, heuristic and
optimistic initial Q), the wall-following and tabu rules and the final greedy route's length.
"""

from __future__ import annotations

MOVES = [(0, 1), (0, -1), (-1, 0), (1, 0)]


def read(text):
    rows = [r for r in text.splitlines() if r]
    h = len(rows)
    walls, start, goal = set(), None, None
    for r, row in enumerate(rows):
        for x, ch in enumerate(row):
            y = h - 1 - r
            if ch == "#":
                walls.add((x, y))
            if ch == "S":
                start = (x, y)
            if ch == "G":
                goal = (x, y)
    return {"w": len(rows[0]), "h": h, "walls": walls, "start": start, "goal": goal}


def free(m, c):
    return 0 <= c[0] < m["w"] and 0 <= c[1] < m["h"] and c not in m["walls"]


def pick(options, rng):
    return (
        options[0]
        if len(options) == 1
        else options[min(int(rng.random() * len(options)), len(options) - 1)]
    )


def rule_move(m, c, prev, rng):
    open_moves = [a for a in range(4) if free(m, (c[0] + MOVES[a][0], c[1] + MOVES[a][1]))]
    if len(open_moves) == 4:
        dx, dy = m["goal"][0] - c[0], m["goal"][1] - c[1]
        horizontal = 3 if dx > 0 else 2
        vertical = 0 if dy > 0 else 1
        if abs(dx) != abs(dy):
            return horizontal if abs(dx) > abs(dy) else vertical
        return pick([vertical, horizontal], rng)
    if len(open_moves) == 1:
        return open_moves[0]
    return pick([a for a in open_moves if (c[0] + MOVES[a][0], c[1] + MOVES[a][1]) != prev], rng)


def step(m, c, a):
    nxt = (c[0] + MOVES[a][0], c[1] + MOVES[a][1])
    return nxt if free(m, nxt) else c


def dist(m, c):
    return abs(m["goal"][0] - c[0]) + abs(m["goal"][1] - c[1])


TURN_LEFT = {0: 2, 2: 1, 1: 3, 3: 0}  # up -> left -> down -> right -> up
TURN_RIGHT = {b: a for a, b in TURN_LEFT.items()}


def wall_move(m, c, mem, rng):
    d = dist(m, c)
    if mem["follow"] and d < mem["hit"]:
        mem["follow"] = False
    if not mem["follow"]:
        dx, dy = m["goal"][0] - c[0], m["goal"][1] - c[1]
        h = 3 if dx > 0 else 2
        v = 0 if dy > 0 else 1
        if abs(dx) == abs(dy):
            both = [a for a in (v, h) if step(m, c, a) != c]
            if both:
                return pick(both, rng)
            wall = v
        else:
            main, side = (h, v) if abs(dx) > abs(dy) else (v, h)
            if step(m, c, main) != c:
                return main
            if (dy if main == h else dx) != 0 and step(m, c, side) != c:
                return side
            wall = main
        mem["follow"], mem["hit"], mem["heading"] = True, d, TURN_RIGHT[wall]
    h = mem["heading"]
    for a in (TURN_LEFT[h], h, TURN_RIGHT[h], TURN_RIGHT[TURN_RIGHT[h]]):
        if step(m, c, a) != c:
            mem["heading"] = a
            return a
    return None


def tabu_move(m, c, visits, rng):
    options = [a for a in range(4) if step(m, c, a) != c]
    key = {a: (visits.get(step(m, c, a), 0), dist(m, step(m, c, a))) for a in options}
    best = min(key.values())
    return pick([a for a in options if key[a] == best], rng)


def route(m, q):
    c, seen, n = m["start"], {m["start"]}, 0
    while c != m["goal"]:
        if n >= m["w"] * m["h"]:
            return -1
        a = max(range(4), key=lambda b: (q[(c, b)], -b))
        c, n = step(m, c, a), n + 1
        if c in seen:
            return -1
        seen.add(c)
    return n


def run(
    text, alpha, epsilon, gamma, ep_rule, episodes, r_goal, r_rule, r_learn, max_steps, rng,
    method="rsrl", rules="paper", scale=1.0, q0=1000.0,
):  # fmt: skip
    m = read(text)
    cells = [(x, y) for x in range(m["w"]) for y in range(m["h"])]
    if method == "heuristic-init":
        q = {(c, a): -scale * dist(m, step(m, c, a)) for c in cells for a in range(4)}
    else:
        q = {(c, a): q0 if method == "optimistic-init" else 0.0 for c in cells for a in range(4)}
    value = lambda c, a: q[(c, a)]  # noqa: E731
    out = []
    for ep in range(ep_rule + episodes):
        rule_phase = ep < ep_rule
        c, prev, n, ret = m["start"], None, 0, 0.0
        mem, visits = {"follow": False}, {m["start"]: 1}
        while True:
            if rule_phase and method == "random-trials":
                a = pick([0, 1, 2, 3], rng)
            elif rule_phase and rules == "wall-follow":
                a = wall_move(m, c, mem, rng)
            elif rule_phase and rules == "tabu":
                a = tabu_move(m, c, visits, rng)
            elif rule_phase:
                a = rule_move(m, c, prev, rng)
            elif rng.random() < epsilon:
                a = pick([0, 1, 2, 3], rng)
            else:
                best = max(value(c, b) for b in range(4))
                a = pick([b for b in range(4) if value(c, b) == best], rng)
            nxt = (c[0] + MOVES[a][0], c[1] + MOVES[a][1])
            if not free(m, nxt):
                nxt = c
            visits[nxt] = visits.get(nxt, 0) + 1
            n += 1
            done = nxt == m["goal"]
            r = r_goal if done else (r_rule if rule_phase else r_learn)
            target = r if done else r + gamma * max(value(nxt, b) for b in range(4))
            q[(c, a)] = (1 - alpha) * value(c, a) + alpha * target
            ret += r
            prev, c = c, nxt
            if done or n >= max_steps:
                out.append((n, ret, done, not done))
                break
    return out, q, route(m, q)
