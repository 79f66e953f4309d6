/* context.h - internal: the context and how failures are recorded. */
#ifndef PVACC_CONTEXT_H
#define PVACC_CONTEXT_H

#include <pthread.h>
#include <stdatomic.h>

#include "embree_compat.h"
#include "pvacc.h"

struct pvacc_context {
    RTCDevice device;
    pthread_mutex_t error_lock; /* jobs may fail on worker threads */
    char last_error[512];
    char embree_error[256];     /* set by Embree's error callback */
    char embree_version[32];    /* as the runtime device reports it */
    atomic_llong embree_bytes;  /* Embree's live allocations, from its memory monitor */
};

/* Records a printf-style message on the context and returns status. */
pvacc_status pv_fail(pvacc_context *context, pvacc_status status, const char *format, ...)
    __attribute__((format(printf, 3, 4)));

#endif
