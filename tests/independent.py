"""A second, independent implementation of docs/semantics.md, written from the text.

It shares no code with `rsrl`: coordinates instead of state numbers, a dict Q-table, its own
map reader. It draws random numbers by the documented convention (one `random()` for the
ε test each learning step, one more for any choice among k > 1 candidates, candidate
floor(u*k) in action order), so it must agree with rsrl exactly on the same generator.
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


def run(text, alpha, epsilon, gamma, ep_rule, episodes, r_goal, r_rule, r_learn, max_steps, rng):
    m = read(text)
    q = {}
    value = lambda c, a: q.get((c, a), 0.0)  # noqa: E731
    out = []
    for ep in range(ep_rule + episodes):
        rule_phase = ep < ep_rule
        c, prev, n, ret = m["start"], None, 0, 0.0
        while True:
            if rule_phase:
                a = rule_move(m, c, prev, rng)
            elif rng.random() < epsilon:
                a = pick([0, 1, 2, 3], rng)
            else:
                best = max(value(c, b) for b in range(4))
                a = pick([b for b in range(4) if value(c, b) == best], rng)
            nxt = (c[0] + MOVES[a][0], c[1] + MOVES[a][1])
            if not free(m, nxt):
                nxt = c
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
    return out, q
