/* Host timing of the C controller (fmus/ftadrc_controller/ftadrc.c) over recorded sensor data,
 * and its deviation from the recorded (double, simulated) duties. Built and run by
 * bench/bench_ftadrc_c.py:  ftadrc_c_timing <sensors.csv> <algorithm 0|1> <repetitions>
 * Prints one line: samples, best ns per sample, max and RMS |duty - recorded|.
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "ftadrc.h"

#define COLUMNS 15
#define MAX_SAMPLES 200000

static double data[MAX_SAMPLES][COLUMNS];

int main(int argc, char **argv)
{
    ftadrc_params p;
    ftadrc_controller c;
    ftadrc_outputs out;
    static ftadrc_real in[MAX_SAMPLES][10];
    char line[2048];
    long n = 0, k;
    int rep, reps = argc > 3 ? atoi(argv[3]) : 5, i;
    double best = 1e30, max_d = 0.0, sum2 = 0.0, sink = 0.0;
    FILE *f = fopen(argv[1], "r");
    if (!f || !fgets(line, sizeof line, f))
        return 2;
    while (n < MAX_SAMPLES && fgets(line, sizeof line, f)) {
        char *s = line, *end;
        for (i = 0; i < COLUMNS; i++) {
            data[n][i] = strtod(s, &end);
            s = (*end == ',') ? end + 1 : end;
        }
        for (i = 0; i < 10; i++)
            in[n][i] = (ftadrc_real)data[n][1 + i];
        n++;
    }
    fclose(f);
    ftadrc_default_params(&p);
    p.algorithm = argc > 2 ? atoi(argv[2]) : 0;
    for (rep = 0; rep < reps; rep++) {
        struct timespec t0, t1;
        double ns;
        if (ftadrc_init(&c, &p) != FTADRC_OK)
            return 2;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (k = 0; k < n; k++) {
            ftadrc_sample(&c, in[k], in[k] + 3, in[k] + 6, in[k][9], &out);
            sink += (double)out.duty[0];
        }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        ns = ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / (double)n;
        if (ns < best)
            best = ns;
    }
    ftadrc_init(&c, &p);
    for (k = 0; k < n; k++) {
        ftadrc_sample(&c, in[k], in[k] + 3, in[k] + 6, in[k][9], &out);
        for (i = 0; i < 4; i++) {
            double d = fabs((double)out.duty[i] - data[k][11 + i]);
            if (d > max_d)
                max_d = d;
            sum2 += d * d;
        }
    }
    printf("%ld %.1f %.3g %.3g %d\n", n, best, max_d, sqrt(sum2 / (4.0 * (double)n)),
           sink > 0.0);
    return 0;
}
