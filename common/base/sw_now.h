/* sw_now.h: the one clock every module measures with.
 *
 * Milliseconds of CLOCK_MONOTONIC: never jumps with the wall clock, so it
 * serves for deadlines as well as for timing.  Its zero is arbitrary; only
 * differences mean anything.
 */
#ifndef SW_NOW_H
#define SW_NOW_H

double sw_now_ms(void);

#endif
