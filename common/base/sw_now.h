/* sw_now.h: the one clock every module measures with.
 *
 * Milliseconds of CLOCK_MONOTONIC: never jumps with the wall clock, so it
 * serves for deadlines as well as for timing.  Its zero is arbitrary; only
 * differences mean anything.
 */
#ifndef SW_NOW_H
#define SW_NOW_H

double sw_now_ms(void);
/* Milliseconds of CPU time the whole process (all its threads) has used:
 * what a busy machine disturbs least, where wall times swing with the
 * other processes' load. */
double sw_cpu_ms(void);
/* Milliseconds of CPU time the calling thread has used: set against its
 * wall time, what of a stage the thread spent waiting for a core. */
double sw_thread_cpu_ms(void);

#endif
