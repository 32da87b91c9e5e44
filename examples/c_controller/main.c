/* A plain C main loop driving the FTADRC controller (fmus/ftadrc_controller/ftadrc.h) with
 * recorded sensor data, as a flight computer's 1 kHz control task would.
 *
 *     make && ./ftadrc_replay sensors.csv          (or: make run)
 *
 * sensors.csv (record_sensors.py) holds, per sample, the measured attitude MRP and body rates
 * the simulated controller saw, the reference, and the duties it computed. The loop feeds the
 * same inputs to the C controller and prints its duties next to the recorded ones and the
 * largest difference: 0 in the double build (the same controller as simulated, bit for bit);
 * the float build (make FLOAT=1) shows single precision's deviation.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ftadrc.h"

#define COLUMNS 15               /* t, rho[3], omega[3], euler_ref[3], thrust_ref, duty[4] */

static int read_line(FILE *f, double v[COLUMNS])
{
    char line[1024], *p = line, *end;
    int i;
    if (!fgets(line, sizeof line, f))
        return 0;
    for (i = 0; i < COLUMNS; i++) {
        v[i] = strtod(p, &end);  /* C99 strtod reads the hexadecimal floats exactly */
        if (end == p)
            return -1;
        p = (*end == ',') ? end + 1 : end;
    }
    return 1;
}

int main(int argc, char **argv)
{
    ftadrc_params params;
    ftadrc_controller ctl;       /* all the controller's state: no heap, no globals */
    ftadrc_outputs out;
    double v[COLUMNS], max_diff = 0.0;
    char header[1024];
    long n = 0;
    int rc, i;
    FILE *f = fopen(argc > 1 ? argv[1] : "sensors.csv", "r");
    if (!f) {
        fprintf(stderr, "cannot open %s\n", argc > 1 ? argv[1] : "sensors.csv");
        return 2;
    }
    ftadrc_default_params(&params);  /* the simulated FTADRC's parameters (paper Table 4) */
    params.algorithm = FTADRC_ALGORITHM;
    params.sample_period = (ftadrc_real)1e-3;
    if (ftadrc_init(&ctl, &params) != FTADRC_OK) {
        fprintf(stderr, "ftadrc_init: invalid parameters\n");
        return 2;
    }
    if (!fgets(header, sizeof header, f)) {
        fprintf(stderr, "empty file\n");
        return 2;
    }
    printf("%8s %10s %10s %10s %10s   %s\n", "t [s]", "duty1", "duty2", "duty3", "duty4",
           "max |C - recorded|");
    while ((rc = read_line(f, v)) == 1) {
        ftadrc_real rho[3], omega[3], ref[3];
        for (i = 0; i < 3; i++) {
            rho[i] = (ftadrc_real)v[1 + i];
            omega[i] = (ftadrc_real)v[4 + i];
            ref[i] = (ftadrc_real)v[7 + i];
        }
        if (ftadrc_sample(&ctl, rho, omega, ref, (ftadrc_real)v[10], &out) != FTADRC_OK) {
            fprintf(stderr, "sample %ld: non-finite result\n", n);
            return 1;
        }
        for (i = 0; i < 4; i++) {
            double d = (double)out.duty[i] - v[11 + i];
            if (d < 0.0)
                d = -d;
            if (d > max_diff)
                max_diff = d;
        }
        if (n % 50 == 0)
            printf("%8.3f %10.6f %10.6f %10.6f %10.6f   %.3g\n", v[0], (double)out.duty[0],
                   (double)out.duty[1], (double)out.duty[2], (double)out.duty[3], max_diff);
        n++;
    }
    fclose(f);
    if (rc < 0) {
        fprintf(stderr, "line %ld: not %d numbers\n", n + 2, COLUMNS);
        return 2;
    }
    printf("%ld samples (%s), largest duty difference from the simulation: %.17g\n", n,
           sizeof(ftadrc_real) == sizeof(double) ? "double" : "float", max_diff);
    return 0;
}
