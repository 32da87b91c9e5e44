/* The controller FMU's doStep in C (docs/fmu_hosts.md, "the step in C"): the samples due in a
 * communication step [t, t + h), run by ftadrc.c's ftadrc_run, as the FMU's Python `advance`
 * (fmus/ftadrc_controller/ftadrc_controller_fmu.py) schedules them with
 * controller.instants_before: the same arithmetic, so the same instants.
 *
 * A file of its own so that ftadrc.c stays the firmware file it is (no host scheduling in it);
 * ftadrc_run is reached through a pointer the FMU passes in the context.
 */
#include <math.h>

typedef int (*run_fn)(void *controller, const double in[10], int n, double out[30]);

typedef struct {
    run_fn run;              /* ftadrc.c: ftadrc_run */
    void *controller;        /* its ftadrc_controller */
    double t0, period;       /* the first instant and the sample period (s) */
    long next_k;             /* index of the next instant to run */
} sample_schedule;

/* Sample instants t0 + k period strictly before t_end (controller.instants_before). */
static long instants_before(double t_end, double t0, double period)
{
    double n = ceil((t_end - t0) / period - 1e-6);
    return n > 0.0 ? (long)n : 0;
}

/* 0: samples run, outputs in out[]; 1: no instant in [t, t + h), outputs held; -1: a sample
 * gave a non-finite result (the controller's state as before: the Python step reports it). */
int ftadrc_fmu_step(void *ctx, double t, double h, const double *in, double *out)
{
    sample_schedule *s = ctx;
    long n_end = instants_before(t + h, s->t0, s->period);
    if (n_end <= s->next_k)
        return 1;
    if (s->run(s->controller, in, (int)(n_end - s->next_k), out))
        return -1;
    s->next_k = n_end;
    return 0;
}
