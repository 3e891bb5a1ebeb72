/* co_ring_internal.h - what the chainring files share (private to the core). */
#ifndef CHAINOPT_CO_RING_INTERNAL_H
#define CHAINOPT_CO_RING_INTERNAL_H

#include <stddef.h>

#include "chainopt/chainopt.h"

/* co_ring_fourier.c: the check of a Fourier ring (co_ring_check's Fourier branch), and its
 * support function h with the first three derivatives at psi */
int co_fourier_check(const co_ring *ring, char *err, size_t errsz);
void co_fourier_eval4(const co_ring *ring, double psi, double f[4]);

#endif
