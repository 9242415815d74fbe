/* The limit the engine is measured against: tabular Q-learning on a grid map as a plain C loop.

   The semantics of rsrl's learning phase (docs/semantics.md): actions 0 up (y+1), 1 down, 2 left,
   3 right; a move into an obstacle or off the grid stays and is a step; the step entering the
   goal ends the episode with r_goal, every other step earns r_step; at most max_steps steps.
   Epsilon-greedy on Q: with probability epsilon one of the four actions uniformly, else a greedy
   one, ties broken uniformly; Q(s,a) <- (1-alpha) Q(s,a) + alpha (r + gamma max Q(s',.)), the
   future 0 on the goal. Random numbers are doubles from PCG64 (numpy's default bit generator),
   one per draw as the engine draws them.

   Usage: limit MAP_FILE SEEDS EPISODES ALPHA EPSILON GAMMA R_GOAL R_STEP MAX_STEPS
   Prints: steps, CPU seconds of the runs (map reading excluded), a checksum of the returns. */

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct {
    __uint128_t state, increment;
} pcg64;

static inline uint64_t pcg64_next(pcg64 *g) {
    const __uint128_t multiplier =
        ((__uint128_t)0x2360ed051fc65da4ULL << 64) | 0x4385df649fccf645ULL;
    g->state = g->state * multiplier + g->increment;
    uint64_t high = (uint64_t)(g->state >> 64), low = (uint64_t)g->state;
    unsigned rotation = (unsigned)(high >> 58);
    uint64_t value = high ^ low;
    return (value >> rotation) | (value << ((-rotation) & 63));
}

static inline double uniform(pcg64 *g) { return (pcg64_next(g) >> 11) * (1.0 / 9007199254740992.0); }

static inline int choose(int k, pcg64 *g) {
    if (k == 1) return 0;
    int pick = (int)(uniform(g) * k);
    return pick < k - 1 ? pick : k - 1;
}

int main(int argc, char **argv) {
    if (argc != 10) {
        fprintf(stderr, "usage: %s MAP SEEDS EPISODES ALPHA EPSILON GAMMA R_GOAL R_STEP MAX_STEPS\n",
                argv[0]);
        return 2;
    }
    FILE *file = fopen(argv[1], "r");
    if (!file) { perror(argv[1]); return 2; }
    char rows[256][258];
    int height = 0, width = 0;
    while (height < 256 && fgets(rows[height], sizeof rows[height], file)) {
        rows[height][strcspn(rows[height], "\r\n")] = 0;
        if (rows[height][0] == 0) continue;
        width = (int)strlen(rows[height]);
        height++;
    }
    fclose(file);
    int n = width * height, start = -1, goal = -1;
    int (*next)[4] = malloc(sizeof(int[4]) * n);
    double (*q)[4] = malloc(sizeof(double[4]) * n);
    char *free_cell = malloc(n);
    for (int row = 0; row < height; row++)
        for (int x = 0; x < width; x++) {
            int y = height - 1 - row, s = y * width + x;
            char c = rows[row][x];
            free_cell[s] = c != '#';
            if (c == 'S') start = s;
            if (c == 'G') goal = s;
        }
    for (int s = 0; s < n; s++) {
        int x = s % width, y = s / width;
        int to[4] = {y + 1 < height ? s + width : -1, y > 0 ? s - width : -1,
                     x > 0 ? s - 1 : -1, x + 1 < width ? s + 1 : -1};
        for (int a = 0; a < 4; a++) next[s][a] = (to[a] >= 0 && free_cell[to[a]]) ? to[a] : s;
    }
    long seeds = atol(argv[2]), episodes = atol(argv[3]), max_steps = atol(argv[9]);
    double alpha = atof(argv[4]), epsilon = atof(argv[5]), gamma = atof(argv[6]);
    double r_goal = atof(argv[7]), r_step = atof(argv[8]);

    struct timespec begin, end;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &begin);
    long total_steps = 0;
    double checksum = 0.0;
    for (long seed = 0; seed < seeds; seed++) {
        pcg64 g = {((__uint128_t)(seed + 1) << 64) ^ 0x853c49e6748fea9bULL, 0xda3e39cb94b95bdbULL | 1};
        memset(q, 0, sizeof(double[4]) * n);
        for (long episode = 0; episode < episodes; episode++) {
            int state = start;
            long steps = 0;
            double total = 0.0;
            while (1) {
                int action;
                if (uniform(&g) < epsilon) {
                    action = choose(4, &g);
                } else {
                    double *v = q[state];
                    double best = v[0];
                    for (int a = 1; a < 4; a++) best = v[a] > best ? v[a] : best;
                    int ties = (v[0] == best) + (v[1] == best) + (v[2] == best) + (v[3] == best);
                    int pick = ties == 1 ? 0 : choose(ties, &g);
                    action = 0;
                    for (int a = 0; a < 4; a++)
                        if (v[a] == best && pick-- == 0) { action = a; break; }
                }
                int following = next[state][action];
                steps++;
                int terminal = following == goal;
                double reward = terminal ? r_goal : r_step, future = 0.0;
                if (!terminal) {
                    double *w = q[following];
                    future = w[0];
                    for (int a = 1; a < 4; a++) future = w[a] > future ? w[a] : future;
                }
                q[state][action] = (1.0 - alpha) * q[state][action] + alpha * (reward + gamma * future);
                total += reward;
                state = following;
                if (terminal || steps >= max_steps) break;
            }
            total_steps += steps;
            checksum += total;
        }
    }
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &end);
    double seconds = (end.tv_sec - begin.tv_sec) + 1e-9 * (end.tv_nsec - begin.tv_nsec);
    printf("%ld %.6f %.6f\n", total_steps, seconds, checksum);
    free(next); free(q); free(free_cell);
    return 0;
}
